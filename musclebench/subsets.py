"""Parameter-subset selection: which dynamic parameters a dataset supports fitting.

A combination's fit frees a fixed set of model parameters (its sub-models' defaults, or a
``--fit`` list). Parameters the data hardly determine still cost a degree of freedom each and
widen every other interval. Subset selection searches, per combination, over which of those
parameters are fitted and which are held at their preset (or dataset) values, by the corrected
criterion of the comparison (docs/fitting.md, "Evidence that respects the residuals"):

    AIC_eff = N_eff · ln(SSE / N) + 2k,

with one N_eff for every fit: that of the ranking, so the criteria of all subsets of all
combinations are comparable. The switching times stay free throughout.

The search is greedy, one parameter a step, as PEtab Select does for parameter toggles:

- ``backward`` starts from the comparison's fit of the full set and at each step holds one
  more parameter at its preset value;
- ``forward`` starts from the fit with every one of them held (only the switching times free)
  and at each step frees one more.

The candidates of a step are tried in the order of their predicted change of the criterion,
computed from the sensitivities (the Jacobian of the residuals) at the current optimum: holding
θ_p at v_p raises the SSE by about (θ_p − v_p)² / [(JᵀJ)⁻¹]_pp (the Wald statistic); freeing
θ_p lowers it by about (J_p⊥ · r)² / ``|J_p⊥|²``, J_p⊥ the part of its sensitivity the free
parameters cannot take up. Each candidate is then *fitted* — one start from the current
optimum, which is the optimum of a neighbouring subset — and the first whose fitted criterion
is lower than the current one is taken. The search ends when no candidate lowers it, so the
last step fits every candidate: the decision to stop is made on fitted values, never on the
prediction alone. The path (every candidate tried, predicted and fitted) is kept.

A warm single start can miss the best optimum of a subset; its SSE is then too high, which
only makes the search keep the current subset. The selected subset is therefore never
credited with more than its fits show.

Each combination is an independent task on the executors of
:func:`musclebench.comparison.compare`; with ``output`` every finished selection is saved
(``subsets/<combination>.<direction>.json``, with a fingerprint of everything it depends on)
and ``resume=True`` reuses those that match.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from .comparison import CompareSettings, Ranking, problem_for, reference_n_eff
from .comparison import fit_fingerprint
from .errors import FitError, MusclebenchError
from .fit import criteria
from .fit.optimise import FitResult, fit_problem
from .model.combination import Combination
from .files import digest, safe_filename
from .resumable import run_resumable

__all__ = ["DIRECTIONS", "Candidate", "Step", "SubsetSelection", "SubsetsResult",
           "select_subset", "select_subsets"]

DIRECTIONS = ("backward", "forward")
#: A subset whose fit is this much (relative SSE) below its superset's shows that the
#: superset's fit missed its optimum.
MISSED_RTOL = 1e-6
#: Version of the search rule, part of the saved selections' fingerprint.
RULE = "first-improvement/sensitivity-order/1"


@dataclass
class Candidate:
    """One parameter tried at one step: held (backward) or freed (forward)."""

    parameter: str
    #: criterion change predicted from the sensitivities (NaN: no prediction)
    predicted: float
    #: fitted criterion change (None: not fitted, the step had taken an earlier candidate)
    delta: Optional[float] = None
    sse: Optional[float] = None
    status: str = "skipped"  # "ok", "failed" or "skipped"
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class Step:
    """The subset at the start of a step, the candidates tried, and the one taken."""

    free: list[str]
    sse: float
    criterion: float
    candidates: list[Candidate] = field(default_factory=list)
    chosen: Optional[str] = None
    #: if a candidate showed that the current fit missed its optimum: the SSE of its refit
    #: (the step is then redone from there)
    refit_sse: Optional[float] = None

    def to_dict(self) -> dict[str, Any]:
        return {"free": list(self.free), "sse": self.sse, "criterion": self.criterion,
                "chosen": self.chosen, "refit_sse": self.refit_sse,
                "candidates": [c.to_dict() for c in self.candidates]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Step":
        return cls(list(d["free"]), float(d["sse"]), float(d["criterion"]),
                   [Candidate(**c) for c in d["candidates"]], d.get("chosen"),
                   d.get("refit_sse"))


@dataclass
class SubsetSelection:
    """The subset selected for one combination, the path to it, and its fit.

    Attributes
    ----------
    pool
        The model parameters the search decides about (those the comparison fits).
    selected
        Those left free, in ``pool`` order; the others are held at ``held_values``.
    result
        The fit of the selected subset (``None`` if the search could not start).
    full_criterion
        AIC_eff of the comparison's fit of the whole pool, on the same N_eff.
    """

    combination: str
    direction: str
    pool: list[str]
    selected: list[str]
    held_values: dict[str, float]
    steps: list[Step]
    result: Optional[FitResult]
    n_eff: float
    full_criterion: float
    n_fits: int = 0
    seconds: float = 0.0
    status: str = "ok"
    message: str = ""
    #: fits found to have missed their optimum and refitted (backward): number of free
    #: parameters, the candidate whose fit showed it, SSE before and after
    refits: list[dict[str, Any]] = field(default_factory=list)

    @property
    def full_missed(self) -> Optional[dict[str, Any]]:
        """The refit of the whole pool, if the comparison's fit of it missed its optimum."""
        whole = [r for r in self.refits if r["free"] == len(self.pool)]
        if not whole:
            return None
        return dict(whole[-1], sse_before=whole[0]["sse_before"], **{"from": whole[0]["from"]})

    @property
    def reference_criterion(self) -> float:
        """AIC_eff of the best fit of the whole pool found: the comparison's, or its refit."""
        missed = self.full_missed
        return missed["criterion_after"] if missed else self.full_criterion

    @property
    def held(self) -> list[str]:
        return [p for p in self.pool if p not in self.selected]

    @property
    def criterion(self) -> float:
        if self.result is None or not self.result.ok:
            return math.nan
        return criteria.aic_eff(self.result.sse, self.result.n_points, self.result.k,
                                self.n_eff)

    def path(self) -> list[str]:
        """The parameters taken, step by step (held for backward, freed for forward)."""
        return [s.chosen for s in self.steps if s.chosen is not None]

    def to_dict(self) -> dict[str, Any]:
        return {"combination": self.combination, "direction": self.direction,
                "status": self.status, "message": self.message, "pool": self.pool,
                "selected": self.selected, "held": self.held, "held_values": self.held_values,
                "path": self.path(), "n_eff": self.n_eff, "criterion": self.criterion,
                "full_criterion": self.full_criterion, "n_fits": self.n_fits,
                "seconds": self.seconds, "refits": self.refits,
                "steps": [s.to_dict() for s in self.steps],
                "result": self.result.to_dict() if self.result is not None else None}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "SubsetSelection":
        return cls(d["combination"], d["direction"], list(d["pool"]), list(d["selected"]),
                   dict(d["held_values"]), [Step.from_dict(s) for s in d["steps"]],
                   FitResult.from_dict(d["result"]) if d.get("result") else None,
                   float(d["n_eff"]), float(d["full_criterion"]), int(d["n_fits"]),
                   float(d["seconds"]), d["status"], d.get("message", ""),
                   list(d.get("refits", [])))


