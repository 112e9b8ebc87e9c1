"""What a call into compiled code cannot do by itself: report a law's exception, and stop.

**Exceptions.** A law compiled into a kernel runs inside a numba C callback, which cannot
propagate an exception: numba hands it to ``sys.unraisablehook`` (which would print "Exception
ignored in ...CPUContext") and the callback returns 0, the status
:data:`~musclebench.kernel.status.LAW_RAISED`. :func:`enter` installs (once, and again if
something replaced it) a hook that, during a kernel call, records such an exception for the
calling thread and prints nothing; everything else goes on to the hook it replaced.

**Stop signals.** Compiled code holds the GIL and never returns to the interpreter while a law
loops, so Python's signal handlers never run. The command line (:func:`exit_on_signals`) has
every compiled kernel call of its main process run with a C-level handler for SIGINT and SIGTERM
that writes ``musclebench: interrupted`` (``terminated``) to stderr and ends the process with
130 (143) at once; Python's handlers are back as soon as the call returns, so a signal between
calls is handled as usual. The swap costs two ``sigaction`` calls per signal and kernel call,
about 1 % of an ICE (docs/fitting.md, "Benchmarks"); kernel calls of other threads and of
forked workers are not guarded (their parent stops them).

**Whose KeyboardInterrupt.** The command line counts the stop signals its Python handlers receive
(:func:`stop_signal_received`); a KeyboardInterrupt while none arrived was raised by law code
(:func:`is_stop`), an error of the plugin, not the user's Ctrl-C.
"""
from __future__ import annotations

import os
import signal
import sys
import threading

import numpy as np

_lock = threading.Lock()
_tls = threading.local()
_MAIN = threading.main_thread().ident
_swapped = False             # the main thread is in a kernel call with the C handler installed
_previous_hook = None        # the sys.unraisablehook that _hook replaced (and calls)
_signals_seen = 0            # stop signals received by the command line's handlers
_counting = False            # whether the command line's handlers count them
_exit_on = False             # compiled calls of this process end it on SIGINT / SIGTERM
_swap = None                 # the compiled handler swap, see _prepare

#: Signals that end the process during compiled code, and the exit status of each.
STOP_SIGNALS = ((signal.SIGINT, 130, b"musclebench: interrupted\n"),
                (signal.SIGTERM, 143, b"musclebench: terminated\n"))


def _hook(unraisable) -> None:
    records = getattr(_tls, "records", None)
    where = str(getattr(unraisable, "object", ""))
    if records is not None and ("numba" in where or "musclebench_law_callback" in where):
        records.append(unraisable.exc_value if unraisable.exc_value is not None
                       else unraisable.exc_type())
        return
    (_previous_hook or sys.__unraisablehook__)(unraisable)


def _install_hook() -> None:
    global _previous_hook
    with _lock:
        if sys.unraisablehook is not _hook:  # first use, or replaced since (pytest does)
            _previous_hook = sys.unraisablehook
            sys.unraisablehook = _hook


def enter() -> list:
    """Begin a kernel call; returns the list that receives the exceptions law code raises in
    this thread's compiled callbacks (see the module docstring). Pair with :func:`leave`.

    Costs about 0.3 µs (the hook stays installed between calls, passing on what is not ours),
    and with the signal swap of the command line (its main thread only) 2-3 µs more."""
    global _swapped
    if sys.unraisablehook is not _hook:
        _install_hook()
    records: list = []
    _tls.records = records
    if _exit_on and threading.get_ident() == _MAIN:
        if _swap is None:
            try:
                _prepare()
            except Exception as exc:  # noqa: BLE001 - no C library to call (not POSIX)
                exit_on_signals(False)
                import warnings

                warnings.warn(f"Ctrl-C cannot stop compiled sub-model code here: {exc}",
                              RuntimeWarning, stacklevel=2)
        if _swap is not None:
            _swap[0](*_swap[2])
            _swapped = True
    return records


def leave() -> None:
    """End the kernel call begun by :func:`enter`."""
    global _swapped
    _tls.records = None
    if _swapped and threading.get_ident() == _MAIN:
        _swapped = False
        _swap[1](*_swap[3])


# -- stop signals -----------------------------------------------------------------------------
def stop_signal_received() -> None:
    """Called by the command line's SIGINT and SIGTERM handlers."""
    global _signals_seen
    _signals_seen += 1


def signals_seen() -> int:
    return _signals_seen


def count_stop_signals(on: bool) -> None:
    """Whether the command line counts stop signals (see :func:`is_stop`)."""
    global _counting
    _counting = bool(on)


def is_stop(exc: BaseException, seen_before: int) -> bool:
    """Whether ``exc``, raised during a kernel call that began when :func:`signals_seen` was
    ``seen_before``, is the user stopping the run rather than law code raising: a stop signal
    arrived meanwhile, or a KeyboardInterrupt where nobody counts the signals (a notebook)."""
    if _signals_seen != seen_before:
        return True
    return isinstance(exc, KeyboardInterrupt) and not _counting


