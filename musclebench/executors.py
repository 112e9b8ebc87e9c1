"""Where fits run: in-process, in local processes, or on a Dask cluster.

Nothing else in musclebench knows which executor runs. Every task is a pure function of its
inputs (each fit seeds itself from the user seed and the combination name), so results are
identical whatever the executor and the number of workers.
"""
from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any, Callable, Optional, Sequence

from .errors import MusclebenchError

Task = tuple[Callable[..., Any], tuple]


def run_tasks(tasks: Sequence[Task], jobs: int = 1, scheduler: Optional[str] = None,
              on_done: Optional[Callable[[int, Any], None]] = None) -> list[Any]:
    """Run ``func(*args)`` for every task; return results in task order.

    Parameters
    ----------
    tasks
        ``(func, args)`` pairs; ``func`` must be importable (picklable) for processes and Dask.
    jobs
        Local worker processes (1: in this process).
    scheduler
        Address of a Dask distributed scheduler (``tcp://host:port``); overrides ``jobs``.
    on_done
        Called as ``on_done(index, result)`` when each task finishes (in completion order).
    """
    results: list[Any] = [None] * len(tasks)

    def done(i: int, r: Any) -> None:
        results[i] = r
        if on_done:
            on_done(i, r)

    if scheduler:
        _run_dask(tasks, scheduler, done)
    elif jobs <= 1 or len(tasks) <= 1:
        for i, (func, args) in enumerate(tasks):
            done(i, func(*args))
    else:
        # fork where available: no re-import of the caller's __main__ (scripts without a main
        # guard work) and workers inherit the loaded plugins and compiled kernels.
        method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
        ctx = multiprocessing.get_context(method)
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=ctx) as pool:
            futures = {pool.submit(func, *args): i for i, (func, args) in enumerate(tasks)}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
    return results


def _run_dask(tasks: Sequence[Task], scheduler: str, done: Callable[[int, Any], None]) -> None:
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise MusclebenchError(
            "--scheduler needs Dask distributed: pip install 'musclebench[dask]'"
        ) from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise MusclebenchError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    try:
        futures = [client.submit(func, *args, pure=False) for func, args in tasks]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures):
            done(index[fut.key], fut.result())
    finally:
        client.close()


def default_jobs() -> int:
    """All cores."""
    return multiprocessing.cpu_count() or 1