SUBSET_COLUMNS = ("rank", "combination", "status", "k", "free", "held", "path", "sse",
                  "aic_eff", "delta_aic_eff", "weight_eff", "delta_full", "fits", "message")


@dataclass
class SubsetsResult:
    """Subset selections of every combination of a ranking, in one direction."""

    direction: str
    n_eff: float
    selections: dict[str, SubsetSelection]

    def rows(self) -> list[dict[str, Any]]:
        """One row per combination, ranked by the selected subset's AIC_eff (failed last):
        ``delta_aic_eff`` is measured from the best selected subset, ``delta_full`` from the
        same combination's best fit of every parameter (the comparison's, or its refit when
        a subset showed it had missed its optimum; negative: the subset is better
        supported)."""
        ok = sorted((s for s in self.selections.values() if s.status == "ok"),
                    key=lambda s: (s.criterion, s.combination))
        failed = sorted((s for s in self.selections.values() if s.status != "ok"),
                        key=lambda s: s.combination)
        crits = [s.criterion for s in ok]
        weights = criteria.akaike_weights(crits)
        best = min(crits) if crits else math.nan
        rows = []
        for i, s in enumerate(ok + failed):
            good = s.status == "ok"
            rows.append({
                "rank": i + 1 if good else None, "combination": s.combination,
                "status": s.status,
                "k": s.result.k if good else None,
                "free": ", ".join(s.selected) if good else None,
                "held": ", ".join(s.held) if good else None,
                "path": " > ".join(s.path()) if good else None,
                "sse": s.result.sse if good else None,
                "aic_eff": s.criterion if good else None,
                "delta_aic_eff": s.criterion - best if good else None,
                "weight_eff": weights[i] if good else 0.0,
                "delta_full": s.criterion - s.reference_criterion if good else None,
                "fits": s.n_fits, "message": s.message,
            })
        return rows

    def held_counts(self) -> dict[str, int]:
        """How many combinations' selected subsets hold each parameter, most often first."""
        counts: dict[str, int] = {}
        for s in self.selections.values():
            if s.status == "ok":
                for p in s.held:
                    counts[p] = counts.get(p, 0) + 1
        return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))

    def sentences(self) -> list[str]:
        ok = [s for s in self.selections.values() if s.status == "ok"]
        if not ok:
            return [f"{self.direction} subset selection: no combination could be searched"]
        out = []
        counts = self.held_counts()
        if counts:
            out.append(f"{self.direction} selection holds at the preset value: " + "; ".join(
                f"{p} in {n} of {len(ok)} combinations" for p, n in counts.items()))
        else:
            out.append(f"{self.direction} selection keeps every parameter free in all "
                       f"{len(ok)} combinations")
        for sel in ok:
            missed = sel.full_missed
            if missed:
                gain = self.n_eff * math.log(missed["sse_after"] / missed["sse_before"])
                out.append(f"warning: the comparison's fit of {sel.combination} missed its "
                           f"optimum (SSE {missed['sse_before']:.6g}): the fit with "
                           f"{missed['from']} held fell below it, and the refit of every "
                           f"parameter from there reached {missed['sse_after']:.6g} "
                           f"(AIC_eff {gain:+.2f}); its ranking row is too pessimistic (rerun "
                           "compare with more --starts or --extend all)")
        lead = self.rows()[0]
        out.append(f"best selected subset: {lead['combination']} with {lead['k']} fitted "
                   f"parameters ({lead['delta_full']:+.2f} AIC_eff against its full fit)")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"direction": self.direction, "n_eff": self.n_eff, "rule": RULE,
                "ranking": self.rows(),
                "selections": {n: s.to_dict() for n, s in self.selections.items()}}


