"""Where fits run: in-process, in local worker processes, or on a Dask cluster.

Nothing else in musclebench knows which executor runs. Every task is a pure function of its
inputs (each fit seeds itself from the user seed and the combination name), so results are
identical whatever the executor and the number of workers.

Isolation (local processes): every task runs in a worker process of its own (forked, so it
inherits the loaded plugins and compiled kernels), at most ``jobs`` at a time. A worker that
dies (``os._exit``, a segfault, the OOM killer) or that runs longer than ``timeout`` seconds
fails only its own task: ``on_error(index, reason)`` supplies the task's result and the other
tasks go on. Workers ignore SIGINT (the parent decides), are killed when the parent stops
(also on SIGINT/SIGTERM/an exception in the parent) and die with their parent even after
``kill -9`` of it (``PR_SET_PDEATHSIG`` on Linux, else a watch thread).
"""
from __future__ import annotations

import collections
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Optional, Sequence

from .errors import MusclebenchError

Task = tuple[Callable[..., Any], tuple]

#: How often [s] the parent wakes up to check time limits (and to notice signals).
_POLL = 0.25


class TaskFailure(MusclebenchError):
    """A task failed outside its own code (worker died, time limit) and no ``on_error`` is set."""


def counting(progress: Optional[Callable[[int, int, Any], None]], total: int
             ) -> Callable[[int, Any], None]:
    """An ``on_done`` for :func:`run_tasks` that calls ``progress(done, total, result)`` in
    completion order (``progress`` may be ``None``, or ``True`` for a progress bar, see
    :mod:`musclebench.progress`)."""
    from .progress import resolve

    progress = resolve(progress)
    count = [0]

    def done(i: int, result: Any) -> None:
        count[0] += 1
        if progress:
            progress(count[0], total, result)

    return done


def run_tasks(tasks: Sequence[Task], jobs: int = 1, scheduler: Optional[str] = None,
              on_done: Optional[Callable[[int, Any], None]] = None, *,
              timeout: Optional[float] = None, isolate: bool = False,
              on_error: Optional[Callable[[int, str], Any]] = None,
              scheduler_timeout: float = 10.0) -> list[Any]:
    """Run ``func(*args)`` for every task; return results in task order.

    Parameters
    ----------
    tasks
        ``(func, args)`` pairs; ``func`` must be importable (picklable) for Dask.
    jobs
        Local worker processes (1 and not ``isolate``: in this process).
    scheduler
        Address of a Dask distributed scheduler (``tcp://host:port``); overrides ``jobs``.
    on_done
        Called as ``on_done(index, result)`` when each task finishes (in completion order).
    timeout
        Wall-clock limit per task [s] (local processes; ``None``: no limit). Implies isolation.
    isolate
        Run even a single task in a worker process (so it can be killed or lost).
    on_error
        ``on_error(index, reason) -> result`` for a task whose worker died, timed out or
        raised; without it such a task raises :class:`TaskFailure`.
    scheduler_timeout
        Seconds to wait for the Dask scheduler to answer.
    """
    results: list[Any] = [None] * len(tasks)

    def done(i: int, r: Any) -> None:
        results[i] = r
        if on_done:
            on_done(i, r)

    def fail(i: int, reason: str) -> None:
        if on_error is None:
            raise TaskFailure(reason)
        done(i, on_error(i, reason))

    if scheduler:
        _run_dask(tasks, scheduler, done, fail, scheduler_timeout)
    elif not tasks:
        pass
    elif jobs <= 1 and not isolate and timeout is None:
        for i, (func, args) in enumerate(tasks):
            done(i, func(*args))
    elif "fork" in multiprocessing.get_all_start_methods():
        _run_isolated(tasks, max(1, jobs), timeout, done, fail)
    else:  # pragma: no cover - platforms without fork: a pool, no time limit
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(max(jobs, 1), len(tasks)), mp_context=ctx) as pool:
            futures = {pool.submit(func, *args): i for i, (func, args) in enumerate(tasks)}
            for fut in as_completed(futures):
                try:
                    r = fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. BrokenProcessPool
                    fail(futures[fut], f"worker process failed: {type(exc).__name__}: {exc}")
                else:
                    done(futures[fut], r)
    return results


