"""The ``musclebench`` command line: one module per command.

Every command module defines ``register(subparsers)``, which adds its parser and sets
``func(args) -> int``. User errors (:class:`musclebench.MusclebenchError`) are printed as one
message and exit non-zero; no traceback. ``--version`` and ``--quiet`` are added here, the
latter to every command too (``musclebench --quiet compare ...`` and ``musclebench compare ...
--quiet`` are the same).

While a command runs, stdout carries only its output (:class:`._common.machine_output`: what
plugin code prints goes to stderr); Ctrl-C (SIGINT) and SIGTERM end it with 130 and 143, also
while compiled law code runs (:mod:`musclebench.kernel.guard`); ``sys.exit()`` or a
KeyboardInterrupt raised by plugin code is an error (2) naming where it came from.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence

from .. import __version__
from ..errors import MusclebenchError

#: Command modules, in the order ``musclebench --help`` lists them.
COMMANDS = (
    "plugins", "simulate", "datasets", "compare", "profile", "recover", "sensitivity", "emd",
    "design", "velocities",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="musclebench",
        description="Rank Hill-type muscle sub-models against isometric contraction experiments.",
    )
    parser.add_argument("--version", action="version", version=f"musclebench {__version__}")
    parser.add_argument("--quiet", "-q", action="store_true",
                        help="no progress and no informational messages on stderr (warnings "
                             "and errors are still shown); also an option of every command")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    _add_quiet(sub)
    return parser


def _add_quiet(subparsers: argparse._SubParsersAction) -> None:
    """``--quiet`` on every (sub)command parser; SUPPRESS keeps a command parser's default
    from overwriting a ``--quiet`` given before the command."""
    for p in subparsers.choices.values():
        if "--quiet" not in p._option_string_actions:
            p.add_argument("--quiet", "-q", action="store_true", default=argparse.SUPPRESS,
                           help="no progress or informational messages on stderr")
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                _add_quiet(action)


class Terminated(BaseException):
    """SIGTERM received (raised in the main thread, like KeyboardInterrupt for SIGINT)."""


def _on_sigterm(signum, frame):  # pragma: no cover - exercised in a subprocess test
    _stop_signal()
    raise Terminated()


def _on_sigint(signum, frame):  # pragma: no cover - exercised in a subprocess test
    _stop_signal()
    raise KeyboardInterrupt


def _stop_signal() -> None:
    from ..kernel import guard

    guard.stop_signal_received()


def _raised_by(tb) -> str:
    """`` in MODULE.FUNCTION`` for the innermost frame of ``tb`` outside musclebench and the
    standard library (plugin code), else ``""``."""
    import sysconfig

    stdlib = sysconfig.get_paths().get("stdlib", "\0")
    where = ""
    while tb is not None:
        code = tb.tb_frame.f_code
        module = tb.tb_frame.f_globals.get("__name__", "?")
        if not (module.split(".")[0] == "musclebench" or code.co_filename.startswith(stdlib)
                or code.co_filename.startswith("<")):
            where = f" in {module}.{getattr(code, 'co_qualname', code.co_name)}"
        tb = tb.tb_next
    return where


def _show_warning(message, category, filename, lineno, file=None, line=None):
    from ..files import printable

    print(f"musclebench: warning: {printable(message)}", file=sys.stderr)


def main(argv: Optional[Sequence[str]] = None) -> int:
    import signal
    import threading
    import warnings

    from ._common import machine_output, set_quiet
    from ._validate import check, output_lock_dir

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from ..kernel import guard

    old_term = old_int = None
    if threading.current_thread() is threading.main_thread():
        old_term = signal.signal(signal.SIGTERM, _on_sigterm)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            old_int = signal.signal(signal.SIGINT, _on_sigint)
            guard.count_stop_signals(True)
        guard.exit_on_signals(True)
    seen = guard.signals_seen()
    from ..errors import DatasetWarning

    old_show = warnings.showwarning
    old_filters = warnings.filters[:]
    warnings.filterwarnings("always", category=DatasetWarning)
    warnings.showwarning = _show_warning
    lock = None
    set_quiet(getattr(args, "quiet", False))
    try:
        check(args)  # every option, before any work (UsageError: exit 2)
        lock_dir = output_lock_dir(args)
        if lock_dir is not None:
            from ..files import OutputLock

            lock = OutputLock(lock_dir).acquire()
        with machine_output():
            return int(args.func(args) or 0)
    except MusclebenchError as exc:
        from ..files import printable

        msg = "\n".join(printable(line) for line in str(exc).split("\n"))
        print(f"musclebench: error: {msg}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        if guard.signals_seen() == seen and old_int is not None:  # not the user's Ctrl-C
            print(f"musclebench: error: KeyboardInterrupt raised{_raised_by(exc.__traceback__)}"
                  " (not by Ctrl-C): plugin code must not raise it", file=sys.stderr)
            return 2
        print("musclebench: interrupted" + _kept(args), file=sys.stderr)
        return 130
    except SystemExit as exc:  # sys.exit() in plugin code (argparse exits before the try)
        print(f"musclebench: error: sys.exit({exc.code!r}) called"
              f"{_raised_by(exc.__traceback__)}: plugin code must not end the process",
              file=sys.stderr)
        return 2
    except Terminated:
        print("musclebench: terminated" + _kept(args), file=sys.stderr)
        return 143
    except BrokenPipeError:
        return 0
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"musclebench: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except RecursionError:
        print("musclebench: error: input nested too deeply", file=sys.stderr)
        return 2
    finally:
        if lock is not None:
            lock.release()
        set_quiet(False)
        warnings.showwarning = old_show
        warnings.filters[:] = old_filters
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        if old_int is not None:
            signal.signal(signal.SIGINT, old_int)
            guard.count_stop_signals(False)
        guard.exit_on_signals(False)


def _kept(args) -> str:
    if getattr(args, "command", None) == "compare" and getattr(args, "output", None):
        return (f"; finished fits are kept in {args.output}/fits (rerun with --resume to "
                "continue)")
    return ""


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