# -- the search of one combination ------------------------------------------------------------
def _fit_subset(dataset, combination: Combination, settings: CompareSettings, pool: list[str],
                free: list[str], preset: dict[str, float], warm: Optional[dict[str, float]],
                starts: int = 1) -> FitResult:
    held = {p: preset[p] for p in pool if p not in free}
    start = {k: v for k, v in warm.items() if k not in held} if warm else None
    problem = problem_for(dataset, combination, settings.holding(held), start=start)
    return fit_problem(problem, starts=starts, seed=settings.seed, max_nfev=settings.max_nfev)


def _predictions(dataset, combination: Combination, settings: CompareSettings, pool: list[str],
                 free: list[str], candidates: list[str], preset: dict[str, float],
                 current: FitResult, n_eff: float, direction: str) -> dict[str, float]:
    """Predicted criterion change of each candidate from the Jacobian at the current optimum
    (module docstring); NaN where it cannot be computed."""
    nan = {p: math.nan for p in candidates}
    cols = free if direction == "backward" else free + candidates
    held = {p: preset[p] for p in pool if p not in cols}
    try:
        problem = problem_for(dataset, combination, settings.holding(held),
                              start=dict(current.values))
        x = problem.x0
        r = problem.residuals(x)
        J = problem.jacobian(x, r)
    except MusclebenchError:
        return nan
    sse = float(r @ r)
    if not (np.all(np.isfinite(J)) and math.isfinite(sse) and sse > 0):
        return nan
    index = {n: i for i, n in enumerate(problem.names)}
    cand = set(candidates) if direction == "forward" else set()
    current_cols = [i for n, i in index.items() if n not in cand]
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0] = 1.0
    Js = J / norms  # scaled columns: the formulas are invariant, the numerics better
    out = {}
    if direction == "backward":
        info = Js[:, current_cols].T @ Js[:, current_cols]
        cov = np.linalg.pinv(info, rcond=1e-12, hermitian=True)
        pos = {n: k for k, n in enumerate(problem.names[i] for i in current_cols)}
        for p in candidates:
            var = cov[pos[p], pos[p]] / norms[index[p]] ** 2
            gap = x[index[p]] - preset[p]
            d_sse = gap * gap / var if var > 0 else math.inf
            out[p] = n_eff * math.log1p(d_sse / sse) - 2.0
    else:
        U, s, _ = np.linalg.svd(Js[:, current_cols], full_matrices=False)
        U = U[:, s > s[0] * 1e-10] if s.size and s[0] > 0 else U[:, :0]
        for p in candidates:
            j = Js[:, index[p]]
            jp = j - U @ (U.T @ j)
            den = float(jp @ jp)
            d_sse = -float(jp @ r) ** 2 / den if den > 1e-24 else 0.0
            out[p] = n_eff * math.log(max(sse + d_sse, 1e-12 * sse) / sse) + 2.0
    return out