# -- local worker processes -----------------------------------------------------------------
def _die_with_parent(parent: int) -> None:
    """Make this (child) process end when ``parent`` ends, whatever the parent's death."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            if libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0:
                if os.getppid() != parent:  # the parent died before prctl took effect
                    os._exit(1)
                return
        except (OSError, AttributeError):  # pragma: no cover
            pass

    def watch() -> None:  # pragma: no cover - non-Linux fallback
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(1.0)

    threading.Thread(target=watch, daemon=True, name="musclebench-parent-watch").start()


_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _worker(conn, func: Callable[..., Any], args: tuple, parent: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops us; no traceback here
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)
    _die_with_parent(parent)
    try:
        payload = ("ok", func(*args))
    except BaseException as exc:  # noqa: BLE001 - reported to the parent as the task's failure
        payload = ("error", f"{type(exc).__name__}: {exc}")
    try:
        conn.send(payload)
    except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable result
        conn.send(("error", f"the result could not be returned: {type(exc).__name__}: {exc}"))
    conn.close()


def _death(exitcode: Optional[int]) -> str:
    if exitcode is None:
        return "worker process vanished"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"worker process was killed by {name}"
    return f"worker process exited with code {exitcode} before returning a result"


def _run_isolated(tasks: Sequence[Task], jobs: int, timeout: Optional[float],
                  done: Callable[[int, Any], None], fail: Callable[[int, str], None]) -> None:
    from multiprocessing.connection import wait

    ctx = multiprocessing.get_context("fork")
    pending = collections.deque(enumerate(tasks))
    running: dict[int, tuple[Any, Any, float]] = {}  # index -> (process, connection, deadline)
    parent = os.getpid()
    # A stop signal only sets a flag here; the loop below, which wakes up every _POLL seconds,
    # turns it into the usual exception (KeyboardInterrupt, or the CLI's SIGTERM handler).
    # Raised from the handler itself, the exception could land inside a multiprocessing
    # finalizer, where Python prints it and swallows it, and the run would go on.
    caught: list[int] = []
    previous: dict[int, Any] = {}

    def remember(signum, frame):
        caught.append(signum)

    def stop() -> None:
        signum = caught[0]
        handler = previous.get(signum)
        signal.signal(signum, handler if handler is not None else signal.SIG_DFL)
        if callable(handler) and handler is not signal.default_int_handler:
            handler(signum, None)
        raise KeyboardInterrupt

    if threading.current_thread() is threading.main_thread():
        for sig in _STOP_SIGNALS:
            previous[sig] = signal.signal(sig, remember)
    try:
        while pending or running:
            if caught:
                stop()
            while pending and len(running) < jobs:
                i, (func, args) = pending.popleft()
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=_worker, args=(send, func, args, parent),
                                   name=f"musclebench-task-{i}", daemon=True)
                # SIGINT/SIGTERM arriving during fork would be raised inside an at-fork hook,
                # where Python ignores exceptions: hold them until the fork is done.
                old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
                try:
                    proc.start()
                finally:
                    signal.pthread_sigmask(signal.SIG_SETMASK, old)
                send.close()
                deadline = time.monotonic() + timeout if timeout else float("inf")
                running[i] = (proc, recv, deadline)
            now = time.monotonic()
            wake = min((d for _, _, d in running.values()), default=now + _POLL)
            handles = [c for _, c, _ in running.values()] + [p.sentinel for p, _, _ in
                                                             running.values()]
            wait(handles, timeout=max(0.0, min(_POLL, wake - now)))
            if caught:
                stop()
            for i in list(running):
                proc, conn, deadline = running[i]
                msg = None
                if conn.poll():
                    try:
                        msg = conn.recv()
                    except (EOFError, OSError):
                        msg = None
                    except Exception as exc:  # noqa: BLE001 - unpickling failed
                        msg = ("error", f"the result could not be read: {exc}")
                if msg is not None:
                    del running[i]
                    conn.close()
                    proc.join(5)
                    if proc.is_alive():
                        proc.kill()
                        proc.join()
                    if msg[0] == "ok":
                        done(i, msg[1])
                    else:
                        fail(i, msg[1])
                elif not proc.is_alive():
                    del running[i]
                    proc.join()
                    conn.close()
                    fail(i, _death(proc.exitcode))
                elif time.monotonic() > deadline:
                    del running[i]
                    proc.kill()
                    proc.join()
                    conn.close()
                    fail(i, f"stopped after the per-fit time limit of {timeout:g} s "
                            "(--fit-timeout); the sub-model code did not finish")
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for proc, conn, _ in running.values():
            try:
                proc.kill()
            except Exception:  # noqa: BLE001
                pass
        for proc, conn, _ in running.values():
            proc.join(2)
            conn.close()


# -- Dask -----------------------------------------------------------------------------------
def _connect(scheduler: str, timeout: float):
    """A distributed Client, or MusclebenchError within about ``timeout`` seconds."""
    from distributed import Client

    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["client"] = Client(scheduler, timeout=f"{timeout}s")
        except BaseException as exc:  # noqa: BLE001 - reported below
            box["error"] = exc

    th = threading.Thread(target=target, daemon=True, name="musclebench-dask-connect")
    th.start()
    th.join(timeout + 1.0)
    if th.is_alive():
        raise MusclebenchError(f"cannot reach the Dask scheduler at {scheduler}: no answer "
                               f"within {timeout:g} s (--scheduler-timeout)")
    if "error" in box:
        exc = box["error"]
        raise MusclebenchError(f"cannot reach the Dask scheduler at {scheduler}: "
                               f"{type(exc).__name__}: {exc}")
    return box["client"]


def _run_dask(tasks: Sequence[Task], scheduler: str, done: Callable[[int, Any], None],
              fail: Callable[[int, str], None], timeout: float = 10.0) -> None:
    try:
        from distributed import as_completed as dask_completed
    except ImportError:
        raise MusclebenchError(
            "--scheduler needs Dask distributed: pip install 'musclebench[dask]'"
        ) from None
    client = _connect(scheduler, timeout)
    try:
        futures = [client.submit(func, *args, pure=False) for func, args in tasks]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures):
            try:
                r = fut.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: only this task fails
                fail(index[fut.key], f"Dask task failed: {type(exc).__name__}: {exc}")
            else:
                done(index[fut.key], r)
    finally:
        try:
            client.close(timeout=timeout)
        except Exception:  # noqa: BLE001
            pass


def default_jobs() -> int:
    """All cores."""
    return multiprocessing.cpu_count() or 1
