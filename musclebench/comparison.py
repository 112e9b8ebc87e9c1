"""The comparison engine: fit every combination to one dataset and rank them.

>>> import musclebench as mb
>>> ranking = mb.compare(mb.load_dataset("datasets/piglet"), starts=4)   # doctest: +SKIP
>>> ranking.best.combination, ranking.rows[0]["aic_eff"]                  # doctest: +SKIP

Each combination is fitted by :func:`musclebench.fit.optimise.fit_problem` on the same residual
vector (see :mod:`musclebench.fit.problem`), then ranked by AIC_eff, the AIC corrected for
autocorrelated residuals (the naive AIC where no effective sample size is known;
:mod:`musclebench.fit.criteria`), with the naive criteria beside it.
A combination that cannot be fitted (ill-posed model, solver failure, a plugin that raises) stays
in the table as ``failed`` with its reason.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Optional, Sequence, Union

import numpy as np

from . import __version__
from .data.model_checks import require_consistent
from .errors import FitError, MusclebenchError
from .executors import run_tasks
from .progress import resolve as resolve_progress
from .fit import criteria
from .fit.defaults import (AGREE, BEHIND_DELTA, DEFAULT_MAX_NFEV, DEFAULT_STARTS,
                           DEFAULT_WINDOW, MAX_STARTS_FACTOR, POLISH_GAIN, WARM_STARTS)
from .fit.optimise import FitResult, extend_fit, fit_problem, refine_fit
from .fit.problem import JACOBIANS, FitProblem, switching_notes
from .model.combination import Combination
from .registry import combinations
from .files import atomic_write, digest, dumps, safe_filename, write_json
from .provenance import provenance
from .verdict import Verdict, relied_on, verdict
from ._compare_checks import (check_fit_setup, check_foreign, code_identity, origin,
                              switch_names, well_formed)

OBJECTIVE = (
    "least squares on r_ij = sqrt(w_i) (F_model,i(t_ij) - F_ij) [N]; weighting 'trial': "
    "w_i = N / (n_trials N_i), so every trial weighs the same; 'point': w_i = 1. "
    "AIC = N ln(SSE/N) + 2k, AICc = AIC + 2k(k+1)/(N-k-1), BIC = N ln(SSE/N) + k ln N, "
    "k = fitted parameters including switching times, N = number of data points. "
    "Ranked by AIC_eff = N_eff ln(SSE/N) + 2k (N_eff: effective sample size of the residuals "
    "of the lowest-SSE fit), the naive AIC where N_eff is not available."
)


@dataclass(frozen=True)
class CompareSettings:
    """Everything besides the data and the combination that determines a fit."""

    starts: int = DEFAULT_STARTS
    seed: int = 0
    switching: str = "per-trial"
    window: tuple[float, float] = DEFAULT_WINDOW
    weighting: str = "trial"
    fit: Optional[tuple[str, ...]] = None
    fix: tuple[tuple[str, float], ...] = ()
    max_nfev: int = DEFAULT_MAX_NFEV
    #: narrower fit ranges for this run: ((name, lower, upper), ...), over the dataset's
    bounds: tuple[tuple[str, float, float], ...] = ()
    #: adaptive multi-start budget: at most this many starts per combination (= ``starts``:
    #: no adaptive starts); see :func:`compare`
    max_starts: int = MAX_STARTS_FACTOR * DEFAULT_STARTS
    #: refine every fit to convergence (no fit stopped as ``behind``), see :func:`compare`
    exhaustive: bool = False
    #: which fits the adaptive multi-start extends: ``"leading"`` (those that could change the
    #: leading group) or ``"all"``
    extend: str = "leading"
    #: the fits' Jacobian: ``"exact"`` (forward sensitivities) or ``"fd"`` (forward
    #: differences), see :class:`~musclebench.fit.problem.FitProblem`
    jacobian: str = "exact"

    def holding(self, values: Mapping[str, float]) -> "CompareSettings":
        """These settings with ``values`` (qualified name → value) held fixed as well."""
        return replace(self, fix=tuple(sorted(dict(self.fix, **values).items())))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["window"] = list(self.window)
        d["fit"] = list(self.fit) if self.fit is not None else None
        d["fix"] = dict(self.fix)
        d["bounds"] = {n: [lo, hi] for n, lo, hi in self.bounds}
        return d


def problem_for(dataset, combination: Combination, settings: CompareSettings,
                start: Optional[Mapping[str, float]] = None) -> FitProblem:
    """The fit problem a comparison with ``settings`` solves for ``combination`` (``start``:
    start values instead of the preset, see :class:`~musclebench.fit.problem.FitProblem`)."""
    return FitProblem(
        dataset, combination,
        fit=[n for n in settings.fit if n in combination.specs()] if settings.fit else None,
        fix={k: v for k, v in settings.fix if k in combination.specs()},
        switching=settings.switching, window=settings.window, weighting=settings.weighting,
        bounds={n: (lo, hi) for n, lo, hi in settings.bounds if n in combination.specs()},
        start=start, jacobian=settings.jacobian,
    )


def fitted_curves(dataset, combination: Combination, settings: CompareSettings,
                  result: FitResult) -> list[np.ndarray]:
    """Model forces of a fitted combination (``result``) at the sample times of every trial
    of ``dataset`` (raises the simulation error if a trial cannot be simulated)."""
    problem = problem_for(dataset, combination, settings)
    return problem.forward.forces(np.array([result.values[k] for k in problem.names]))


def fit_combination(dataset, combination: Combination, settings: CompareSettings,
                    start: Optional[Mapping[str, float]] = None,
                    refine: bool = True) -> FitResult:
    """Fit one combination; every failure becomes a ``failed`` result with its reason.
    ``start``: start values of start 0 instead of the preset (a warm start); ``refine=False``:
    each start has its first run only (a comparison's first round, see :func:`compare`)."""
    try:
        problem = problem_for(dataset, combination, settings, start)
        res = fit_problem(problem, starts=settings.starts, seed=settings.seed,
                          max_nfev=settings.max_nfev, refine=refine)
        if not res.ok and "law code raised" in res.message:  # name where the code came from
            res.message += origin(combination)
        return res
    except MusclebenchError as exc:
        reason = str(exc)
        if "law code raised" in reason:
            reason += origin(combination)
    except Exception as exc:  # noqa: BLE001 - a plugin's own code raised
        reason = f"{type(exc).__name__} raised in sub-model code: {exc}{origin(combination)}"
    return FitResult(combination.name, combination.key, "failed", message=reason,
                     n_points=dataset.n_points)


#: Adaptive multi-start: a fit that could change the leading group (corrected ΔAIC ≤
#: ``LEADING_DELTA`` of the best), and every fit the verdict relies on (the best of a sub-model
#: of some role, :func:`musclebench.verdict.relied_on`) whatever its ΔAIC, gets further starts
#: until ``AGREE`` converged starts reach its best SSE (within ``SAME_OPTIMUM_RTOL``) or it has
#: run ``max_starts`` starts.
LEADING_DELTA = 10.0


def lead_delta(row: Mapping[str, Any]) -> Optional[float]:
    """A ranking row's distance from the lead: corrected ΔAIC, the naive one if there is none."""
    return row["delta_aic_eff"] if row["delta_aic_eff"] is not None else row["delta_aic"]


def needs_more_starts(res: FitResult, row: Mapping[str, Any], settings: CompareSettings,
                      relied: bool = False) -> bool:
    """Whether the adaptive multi-start gives ``res`` further starts (see ``AGREE``);
    ``relied``: the verdict rests on it (:func:`musclebench.verdict.relied_on`), so it gets
    them whatever its distance from the lead. A fit stopped as ``behind`` gets none."""
    if not res.ok or res.n_starts >= settings.max_starts or res.k == 0 or res.budget:
        return False
    if res.n_best_converged >= AGREE:
        return False
    if settings.extend == "all" or relied:
        return True
    delta = lead_delta(row)
    return delta is not None and delta <= LEADING_DELTA


def refine_combination(dataset, combination: Combination, settings: CompareSettings,
                       previous: FitResult, warm: Sequence[Mapping[str, float]] = ()
                       ) -> FitResult:
    """Refine the open starts of a first-round fit to convergence and run ``warm`` starts
    (:func:`musclebench.fit.optimise.refine_fit`); a failure keeps the earlier result with the
    reason appended."""
    try:
        problem = problem_for(dataset, combination, settings)
        return refine_fit(problem, previous, settings.max_nfev, warm)
    except Exception as exc:  # noqa: BLE001 - keep what was found
        previous.message = (previous.message + "; " if previous.message else "") + \
            f"refining failed: {exc}"
        return previous


def _first_round_view(res: FitResult) -> FitResult:
    """``res`` as it was after a comparison's first round (itself if it has no record)."""
    fr = res.first_round
    if not fr:
        return res
    return replace(res, sse=fr["sse"], n_eff=fr["n_eff"], values=dict(fr["values"]))


def behind_by(row: Mapping[str, Any], best: float) -> float:
    """How far a first-round ranking row is at least behind the best corrected AIC ``best``:
    its AIC_eff (the naive AIC without N_eff) with its SSE cut by ``POLISH_GAIN``, minus
    ``best`` — what no refinement of its starts could plausibly win back."""
    n_eff = row["n_eff"] if row["n_eff"] is not None else row["n"]
    return n_eff * math.log(POLISH_GAIN * row["sse"] / row["n"]) + 2 * row["k"] - best


def warm_values(comb: Combination, results: Mapping[str, FitResult],
                rows: Sequence[Mapping[str, Any]]) -> list[dict[str, float]]:
    """The optima of ``comb``'s neighbours (combinations sharing two of its sub-models), the
    best-ranked first, at most ``WARM_STARTS``: warm starts by qualified parameter name."""
    out = []
    for row in rows:
        other = results.get(row["combination"])
        if other is None or not other.ok or other.combination == comb.name:
            continue
        if sum(a == b for a, b in zip(other.key, comb.key)) == 2:
            out.append(dict(other.values))
        if len(out) >= WARM_STARTS:
            break
    return out


def extend_combination(dataset, combination: Combination, settings: CompareSettings,
                       previous: FitResult, more: int) -> FitResult:
    """``more`` further starts for an earlier fit of ``combination`` (adaptive multi-start);
    a failure keeps the earlier result with the reason appended."""
    try:
        problem = problem_for(dataset, combination, settings)
        return extend_fit(problem, previous, more, settings.starts, settings.seed,
                          settings.max_nfev)
    except Exception as exc:  # noqa: BLE001 - keep what was found
        previous.message = (previous.message + "; " if previous.message else "") + \
            f"further starts failed: {exc}"
        return previous


#: The rules of a fit that its saved file was made by, beyond the settings: the switching-time
#: windows (truncated at the midpoint of the stimulation), the test of a bound (the quadratic
#: model's minimum on or beyond it, ``BOUND_NEAR``) and the standard errors (naive and scaled by
#: N_eff). Part of every fingerprint, so that a fit saved under other rules is refitted, not
#: reused.
FIT_RULES = "windows:midpoint/1;bounds:quadratic-model/1;stderr:n_eff/1"


def fit_fingerprint(dataset_hash: str, comb: Combination, settings: CompareSettings) -> str:
    """What a saved fit must match to be reused: version, data, combination, settings, the
    rules of the fit (``FIT_RULES``), the code of the combination's sub-models (distribution,
    version and source of each) and its kernel digest (the laws' sources, their helpers and
    constants), so an edited law refits."""
    from .kernel.compose import kernel_digest

    return digest([__version__, dataset_hash, comb.name, settings.to_dict(), FIT_RULES,
                   code_identity(comb), kernel_digest(comb)])


@dataclass
class Ranking:
    """Fits of several combinations to one dataset, ranked by AIC_eff (the naive AIC where no
    effective sample size is known; :attr:`criterion` says which).

    Attributes
    ----------
    rows
        One plain dict per combination, best first (see :data:`ROW_COLUMNS`).
    results
        :class:`~musclebench.fit.optimise.FitResult` by combination name; their standard
        errors are scaled to the N_eff of the ranking's criteria (``stderr_n_eff``).
    notes
        What the comparison had to change of the settings asked for (e.g. switching windows
        truncated at the midpoint of a short stimulation), one sentence each.
    """

    dataset_name: str
    dataset_hash: str
    settings: CompareSettings
    results: dict[str, FitResult]
    rows: list[dict[str, Any]] = field(default_factory=list)
    #: leave-one-length-out cross-validation (:class:`musclebench.crossval.CVResult`), if run
    cv: Any = None
    #: residual block bootstrap of the verdict (:class:`musclebench.bootstrap.BootstrapResult`)
    bootstrap: Any = None
    #: parameter-subset selection (:class:`musclebench.subsets.SubsetsResult`), if run
    subsets: Any = None
    notes: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.rows:
            self.rows = rank_rows(list(self.results.values()))
        # standard errors on the N_eff of the criteria (docs/fitting.md, "Standard errors")
        n_eff = reference_n_eff([r for r in self.results.values() if r.ok])
        self.results = {n: r.with_stderr_n_eff(n_eff) if r.ok else r
                        for n, r in self.results.items()}

    @property
    def criterion(self) -> str:
        """``"aic_eff"`` (the rows are ranked by the corrected AIC) or ``"aic"`` (no effective
        sample size is known: ranked by the naive AIC)."""
        return ranking_criterion(self.rows)

    @property
    def best(self) -> Optional[FitResult]:
        """The best successful fit by the ranking's criterion (lowest AIC_eff; the naive AIC
        where N_eff is not known), or ``None`` if all failed."""
        for row in self.rows:
            if row["status"] == "ok":
                return self.results[row["combination"]]
        return None

    @property
    def best_parameters(self) -> dict[str, float]:
        return dict(self.best.values) if self.best else {}

    def verdict(self) -> Verdict:
        """Which sub-model of each role the data favour (:mod:`musclebench.verdict`)."""
        return verdict(self.rows, self.cv.rows() if self.cv is not None else None,
                       self.bootstrap, agree=min(AGREE, self.settings.max_starts))

    def to_dict(self) -> dict[str, Any]:
        return {
            "dataset": {"name": self.dataset_name, "sha256": self.dataset_hash},
            "objective": OBJECTIVE,
            "provenance": provenance(self.settings.to_dict()),
            "ranked_by": CRITERION_TEXT[self.criterion],
            "stderr": STDERR_TEXT,
            "notes": list(self.notes),
            "verdict": self.verdict().to_dict(),
            "ranking": self.rows,
            **({"cross_validation": self.cv.to_dict()} if self.cv is not None else {}),
            **({"bootstrap": self.bootstrap.to_dict()} if self.bootstrap is not None else {}),
            **({"subsets": self.subsets.to_dict()} if self.subsets is not None else {}),
            "fits": {n: r.to_dict() for n, r in self.results.items()},
        }

    def to_json(self, path=None) -> str:
        """Strict JSON (values that are not finite are written as ``null``)."""
        text = dumps(self.to_dict())
        if path is not None:
            atomic_write(path, text)
        return text

    def to_csv(self, path=None) -> str:
        from .files import format_csv

        text = format_csv(self.rows, ROW_COLUMNS)
        if path is not None:
            atomic_write(path, text)
        return text

    def to_dataframe(self):
        """The ranking as a :class:`pandas.DataFrame` (one row per combination, the columns of
        :data:`ROW_COLUMNS`, best first); needs pandas."""
        from .tables import to_dataframe

        return to_dataframe(self.rows, ROW_COLUMNS)

    def parameters_dataframe(self):
        """:meth:`parameter_rows` as a :class:`pandas.DataFrame`; needs pandas."""
        from .tables import to_dataframe

        return to_dataframe(self.parameter_rows(), PARAMETER_COLUMNS)

    def _repr_html_(self) -> str:
        from .tables import html_table

        return html_table(self.rows, SUMMARY_COLUMNS + ("at_bound",),
                          caption=f"{self.dataset_name}: ranked by "
                                  f"{CRITERION_TEXT[self.criterion]}",
                          notes=self.verdict().sentences() + list(self.notes))

    def parameter_rows(self) -> list[dict[str, Any]]:
        """Long table: combination, parameter, value, stderr, fitted."""
        return [{"combination": res.combination, **r}
                for res in (self.results[row["combination"]] for row in self.rows)
                for r in res.parameter_rows()]


ROW_COLUMNS = ("rank", "combination", "activation", "eccentric", "series", "status", "k", "n",
               "sse", "rmse_N", "aic", "delta_aic", "akaike_weight", "aicc", "bic", "n_eff",
               "aic_eff", "delta_aic_eff", "weight_eff", "bic_eff", "starts_at_best",
               "converged_at_best", "budget", "at_bound", "message")


#: The ranking as a reader compares it (the printed table, the notebook's): the criterion it is
#: ranked by first, the naive one beside it; the other columns are in the CSV, JSON and
#: DataFrame.
SUMMARY_COLUMNS = ("rank", "combination", "status", "k", "sse", "rmse_N", "delta_aic_eff",
                   "weight_eff", "delta_aic", "akaike_weight", "starts_at_best",
                   "converged_at_best")
PARAMETER_COLUMNS = ("combination", "parameter", "value", "stderr", "stderr_naive", "fitted")
#: What the ranking is ordered by (``Ranking.criterion``), in words.
CRITERION_TEXT = {
    "aic_eff": "AIC_eff (AIC with the likelihood counted for the effective number of "
               "independent residuals; naive AIC beside it)",
    "aic": "the naive AIC (no effective sample size of the residuals is known)",
}
#: What the standard errors are (``ranking.json`` ``stderr``).
STDERR_TEXT = ("stderr: Wald standard errors s sqrt(diag (J^T J)^-1), s^2 = SSE/(N-k), scaled by "
               "sqrt(N/N_eff) with the N_eff of the criteria (fits[...].stderr_n_eff); "
               "stderr_naive: the same without the scaling, every residual counted as "
               "independent")


def ranking_criterion(rows: Sequence[Mapping[str, Any]]) -> str:
    """``"aic_eff"`` if the successful rows carry an effective sample size (and so the
    corrected criterion: :func:`rank_rows` gives it to all or none), else ``"aic"``."""
    ok = [r for r in rows if r.get("status") == "ok"]
    return "aic_eff" if ok and all(r.get("n_eff") is not None for r in ok) else "aic"


def rank_rows(results: Sequence[FitResult]) -> list[dict[str, Any]]:
    """Ranking rows sorted by AIC_eff, the naive AIC where no effective sample size is known
    (failed last, ties by name); the naive criteria and weights are in every row beside the
    corrected ones."""
    ok = [r for r in results if r.ok]
    n_eff = reference_n_eff(ok)
    corrected = math.isfinite(n_eff)

    def eff_of(r: FitResult) -> float:
        return criteria.aic_eff(r.sse, r.n_points, r.k, n_eff) if corrected else math.nan

    ok.sort(key=lambda r: (eff_of(r) if corrected else r.aic, r.combination))
    failed = sorted((r for r in results if not r.ok), key=lambda r: r.combination)
    aics = [r.aic for r in ok]
    weights = criteria.akaike_weights(aics)
    best = min(aics) if aics else math.nan
    effs = [eff_of(r) for r in ok]
    weights_eff = criteria.akaike_weights(effs)
    best_eff = min(effs) if effs else math.nan
    rows = []
    for i, r in enumerate(ok + failed):
        eff = effs[i] if r.ok else math.nan
        rows.append({
            "rank": i + 1 if r.ok else None,
            "combination": r.combination,
            "activation": r.key[0], "eccentric": r.key[1], "series": r.key[2],
            "status": r.status,
            "k": r.k if r.ok else None,
            "n": r.n_points,
            "sse": r.sse if r.ok else None,
            "rmse_N": r.rmse if r.ok else None,
            "aic": r.aic if r.ok else None,
            "delta_aic": r.aic - best if r.ok else None,
            "akaike_weight": weights[i] if r.ok else 0.0,
            "aicc": r.aicc if r.ok else None,
            "bic": r.bic if r.ok else None,
            "n_eff": n_eff if r.ok and math.isfinite(n_eff) else None,
            "aic_eff": eff if math.isfinite(eff) else None,
            "delta_aic_eff": eff - best_eff if math.isfinite(eff) else None,
            "weight_eff": weights_eff[i] if r.ok else 0.0,
            "bic_eff": (criteria.bic_eff(r.sse, r.n_points, r.k, n_eff)
                        if r.ok and math.isfinite(n_eff) else None),
            "starts_at_best": f"{r.n_best}/{r.n_starts}" if r.ok else None,
            "converged_at_best": f"{r.n_best_converged}/{r.n_starts}" if r.ok else None,
            "budget": r.budget or None,
            "at_bound": ", ".join(f"{n} ({b})" for n, b in r.at_bound.items()) if r.ok else None,
            "message": r.message,
        })
    return rows


def reference_n_eff(ok: Sequence[FitResult]) -> float:
    """The effective sample size every combination's corrected criteria use: that of the
    residuals of the fit with the lowest SSE (the best description of the noise: a worse fit's
    residuals also hold its systematic misfit, whose autocorrelation says nothing about the
    noise). One value for all keeps the corrected criteria comparable."""
    cands = [r for r in ok if math.isfinite(r.n_eff)]
    if not cands:
        return math.nan
    return min(cands, key=lambda r: (r.sse, r.combination)).n_eff


def compare(
    dataset,
    activation: Optional[Sequence[str]] = None,
    eccentric: Optional[Sequence[str]] = None,
    series: Optional[Sequence[str]] = None,
    *,
    starts: int = DEFAULT_STARTS,
    seed: int = 0,
    switching: str = "per-trial",
    window: tuple[float, float] = DEFAULT_WINDOW,
    weighting: str = "trial",
    fit: Optional[Sequence[str]] = None,
    fix: Optional[Mapping[str, float]] = None,
    bounds: Optional[Mapping[str, tuple[float, float]]] = None,
    max_starts: Optional[int] = None,
    extend: str = "leading",
    exhaustive: bool = False,
    jacobian: str = "exact",
    max_nfev: int = DEFAULT_MAX_NFEV,
    jobs: int = 1,
    scheduler: Optional[str] = None,
    output: Optional[str | Path] = None,
    resume: bool = False,
    registry=None,
    combos: Optional[Sequence[Combination]] = None,
    progress: Union[None, bool, Callable[[int, int, FitResult], None]] = None,
    fit_timeout: Optional[float] = None,
    scheduler_timeout: float = 10.0,
    isolate: bool = False,
) -> Ranking:
    """Fit every combination (or the chosen subset) to ``dataset`` and rank them.

    Parameters
    ----------
    dataset
        A loaded :class:`~musclebench.data.dataset.Dataset`.
    activation, eccentric, series
        Restrict a role to these sub-model names (default: every registered one).
    starts, seed
        Multi-start size and seed (see :mod:`musclebench.fit.optimise`).
    max_starts
        Adaptive multi-start budget (default ``MAX_STARTS_FACTOR`` × ``starts``; ``starts``
        turns it off): after the first round, every fit that could change the leading group
        (corrected ΔAIC ≤ ``LEADING_DELTA``) or that the verdict relies on (the best fit of a
        sub-model of some role, whatever its ΔAIC) and whose best SSE is not yet reached by
        ``AGREE`` converged starts gets ``starts`` further starts, round after round, until
        none does or the budget is spent.
    extend
        ``"leading"`` (default): only those fits get further starts; ``"all"``: every fit does
        (every optimum checked, at more cost).
    exhaustive
        Refine every fit to convergence. By default a comparison runs every start once
        (round 1), then refines — each start until a restart shows it stationary, plus warm
        starts from the optima of neighbouring combinations (``WARM_STARTS``) — only the fits
        that can matter for the verdict: those within ``BEHIND_DELTA`` of the best corrected
        AIC even with their SSE cut by ``POLISH_GAIN``, and the best fit of each sub-model.
        The others stop after round 1 with ``budget = "behind"`` and the distance in their
        message (and JSON).
    jacobian
        ``"exact"`` (default): the fits' Jacobian from the kernel's forward sensitivities, one
        integration per trial; ``"fd"``: forward differences (k + 1 integrations per trial,
        the method of earlier versions; for checks and baselines).
    switching, window, weighting
        See :class:`~musclebench.fit.problem.FitProblem`.
    fit, fix
        Override which parameters are fitted / hold parameters at values.
    bounds
        ``{name: (lower, upper)}``: narrower fit ranges (e.g. physiological ones), over the
        dataset's ``[fit_bounds]``; each must lie within the parameter's own bounds.
    jobs, scheduler
        Local processes, or a Dask scheduler address (see :mod:`musclebench.executors`).
    output
        If given, each finished fit is saved to ``output/fits/`` at once (atomically), which
        ``resume=True`` reuses; the ranking files are written by :func:`musclebench.report`.
    progress
        ``True``: a progress bar (tqdm when installed, else a line per fit on stderr); or a
        callable, called as ``progress(done, total, result)`` after each fit.
    fit_timeout
        Wall-clock limit [s] per combination; a fit still running then is stopped and becomes
        a ``failed`` row with the reason (``None``: no limit). Implies worker processes.
    scheduler_timeout
        Seconds to wait for the Dask scheduler.
    isolate
        Run fits in worker processes even with ``jobs=1`` (a crashing plugin then fails only
        its own combination).

    Returns
    -------
    Ranking
    """
    if starts < 1:
        raise FitError(f"--starts must be at least 1, got {starts}")
    progress = resolve_progress(progress, "compare")
    if jobs < 1:
        raise FitError(f"--jobs must be at least 1, got {jobs}")
    settings = CompareSettings(
        starts=int(starts), seed=int(seed), switching=switching,
        window=(float(window[0]), float(window[1])), weighting=weighting,
        fit=tuple(fit) if fit else None, fix=tuple(sorted((fix or {}).items())),
        max_nfev=int(max_nfev),
        bounds=tuple(sorted((n, float(lo), float(hi)) for n, (lo, hi) in (bounds or {}).items())),
        max_starts=int(max_starts) if max_starts is not None else MAX_STARTS_FACTOR * int(starts),
        extend=extend, exhaustive=bool(exhaustive), jacobian=jacobian,
    )
    if settings.jacobian not in JACOBIANS:
        raise FitError(f"--jacobian must be one of {', '.join(JACOBIANS)}, got {jacobian!r}")
    if settings.extend not in ("leading", "all"):
        raise FitError(f"--extend must be 'leading' or 'all', got {extend!r}")
    if settings.max_starts < settings.starts:
        raise FitError(f"--max-starts must be at least --starts ({settings.starts}), "
                       f"got {settings.max_starts}")
    combos = list(combos) if combos is not None else list(
        combinations(registry, activation, eccentric, series)
    )
    if not combos:
        raise FitError("no combination to fit")
    # where the dataset meets the sub-models: its parameter names, preset and scale
    require_consistent(dataset, registry, combos)
    if fit:
        known = set().union(*(c.specs() for c in combos))
        known |= switch_names(dataset, switching)
        unknown = [n for n in fit if n not in known]
        if unknown:
            raise FitError(f"--fit: no combination has parameter(s) {', '.join(unknown)}")
    if fix:
        known = set().union(*(c.specs() for c in combos))
        unknown = [n for n in fix if n not in known]
        if unknown:  # a misspelt --fix must not be ignored silently
            raise FitError(f"--fix: no combination has parameter(s) {', '.join(unknown)}")
        for c in combos:  # out-of-bounds values: one clear error, not every fit failed
            c.parameters(None, {k: v for k, v in fix.items() if k in c.specs()})
    # what every fit would fail on, or would accept and ignore (ranges nothing fits, ...)
    check_fit_setup(dataset, combos, fit, fix, bounds, switching, weighting, settings.window)
    dataset_hash = dataset.sha256()
    fits_dir = Path(output) / "fits" if output is not None else None
    if output is not None:
        check_foreign(Path(output), dataset, dataset_hash, resume)
    results: dict[str, FitResult] = {}
    pending: list[Combination] = []
    for comb in combos:
        cached = _load_cached(fits_dir, comb, dataset_hash, settings) if resume else None
        if cached is not None:
            results[comb.name] = cached
        else:
            pending.append(comb)
    total = len(combos)
    finished = [len(results)]
    if progress:
        for r in results.values():
            progress(len(results), total, r)

    by_name = {c.name: c for c in combos}
    transient: set[str] = set()  # worker died / time limit: not saved, so --resume retries

    def lost(i: int, reason: str) -> FitResult:
        comb = pending[i]
        transient.add(comb.name)
        return FitResult(comb.name, comb.key, "failed", message=f"{comb.name}: {reason}",
                         n_points=dataset.n_points)

    first: dict[str, dict[str, Any]] = {}  # each fit after round 1, see _first_round_view

    def done(i: int, res: FitResult) -> None:
        if res.first_round is None and res.combination in first:
            res.first_round = first[res.combination]
        results[res.combination] = res
        if fits_dir is not None and res.combination not in transient:
            write_json(fits_dir / f"{safe_filename(res.combination)}.json", {
                "fingerprint": fit_fingerprint(dataset_hash, by_name[res.combination], settings),
                "dataset_sha256": dataset_hash, "dataset_name": dataset.name,
                "result": res.to_dict(),
            })
        finished[0] += 1
        if progress:
            progress(finished[0], total, res)

    # Longest first balances the workers; results do not depend on the order.
    pending.sort(key=lambda c: -_cost_estimate(dataset, c))
    # Round 1: every start of every fit runs once (refined at once with --exhaustive)
    tasks = [(fit_combination, (dataset, comb, settings, None, settings.exhaustive))
             for comb in pending]
    run_tasks(tasks, jobs=jobs, scheduler=scheduler, on_done=done, on_error=lost,
              timeout=fit_timeout or None, isolate=isolate, scheduler_timeout=scheduler_timeout)
    # Round 2: refine the fits that can matter for the verdict, with warm starts from their
    # neighbours' optima; the rest stop as "behind" (docs/fitting.md, "A budget that follows
    # the evidence")
    # decided on every fit as it was after round 1 (also those a resumed run reads refined),
    # so that a resumed comparison decides exactly as the uninterrupted one
    for name, res in results.items():
        if res.ok and res.first_round is None and "open" in res.start_stops:
            res.first_round = first[name] = {"sse": res.sse, "n_eff": res.n_eff,
                                             "values": dict(res.values)}
        elif res.first_round is not None:
            first[name] = res.first_round
    views = {name: _first_round_view(res) for name, res in results.items()}
    ranked = rank_rows(list(views.values()))
    relied = relied_on(ranked)
    crit = "aic_eff" if ranking_criterion(ranked) == "aic_eff" else "aic"
    best = min((r[crit] for r in ranked if r["status"] == "ok"), default=math.nan)
    refine, behind = [], {}
    for row in ranked:
        res = results.get(row["combination"])
        if res is None or not res.ok or row["combination"] in transient:
            continue
        if not any(stop == "open" for stop in res.start_stops) and settings.exhaustive:
            refine.append(by_name[row["combination"]])  # only its warm starts
            continue
        if not any(stop == "open" for stop in res.start_stops):
            continue  # refined before (a resumed run)
        gap = behind_by(row, best)
        if not settings.exhaustive and row["combination"] not in relied and gap > BEHIND_DELTA:
            behind[row["combination"]] = gap
        else:
            refine.append(by_name[row["combination"]])
    if refine:
        tasks = [(refine_combination, (dataset, c, settings, results[c.name],
                                       warm_values(c, views, ranked))) for c in refine]
        before_refine = {c.name: results[c.name] for c in refine}

        def lost_refine(i: int, reason: str) -> FitResult:
            res = before_refine[refine[i].name]
            transient.add(res.combination)
            res.message = (res.message + "; " if res.message else "") + \
                f"refining lost: {reason}"
            return res

        total += len(refine)
        run_tasks(tasks, jobs=jobs, scheduler=scheduler, on_done=done, on_error=lost_refine,
                  timeout=fit_timeout or None, isolate=isolate,
                  scheduler_timeout=scheduler_timeout)
    for name, gap in behind.items():
        res = results[name]
        res.start_stops = ["behind" if s == "open" else s for s in res.start_stops]
        res.budget, res.behind = "behind", float(gap)
        note = (f"not refined: far behind after its first round (corrected ΔAIC > {gap:.4g} "
                f"even with its SSE halved, {res.n_starts} starts; --exhaustive refines it)")
        res.message = (res.message + "; " if res.message else "") + note
        if fits_dir is not None and name not in transient:
            write_json(fits_dir / f"{safe_filename(name)}.json", {
                "fingerprint": fit_fingerprint(dataset_hash, by_name[name], settings),
                "dataset_sha256": dataset_hash, "dataset_name": dataset.name,
                "result": res.to_dict(),
            })
    # adaptive multi-start: further starts where they could change the leading group
    exhausted: set[str] = set()
    while True:
        ranked = rank_rows(list(results.values()))
        rows = {r["combination"]: r for r in ranked}
        relied = relied_on(ranked)
        more = [c for c in combos if c.name not in transient and c.name not in exhausted
                and needs_more_starts(results[c.name], rows[c.name], settings,
                                     c.name in relied)]
        if not more:
            break
        tasks = [(extend_combination,
                  (dataset, c, settings, results[c.name],
                   min(settings.starts, settings.max_starts - results[c.name].n_starts)))
                 for c in more]
        before = {c.name: results[c.name] for c in more}

        def lost_extension(i: int, reason: str, before=before, more=more) -> FitResult:
            res = before[more[i].name]
            res.message = (res.message + "; " if res.message else "") + \
                f"further starts lost: {reason}"
            return res

        total += len(more)
        run_tasks(tasks, jobs=jobs, scheduler=scheduler, on_done=done, on_error=lost_extension,
                  timeout=fit_timeout or None, isolate=isolate,
                  scheduler_timeout=scheduler_timeout)
        # a round that added no start (lost, failed, or no simulable point left) is the last
        exhausted |= {c.name for c in more if results[c.name].n_starts <= before[c.name].n_starts}
    ordered = {c.name: results[c.name] for c in combos}
    return Ranking(dataset.name, dataset_hash, settings, ordered,
                   notes=switching_notes(dataset, settings.switching, settings.window))


def _cost_estimate(dataset, comb: Combination) -> float:
    """Relative cost of fitting ``comb``: its number of fitted model parameters (Jacobian
    columns). Static, so that no plugin code runs in the parent process; undamped series
    elements (which may need the stiff integrator) count double."""
    n = len(comb.fitted_by_default())
    return n * (2.0 if not comb.series.fitted_by_default else 1.0)


def _load_cached(fits_dir: Optional[Path], comb: Combination, dataset_hash: str,
                 settings: CompareSettings) -> Optional[FitResult]:
    if fits_dir is None:
        return None
    path = fits_dir / f"{safe_filename(comb.name)}.json"
    try:
        blob = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(blob, dict) or \
            blob.get("fingerprint") != fit_fingerprint(dataset_hash, comb, settings):
        return None
    try:
        res = FitResult.from_dict(blob["result"])
    except Exception:  # noqa: BLE001 - any corrupt content: refit
        return None
    return res if well_formed(res, comb) else None
