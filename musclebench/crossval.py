"""Leave-one-length-out cross-validation of sub-model combinations.

For each combination and each MTC length: fit the combination to the trials at every other
length with the comparison's settings, then predict the held-out trials (every trial at that
length: repeated trials at one length are held out together, so the fold never sees the
length it predicts) with the model parameters of that fit — only the held-out trials' own
switching times are fitted, since they are properties of those recordings, not of the muscle —
and record the prediction error. A combination's score is the mean over folds of the held-out
mean squared error (every length weighs the same, as with the default trial weighting),
reported as ``cv_rmse_N``; the combinations are ranked by it. Unlike AIC it needs no error
model and no count of effective observations: a combination that fits the seen lengths by
flexibility rather than physics predicts the unseen one badly. Lengths are told apart exactly
(``l_mtc`` as stored); the data need trials at two lengths at least (:func:`length_folds`).

Cost: one fit per combination and length (run in parallel by the same executors as
``compare``). With the comparison's optima given (``starts_from``, as ``compare --cv`` does),
each fold starts from the combination's optimum on all the data and one seeded random start
(``CV_STARTS``): one length less moves the optimum little, and the comparison's multi-start
has already searched the basins.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable, Mapping, Optional, Sequence, Union

from .comparison import CompareSettings, fit_combination
from .errors import FitError, MusclebenchError
from .executors import counting, run_tasks
from .fit.optimise import fit_problem
from .fit.problem import FitProblem
from .model.combination import Combination

__all__ = ["FoldResult", "CVResult", "cv_fold", "cross_validate", "length_folds", "CV_STARTS"]

#: Starts of a fold's training fit when it starts from the comparison's optimum: that optimum
#: and one seeded random start.
CV_STARTS = 2


@dataclass
class FoldResult:
    """One fold: ``combination`` fitted without the trials ``held_out`` (one length; their ids
    joined by ``+`` when there are several), then predicting them."""

    combination: str
    held_out: str
    status: str  # "ok" or "failed"
    message: str = ""
    train_sse: float = math.nan
    test_sse: float = math.nan
    test_points: int = 0
    seconds: float = 0.0

    @property
    def test_mse(self) -> float:
        return self.test_sse / self.test_points if self.status == "ok" else math.nan


@dataclass
class CVResult:
    """Cross-validation of several combinations on one dataset."""

    dataset_name: str
    folds: dict[str, list[FoldResult]] = field(default_factory=dict)

    def rows(self) -> list[dict[str, Any]]:
        """One row per combination, best (lowest ``cv_rmse_N``) first; a combination with a
        failed fold has no score and comes last."""
        rows = []
        for name, folds in self.folds.items():
            ok = all(f.status == "ok" for f in folds)
            mse = sum(f.test_mse for f in folds) / len(folds) if ok and folds else math.nan
            rows.append({
                "combination": name,
                "cv_rmse_N": math.sqrt(mse) if ok else None,
                "folds": len(folds),
                "failed_folds": sum(f.status != "ok" for f in folds),
                "worst_fold": (max(folds, key=lambda f: f.test_mse).held_out if ok and folds
                               else None),
                "message": "; ".join(f"{f.held_out}: {f.message}" for f in folds
                                     if f.status != "ok"),
            })
        rows.sort(key=lambda r: (r["cv_rmse_N"] is None, r["cv_rmse_N"] or 0.0,
                                 r["combination"]))
        for i, r in enumerate(rows):
            r["cv_rank"] = i + 1 if r["cv_rmse_N"] is not None else None
        return rows

    @property
    def best(self) -> Optional[str]:
        rows = self.rows()
        return rows[0]["combination"] if rows and rows[0]["cv_rank"] else None

    def to_dict(self) -> dict[str, Any]:
        return {"analysis": "leave-one-length-out cross-validation",
                "dataset": self.dataset_name, "ranking": self.rows(),
                "folds": {n: [asdict(f) for f in fs] for n, fs in self.folds.items()}}


def length_folds(dataset) -> list[tuple[str, ...]]:
    """The folds of a leave-one-length-out cross-validation: the trial ids at each MTC length,
    in order of first appearance.

    Raises
    ------
    FitError
        If the trials are at fewer than two lengths (nothing would be left to train on).
    """
    by_length: dict[float, list[str]] = {}
    for t in dataset.trials:
        by_length.setdefault(float(t.l_mtc), []).append(t.id)
    if len(by_length) < 2:
        n = len(dataset.trials)
        at = f" at one MTC length ({next(iter(by_length)) * 1000:g} mm)" if by_length else ""
        raise FitError(f"--cv: leave-one-length-out cross-validation needs trials at two "
                       f"MTC lengths at least; dataset {dataset.name!r} has {n} trial(s){at}")
    return [tuple(ids) for ids in by_length.values()]


def cv_fold(dataset, combination: Combination, held_out: Union[str, Sequence[str]],
            settings: CompareSettings, start: Optional[Mapping[str, float]] = None
            ) -> FoldResult:
    """Fit ``combination`` to every trial but ``held_out`` (a trial id, or the ids of the
    trials at one length); predict ``held_out``. ``start``: the combination's optimum on all
    the data, the first of ``CV_STARTS`` starts (else the comparison's own starts)."""
    t0 = time.perf_counter()
    ids = (held_out,) if isinstance(held_out, str) else tuple(held_out)
    out = _fold(dataset, combination, ids, settings, start)
    out.seconds = time.perf_counter() - t0
    return out


def _fold(dataset, combination: Combination, ids: tuple[str, ...],
          settings: CompareSettings, start: Optional[Mapping[str, float]] = None
          ) -> FoldResult:
    held_out = "+".join(ids)
    train = dataset.subset([t.id for t in dataset.trials if t.id not in ids])
    test = dataset.subset(list(ids))
    if start is not None:
        settings = replace(settings, starts=CV_STARTS, max_starts=CV_STARTS)
        start = {k: v for k, v in start.items() if not k.startswith("switch.")
                 or k.split(".")[1] not in ids}
    res = fit_combination(train, combination, settings, start)
    if not res.ok:
        return FoldResult(combination.name, held_out, "failed", f"training fit: {res.message}")
    specs = combination.specs()
    model = {n: v for n, v in res.values.items() if n in specs}
    try:
        problem = FitProblem(test, combination, fit=[], fix=model,
                             switching=settings.switching, window=settings.window,
                             weighting="point")
        pred = fit_problem(problem, starts=1, seed=settings.seed, max_nfev=settings.max_nfev)
    except MusclebenchError as exc:
        return FoldResult(combination.name, held_out, "failed", f"prediction: {exc}",
                          train_sse=res.sse)
    if not pred.ok:
        return FoldResult(combination.name, held_out, "failed",
                          f"prediction: {pred.message}", train_sse=res.sse)
    return FoldResult(combination.name, held_out, "ok", train_sse=res.sse,
                      test_sse=pred.sse, test_points=pred.n_points)


def cross_validate(dataset, combos: Sequence[Combination], settings: CompareSettings,
                   jobs: int = 1, scheduler: Optional[str] = None,
                   progress: Optional[Callable[[int, int, FoldResult], None]] = None,
                   fit_timeout: Optional[float] = None, isolate: bool = False,
                   starts_from: Optional[Mapping[str, Mapping[str, float]]] = None
                   ) -> CVResult:
    """Leave-one-length-out cross-validation of ``combos`` (module docstring).

    Folds (:func:`length_folds`) run as independent tasks on the executors of
    :func:`musclebench.comparison.compare` (results do not depend on ``jobs``); a fold whose
    worker is lost fails with the reason. ``starts_from``: ``{combination: its optimum on all
    the data}`` (e.g. ``{n: r.values for n, r in ranking.results.items() if r.ok}``), the
    first start of its folds.
    """
    folds = length_folds(dataset)
    starts_from = starts_from or {}
    tasks = [(cv_fold, (dataset, c, ids, settings, starts_from.get(c.name)))
             for c in combos for ids in folds]
    keys = [(c.name, "+".join(ids)) for c in combos for ids in folds]
    def lost(i: int, reason: str) -> FoldResult:
        return FoldResult(keys[i][0], keys[i][1], "failed", reason)

    results = run_tasks(tasks, jobs=jobs, scheduler=scheduler,
                        on_done=counting(progress, len(tasks)), on_error=lost,
                        timeout=fit_timeout, isolate=isolate)
    out = CVResult(dataset.name)
    for (name, _), r in zip(keys, results):
        out.folds.setdefault(name, []).append(r)
    return out