def exit_on_signals(on: bool = True) -> None:
    """Make this process's compiled kernel calls end the process on SIGINT / SIGTERM (the
    command line; not in library use, where a notebook's interrupt must not kill its kernel).
    The C handler is compiled (and cached) on the first such call."""
    global _exit_on
    _exit_on = bool(on) and threading.get_ident() == _MAIN


def _prepare() -> None:
    global _swap
    if _swap is not None:
        return
    import ctypes

    from . import cache

    sigs = np.array([s for s, _, _ in STOP_SIGNALS], dtype=np.int32)
    size = 512  # more than any platform's struct sigaction; only its first field is touched
    saved = np.zeros((sigs.size, size), dtype=np.uint8)
    new = np.zeros((sigs.size, size), dtype=np.uint8)
    libc = ctypes.CDLL(None, use_errno=True)
    libc.sigaction.argtypes = (ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)
    d = cache.module_dir(__file__)
    try:
        handler, install, restore = _compile()
    except Exception:  # noqa: BLE001 - a damaged cache: compile again, once
        if not cache.clear(d):
            raise
        handler, install, restore = _compile()
    for i, s in enumerate(sigs):
        # Python's own action (mask, flags) with the handler replaced: the handler pointer is
        # the first field of struct sigaction on Linux and macOS alike
        if libc.sigaction(int(s), None, new[i].ctypes.data) != 0:
            exit_on_signals(False)  # cannot read the actions: no guard rather than a wrong one
            return
    new[:, :8] = np.frombuffer(np.array([handler.address], dtype=np.uint64).tobytes(),
                               dtype=np.uint8)
    (s1, s2), (n1, n2), (v1, v2) = sigs, (r.ctypes.data for r in new), \
        (r.ctypes.data for r in saved)
    # (install, restore, its arguments, theirs, the buffers, which must stay alive)
    _swap = (install, restore, (int(s1), n1, v1, int(s2), n2, v2), (int(s1), v1, int(s2), v2),
             (new, saved))


# The handler and the handler swap, compiled by _compile() on first use (module-level constants
# are frozen into the machine code, so it can be cached).
_SIGINT = int(signal.SIGINT)
_EXIT_INT, _EXIT_TERM = STOP_SIGNALS[0][1], STOP_SIGNALS[1][1]
_INTERRUPTED = np.frombuffer(STOP_SIGNALS[0][2], dtype=np.uint8)
_TERMINATED = np.frombuffer(STOP_SIGNALS[1][2], dtype=np.uint8)
_write = _exit = _sigaction = array_ptr = None


def _externals() -> None:
    global _write, _exit, _sigaction
    from numba import types as nt

    _write = nt.ExternalFunction("write", nt.intp(nt.int32, nt.CPointer(nt.uint8), nt.uintp))
    _exit = nt.ExternalFunction("_exit", nt.void(nt.int32))
    _sigaction = nt.ExternalFunction("sigaction", nt.int32(nt.int32, nt.intp, nt.intp))


def _on_signal(signum):
    if signum == _SIGINT:
        _write(2, array_ptr(_INTERRUPTED), _INTERRUPTED.size)
        _exit(_EXIT_INT)
    _write(2, array_ptr(_TERMINATED), _TERMINATED.size)
    _exit(_EXIT_TERM)


def _install(sig1, new1, saved1, sig2, new2, saved2):
    _sigaction(sig1, new1, saved1)
    _sigaction(sig2, new2, saved2)


def _restore(sig1, saved1, sig2, saved2):
    _sigaction(sig1, saved1, 0)
    _sigaction(sig2, saved2, 0)


def _compile():
    import numba
    from numba import types as nt

    from . import jit

    global array_ptr
    array_ptr = jit.array_ptr
    _externals()
    # plain integers (addresses): a dispatcher call with array arguments costs more
    i4, ptr = nt.int32, nt.intp
    handler = numba.cfunc(nt.void(i4), cache=True)(_on_signal)
    install = numba.njit(nt.void(i4, ptr, ptr, i4, ptr, ptr), cache=True)(_install)
    restore = numba.njit(nt.void(i4, ptr, i4, ptr), cache=True)(_restore)
    return handler, install, restore


def _after_fork_in_child() -> None:
    """A forked worker does not inherit the exit-on-signal guard (its parent stops it)."""
    global _exit_on, _swapped, _lock, _MAIN
    _lock = threading.Lock()
    _MAIN = threading.get_ident()
    if _swapped and _swap is not None:  # forked by another thread during a kernel call
        _swap[1](*_swap[3])
    _exit_on = _swapped = False


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork_in_child)