def select_subset(dataset, combination: Combination, settings: CompareSettings,
                  full: FitResult, n_eff: float, direction: str = "backward"
                  ) -> SubsetSelection:
    """Greedy subset selection for one combination (module docstring).

    Parameters
    ----------
    dataset, combination, settings
        The data, the combination and the comparison's settings.
    full
        The comparison's fit of ``combination`` (the start of a backward search, and the
        reference of ``delta_full``).
    n_eff
        The effective sample size of every criterion (the ranking's).
    direction
        ``"backward"`` or ``"forward"``.
    """
    if direction not in DIRECTIONS:
        raise FitError(f"--subsets must be one of {', '.join(DIRECTIONS)}, got {direction!r}")
    t0 = time.perf_counter()
    problem = problem_for(dataset, combination, settings)
    pool = [p.name for p in problem.free if p.kind == "model"]
    base = problem.base.flat()  # preset and dataset values, the held values of the search
    preset = {p: base[p] for p in pool}

    def crit(res: FitResult) -> float:
        return criteria.aic_eff(res.sse, res.n_points, res.k, n_eff)

    out = SubsetSelection(combination.name, direction, pool, list(pool), preset, [], None,
                          n_eff, crit(full) if full.ok else math.nan)
    if not full.ok:
        out.status, out.message = "failed", f"the comparison's fit failed: {full.message}"
        return out
    if direction == "backward":
        free, current = list(pool), full
    else:
        free = []
        current = _fit_subset(dataset, combination, settings, pool, free, preset, None,
                              starts=settings.starts)
        out.n_fits += 1
        if not current.ok:
            out.selected, out.result = [], current
            out.status = "failed"
            out.message = f"the fit with every parameter held failed: {current.message}"
            return out
    while True:
        candidates = list(free) if direction == "backward" else [p for p in pool
                                                                 if p not in free]
        if not candidates:
            break
        predicted = _predictions(dataset, combination, settings, pool, free, candidates,
                                 preset, current, n_eff, direction)
        order = sorted(candidates, key=lambda p: (math.isnan(predicted[p]),
                                                  predicted[p] if not math.isnan(predicted[p])
                                                  else 0.0, pool.index(p)))
        step = Step(list(free), current.sse, crit(current),
                    [Candidate(p, predicted[p]) for p in order])
        out.steps.append(step)
        for cand in step.candidates:
            trial = [p for p in pool if (p in free) != (p == cand.parameter)]
            try:
                res = _fit_subset(dataset, combination, settings, pool, trial, preset,
                                  dict(current.values))
            except MusclebenchError as exc:
                cand.status, cand.message = "failed", str(exc)
                continue
            finally:
                out.n_fits += 1
            if not res.ok:
                cand.status, cand.message = "failed", res.message
                continue
            cand.status, cand.sse, cand.delta = "ok", res.sse, crit(res) - step.criterion
            if direction == "backward" and res.sse < current.sse * (1.0 - MISSED_RTOL):
                # A nested subset cannot fit better than its superset (which contains its
                # optimum): the current fit missed its optimum. Refit it from there and
                # redo the step.
                better = _fit_subset(dataset, combination, settings, pool, free, preset,
                                     dict(res.values))
                out.n_fits += 1
                if better.ok and better.sse < current.sse:
                    step.refit_sse = better.sse
                    out.refits.append({"free": len(free), "from": cand.parameter,
                                       "sse_before": current.sse, "sse_after": better.sse,
                                       "criterion_after": crit(better)})
                    current = better
                    break
            if cand.delta < 0.0:
                step.chosen = cand.parameter
                free, current = trial, res
                break
        if step.chosen is None and step.refit_sse is None:
            break
    out.selected, out.result = free, current
    out.seconds = time.perf_counter() - t0
    return out


