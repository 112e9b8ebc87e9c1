"""Progress of long library calls (``compare(..., progress=True)``): a tqdm bar when tqdm is
installed (``pip install 'musclebench[notebook]'``), otherwise one line per finished task on
stderr. A callable ``progress(done, total, result)`` may be passed instead."""
from __future__ import annotations

import importlib.util
import sys
import time
from typing import Any, Callable, Optional, Union

Callback = Callable[[int, int, Any], None]


def _label(result: Any) -> str:
    name = getattr(result, "combination", None) or getattr(result, "parameter", "")
    return f"{name} {getattr(result, 'status', '')}".strip()


class TqdmProgress:
    """A tqdm bar (notebook-aware via ``tqdm.auto``) whose total may grow (adaptive starts)."""

    def __init__(self, desc: str = "musclebench"):
        self.desc = desc
        self.bar = self._new()  # started now, so the first rate shown is a real one

    def _new(self):
        from tqdm.auto import tqdm

        return tqdm(total=None, desc=self.desc)

    def __call__(self, done: int, total: int, result: Any) -> None:
        if self.bar is None:  # a further round after the bar was closed
            self.bar = self._new()
        if self.bar.total != total:
            self.bar.total = total
        self.bar.n = done
        self.bar.set_postfix_str(_label(result), refresh=False)
        self.bar.refresh()
        if done >= total:
            self.bar.close()
            self.bar = None


class TextProgress:
    """``[3/12] hatze/haeufle2014/haeufle2014 ok (4.8 s)`` on stderr per finished task
    (``label(result)``: the text; default its combination or parameter and status)."""

    def __init__(self, label: Optional[Callable[[Any], str]] = None, stream=None):
        self.label = label or _label
        self.stream = stream
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, result: Any) -> None:
        seconds = getattr(result, "seconds", None)
        if seconds is None:
            seconds = time.perf_counter() - self.t0
        out = self.stream or sys.stderr
        out.write(f"[{done}/{total}] {self.label(result)} ({seconds:.1f} s)\n")
        out.flush()


def resolve(progress: Union[None, bool, Callback], desc: str = "musclebench"
            ) -> Optional[Callback]:
    """``True`` → a tqdm bar if tqdm is installed, else :class:`TextProgress`; ``False`` /
    ``None`` → no progress; a callable is returned as it is."""
    if progress is True:
        if importlib.util.find_spec("tqdm") is None:
            return TextProgress()
        return TqdmProgress(desc)
    return progress or None
