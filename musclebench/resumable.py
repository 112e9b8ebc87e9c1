"""Task sets whose finished results survive an interrupted run.

Every long analysis (profiles, subset searches, recovery refits) is a set of independent keyed
tasks run on the executors of :mod:`musclebench.executors`. With a directory, each finished
result is saved at once (atomically) as ``<directory>/<name>.json`` together with a fingerprint
of everything it depends on; a rerun with ``resume=True`` reuses the files whose fingerprint
matches and runs only the rest. Results are independent of the number of workers and of the
order in which tasks finish.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Hashable, Optional, Sequence

from .executors import counting, run_tasks
from .files import write_json

__all__ = ["run_resumable"]


def _load(path: Path, fingerprint: str, from_dict: Callable[[dict], Any]) -> Optional[Any]:
    try:
        blob = json.loads(path.read_text())
        if not isinstance(blob, dict) or blob.get("fingerprint") != fingerprint:
            return None
        return from_dict(blob["result"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError, RecursionError):
        return None  # unreadable or from other inputs: run again


def run_resumable(keys: Sequence[Hashable], task: Callable[[Hashable], tuple[Callable, tuple]],
                  *, directory: Optional[Path], filename: Callable[[Hashable], str],
                  fingerprint: Callable[[Hashable], str], to_dict: Callable[[Any], dict],
                  from_dict: Callable[[dict], Any], lost: Callable[[Hashable, str], Any],
                  keep: Callable[[Any], bool] = lambda result: True, resume: bool = False,
                  progress: Optional[Callable[[int, int, Any], None]] = None, jobs: int = 1,
                  scheduler: Optional[str] = None, timeout: Optional[float] = None,
                  isolate: bool = False) -> dict[Hashable, Any]:
    """Run ``task(key)`` = ``(func, args)`` for every key not already saved; return every
    result by key, in the order of ``keys``.

    Parameters
    ----------
    directory
        Where each finished result is saved (``None``: nothing is saved or reused).
    filename, fingerprint
        The file name of a key's result, and the fingerprint its saved file must carry.
    to_dict, from_dict
        The result's JSON form and its inverse.
    lost
        ``lost(key, reason)``: the result of a task whose worker died, timed out or raised.
    keep
        Which results are saved (e.g. not failed ones, so a rerun retries them).
    resume
        Reuse saved results whose fingerprint matches.
    progress, jobs, scheduler, timeout, isolate
        As for :func:`musclebench.executors.run_tasks`; ``progress(done, total, result)`` counts
        reused results too.
    """
    found: dict[Hashable, Any] = {}
    if resume and directory is not None:
        for key in keys:
            cached = _load(directory / filename(key), fingerprint(key), from_dict)
            if cached is not None:
                found[key] = cached
    pending = [k for k in keys if k not in found]
    on_done = counting(progress, len(keys))
    for result in found.values():
        on_done(0, result)

    def done(i: int, result: Any) -> None:
        key = pending[i]
        found[key] = result
        if directory is not None and keep(result):
            write_json(directory / filename(key), {"fingerprint": fingerprint(key),
                                                   "result": to_dict(result)})
        on_done(i, result)

    run_tasks([task(k) for k in pending], jobs=jobs, scheduler=scheduler, on_done=done,
              on_error=lambda i, reason: lost(pending[i], reason), timeout=timeout,
              isolate=isolate)
    return {k: found[k] for k in keys}