# -- every combination --------------------------------------------------------------------------
def _fingerprint(dataset_hash: str, combination: Combination, settings: CompareSettings,
                 full: FitResult, n_eff: float, direction: str) -> str:
    parts = [fit_fingerprint(dataset_hash, combination, settings), "subsets", RULE, direction,
             full.sse, sorted(full.values.items()), n_eff]
    return digest(parts)


def select_subsets(dataset, ranking: Ranking, combos: Sequence[Combination],
                   direction: str = "backward", *, jobs: int = 1,
                   scheduler: Optional[str] = None, output: Optional[str | Path] = None,
                   resume: bool = False,
                   progress: Optional[Callable[[int, int, Any], None]] = None,
                   fit_timeout: Optional[float] = None, isolate: bool = False
                   ) -> SubsetsResult:
    """Subset selection (module docstring) for every combination of ``ranking``.

    Parameters
    ----------
    dataset, ranking, combos
        The data, a comparison on it, and the combinations it fitted.
    direction
        ``"backward"`` or ``"forward"``.
    jobs, scheduler, fit_timeout, isolate
        Executors, as for :func:`musclebench.comparison.compare` (one task per combination;
        ``fit_timeout`` limits a whole search).
    output, resume
        Directory where each finished search is saved (``subsets/``); reuse those that match.
    progress
        ``progress(done, total, selection)`` after each combination.
    """
    if direction not in DIRECTIONS:
        raise FitError(f"--subsets must be one of {', '.join(DIRECTIONS)}, got {direction!r}")
    settings = ranking.settings
    n_eff = reference_n_eff([r for r in ranking.results.values() if r.ok])
    if not math.isfinite(n_eff):
        n_eff = float(dataset.n_points)
    names = [c.name for c in combos if c.name in ranking.results]
    by_name = {c.name: c for c in combos}
    dataset_hash = dataset.sha256()

    def lost(n: str, reason: str) -> SubsetSelection:
        return SubsetSelection(n, direction, [], [], {}, [], None, n_eff, math.nan,
                               status="failed", message=reason)

    found = run_resumable(
        names, lambda n: (select_subset, (dataset, by_name[n], settings, ranking.results[n],
                                          n_eff, direction)),
        directory=Path(output) / "subsets" if output is not None else None,
        filename=lambda n: f"{safe_filename(n)}.{direction}.json",
        fingerprint=lambda n: _fingerprint(dataset_hash, by_name[n], settings,
                                           ranking.results[n], n_eff, direction),
        to_dict=lambda sel: sel.to_dict(), from_dict=SubsetSelection.from_dict, lost=lost,
        keep=lambda sel: sel.status == "ok", resume=resume, progress=progress, jobs=jobs,
        scheduler=scheduler, timeout=fit_timeout or None, isolate=isolate)
    return SubsetsResult(direction, n_eff, {n: found[n] for n in names})
