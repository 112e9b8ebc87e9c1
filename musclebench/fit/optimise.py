"""Multi-start bounded least squares with lmfit (Trust Region Reflective).

Start 0 is the dataset's preset with the nominal switching times; the other starts are a seeded
Latin hypercube: model parameters log-uniform within [x/``spread``, x·``spread``] of the preset
value (clipped to the bounds), switching times uniform within their window. The seed of each
combination is derived from the user's seed and the combination's name, so results do not depend
on the order or the number of workers.

A start point at which the model cannot be simulated (an undamped combination beyond its
eccentric asymptote, say; docs/model.md §5) is not a start: it is replaced by the next point of
a second seeded Latin hypercube, up to ``REPLACEMENT_DRAWS`` × ``starts`` replacements, and
counted in :attr:`FitResult.n_rejected`.

Sub-model law code that raises (:class:`~musclebench.errors.LawRaisedError`) is a bug of the
plugin, not an infeasible point: wherever it happens (a start point, a step of the optimiser, a
finite-difference step), the whole fit fails with its message.
"""
from __future__ import annotations

import math
import time
import zlib
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable, Mapping, Optional, Sequence

import lmfit
import numpy as np
from scipy.stats import qmc
from threadpoolctl import threadpool_limits

from .defaults import DEFAULT_MAX_NFEV, DEFAULT_STARTS
from ..errors import LawRaisedError, MusclebenchError
from . import criteria
from .problem import FitProblem, lmfit_name

#: Default multi-start size (benchmarks/bench_compare.py: on the synthetic piglet data 4 starts
#: reach the optimum of 40 to 3.5e-11 relative).
#: Starts whose SSE is within this relative distance of the best count as reaching the optimum.
SAME_OPTIMUM_RTOL = 1e-3
#: Convergence tolerances of scipy's least_squares (relative change of cost / of x).
#: Its tests alone do not show an optimum here: on autocorrelated, ill-conditioned problems its
#: trust region collapses (xtol) far from one, so a start converges only when a fresh run from
#: its end point (a new trust region) lowers the SSE by at most ``STATIONARY_RTOL`` of it.
FTOL = 1e-8
XTOL = 1e-8
GTOL = 1e-8
#: A restart that lowers the SSE by at most this fraction of it shows the start has converged.
STATIONARY_RTOL = 1e-5
#: Fresh runs allowed after the first (each with ``max_nfev`` evaluations) to show convergence.
RESTARTS = 4
#: A start whose run ends above this multiple of the fit's best SSE so far is not refined
#: further (``abandoned``): far worse than a start already found, it cannot become the best.
ABANDON_RATIO = 1.5
#: Correlations above this (absolute) flag a parameter pair as poorly identifiable.
CORRELATION_FLAG = 0.95
#: Replacement start points drawn per requested start when start points cannot be simulated.
REPLACEMENT_DRAWS = 10
#: Why a start stopped: a restart from its end point did not lower the SSE (``converged``:
#: see ``STATIONARY_RTOL``), it ended a run far above the best start (``abandoned``: see
#: ``ABANDON_RATIO``), it was still improving when its restarts ran out (``budget``:
#: not an optimum), or it failed (``failed``: the optimiser raised, or its final point cannot
#: be simulated).
#: A start of a comparison's first round (``open``) has had its first run only; one that was not
#: refined further because its combination was far behind the leaders (``behind``, see
#: :func:`musclebench.comparison.compare`) keeps that run's end point.
STOPS = ("converged", "abandoned", "budget", "failed", "open", "behind")
#: The test that stopped the last run of a start: SciPy's gtol (first-order optimality), ftol
#: (relative change of the cost), xtol (relative step), both of the last two, the evaluation
#: budget, or none (a failed start, or nothing to optimise). A start still improving when its
#: restarts ran out stops at ``budget`` whatever its last run's test.
CRITERIA = ("gtol", "ftol", "xtol", "ftol+xtol", "budget", "none")
#: At a bound (:func:`bound_hits`): a fitted value within ``BOUND_NEAR`` of its bound range
#: from a bound is a candidate, and it is *at* the bound when the local quadratic model of the
#: SSE at the optimum has its minimum on or beyond that bound — along the parameter alone (the
#: others held: the SSE still falls across the bound) or with the others re-optimised (the
#: Gauss–Newton step, the parameters already found at a bound held there): the bound, not the
#: data, holds the value (a positive KKT multiplier). lmfit's bounded parametrisation
#: approaches a bound only asymptotically, so an optimum beyond the bound ends a little inside
#: it, at a distance that depends on where the run happened to stop (B_rel0 = 19.9985 and
#: 19.9893 of [0.05, 20] on the measured piglet curves, 7.5e-5 and 5.4e-4 of the range): no
#: distance alone separates those from an optimum just inside the bound.
BOUND_NEAR = 1e-2
#: Only where the residuals at the optimum cannot be computed (no Gauss–Newton step): a value
#: within this fraction of its bound range from a bound is at that bound.
BOUND_RTOL = 1e-4


@dataclass
class FitResult:
    """Outcome of fitting one combination (plain data; JSON round-trips via to_dict/from_dict)."""

    combination: str
    key: tuple[str, str, str]
    status: str  # "ok" or "failed"
    message: str = ""
    values: dict[str, float] = field(default_factory=dict)
    free: list[str] = field(default_factory=list)
    #: standard errors for the autocorrelated residuals: ``stderr_naive`` × sqrt(N/N_eff) with
    #: N_eff = ``stderr_n_eff`` (the comparison's, that of its criteria; NaN: not corrected)
    stderr: dict[str, Optional[float]] = field(default_factory=dict)
    #: Wald standard errors from s² (JᵀJ)⁻¹, every one of the N residuals counted as independent
    stderr_naive: dict[str, Optional[float]] = field(default_factory=dict)
    stderr_n_eff: float = math.nan
    correlated: list[tuple[str, str, float]] = field(default_factory=list)
    sse: float = math.nan
    n_points: int = 0
    k: int = 0
    n_starts: int = 0
    n_best: int = 0
    n_rejected: int = 0  # start points that could not be simulated (replaced by others)
    start_stops: list[str] = field(default_factory=list)  # why each start stopped, see STOPS
    start_criteria: list[str] = field(default_factory=list)  # which test stopped it, CRITERIA
    at_bound: dict[str, str] = field(default_factory=dict)  # parameter -> "lower" / "upper"
    #: free parameters the residuals do not depend on at the optimum (a zero column of the
    #: exact Jacobian): not identifiable from these data, no standard error
    insensitive: list[str] = field(default_factory=list)
    residual_rho: dict[str, float] = field(default_factory=dict)  # trial -> lag-1 autocorr.
    n_eff: float = math.nan  # effective sample size of this fit's residuals
    n_extra_drawn: int = 0  # start points of the adaptive extension consumed so far
    start_sse: list[float] = field(default_factory=list)
    #: end point of each start (free parameters in ``free`` order; empty for a failed one) and
    #: its runs of the optimiser so far: what refining an ``open`` start continues from
    start_x: list[list[float]] = field(default_factory=list)
    start_runs: list[int] = field(default_factory=list)
    #: ``"behind"`` when a comparison stopped this fit after its first round because it could
    #: not matter for the verdict; ``behind`` says by how much (corrected ΔAIC, a lower bound)
    budget: str = ""
    behind: float = math.nan
    #: the fit after a comparison's first round (``{"sse", "n_eff", "values"}``): what the
    #: comparison's budget and warm starts were decided on, kept so that a resumed comparison
    #: decides them as the uninterrupted one did (``None``: not part of a comparison)
    first_round: Optional[dict[str, Any]] = None
    #: residual evaluations: each a simulation of every trial; a forward-difference Jacobian
    #: counts as k of them, an exact one as 1 (one integration with sensitivities per trial)
    nfev: int = 0
    seconds: float = 0.0

    def __post_init__(self) -> None:
        if self.stderr and not self.stderr_naive:  # given standard errors alone: naive ones
            self.stderr_naive = dict(self.stderr)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def n_converged(self) -> int:
        """Starts that stopped on a convergence criterion (not the budget, not a failure)."""
        return sum(1 for x in self.start_stops if x == "converged")

    @property
    def n_best_converged(self) -> int:
        """Converged starts within ``SAME_OPTIMUM_RTOL`` of the best SSE."""
        if not self.ok:
            return 0
        return sum(1 for sse, stop in zip(self.start_sse, self.start_stops)
                   if stop == "converged" and sse <= self.sse * (1 + SAME_OPTIMUM_RTOL))

    @property
    def rmse(self) -> float:
        return math.sqrt(self.sse / self.n_points) if self.ok else math.nan

    @property
    def aic(self) -> float:
        return criteria.aic(self.sse, self.n_points, self.k) if self.ok else math.nan

    @property
    def aicc(self) -> float:
        return criteria.aicc(self.sse, self.n_points, self.k) if self.ok else math.nan

    @property
    def bic(self) -> float:
        return criteria.bic(self.sse, self.n_points, self.k) if self.ok else math.nan

    def with_stderr_n_eff(self, n_eff: float) -> "FitResult":
        """This result with ``stderr`` = ``stderr_naive`` × sqrt(N/``n_eff``) (the naive ones
        unchanged when ``n_eff`` is not a positive number); see docs/fitting.md, "Standard
        errors and correlations"."""
        good = math.isfinite(n_eff) and n_eff > 0 and self.n_points > 0
        factor = math.sqrt(self.n_points / n_eff) if good else 1.0
        stderr = {n: None if v is None else v * factor for n, v in self.stderr_naive.items()}
        return replace(self, stderr=stderr, stderr_n_eff=float(n_eff) if good else math.nan)

    def parameter_rows(self) -> list[dict[str, Any]]:
        """One row per parameter: name, value, standard error (corrected for the residuals'
        autocorrelation, see ``stderr``), naive standard error, fitted, at a bound."""
        return [{"parameter": n, "value": v, "stderr": self.stderr.get(n),
                 "stderr_naive": self.stderr_naive.get(n),
                 "fitted": n in self.free, "at_bound": self.at_bound.get(n)}
                for n, v in self.values.items()]

    def _repr_html_(self) -> str:
        from ..tables import html_table

        if not self.ok:
            return html_table([], [], caption=f"{self.combination}: failed",
                              notes=[self.message])
        note = (f"SSE {self.sse:.6g}, RMSE {self.rmse:.4g} N, k = {self.k}, AIC {self.aic:.2f}; "
                f"{self.n_best_converged}/{self.n_starts} starts converged at the best")
        if math.isfinite(self.stderr_n_eff):
            note += (f"; stderr × sqrt(N/N_eff) for N_eff = {self.stderr_n_eff:.4g} of "
                     f"N = {self.n_points} (stderr_naive: every point independent)")
        return html_table([r for r in self.parameter_rows() if r["fitted"]],
                          ["parameter", "value", "stderr", "stderr_naive", "at_bound"],
                          caption=self.combination, notes=[note], floatfmt=".6g")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["key"] = list(self.key)
        d["correlated"] = [list(c) for c in self.correlated]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "FitResult":
        """Inverse of :meth:`to_dict`, also after strict JSON (where NaN/inf became null)."""
        d = dict(d)
        d["key"] = tuple(d["key"])
        d["sse"] = math.nan if d.get("sse") is None else d["sse"]
        d["start_sse"] = [math.inf if s is None else s for s in d.get("start_sse", [])]
        d["correlated"] = [tuple(c) for c in d.get("correlated", [])]
        for key in ("n_eff", "stderr_n_eff", "behind"):
            if d.get(key, 0.0) is None:
                d[key] = math.nan
        if d.get("first_round"):
            d["first_round"] = {k: (math.nan if v is None else v)
                                for k, v in d["first_round"].items()}
        if "residual_rho" in d and isinstance(d["residual_rho"], dict):
            d["residual_rho"] = {k: math.nan if v is None else v
                                 for k, v in d["residual_rho"].items()}
        return cls(**d)


def combination_seed(seed: int, name: str) -> int:
    """Seed for one combination: independent of scheduling."""
    return (int(seed) * 1_000_003 + zlib.crc32(name.encode())) % (2**32)


def start_points(problem: FitProblem, starts: int, seed: int, spread: float = 2.0) -> np.ndarray:
    """``starts`` start vectors (row 0 = preset and nominal switching times)."""
    return _sample(problem, starts - 1, seed, spread, include_preset=True)


def replacement_points(problem: FitProblem, n: int, seed: int, spread: float = 2.0
                       ) -> np.ndarray:
    """``n`` further start vectors, drawn as :func:`start_points` draws its random ones but
    from a second seeded Latin hypercube (replacements for start points that cannot be
    simulated; the first ``starts`` points do not depend on how many are drawn here)."""
    return _sample(problem, n, (seed + 0x9E3779B9) % (2**32), spread, include_preset=False)


def _sample(problem: FitProblem, n: int, seed: int, spread: float, include_preset: bool
            ) -> np.ndarray:
    x0 = problem.x0
    lo, hi = problem.lower, problem.upper
    pts = [x0] if include_preset else []
    if n > 0:
        sampler = qmc.LatinHypercube(d=x0.size, seed=np.random.default_rng(seed))
        u = sampler.random(n)
        for row in u:
            x = np.empty_like(x0)
            for j, p in enumerate(problem.free):
                if p.kind == "model" and x0[j] > 0:
                    a = max(lo[j], x0[j] / spread)
                    b = min(hi[j], x0[j] * spread)
                    x[j] = math.exp(math.log(a) + row[j] * (math.log(b) - math.log(a)))
                else:
                    x[j] = lo[j] + row[j] * (hi[j] - lo[j])
            pts.append(x)
    if not pts:
        return np.empty((0, x0.size))
    out = np.array(pts)
    # least_squares wants starts strictly inside the bounds
    span = hi - lo
    return np.clip(out, lo + 1e-9 * span, hi - 1e-9 * span)


class _Objective:
    """Residual and Jacobian callables for lmfit over the runs of one start. The last residual
    and the last Jacobian are kept: lmfit re-evaluates the final point of a run, and the next
    run (a restart, see ``STATIONARY_RTOL``) begins there, so neither is simulated twice."""

    def __init__(self, problem: FitProblem):
        self.problem = problem
        self.keys = [lmfit_name(n) for n in problem.names]
        self.cache: tuple[Optional[np.ndarray], np.ndarray, Optional[str]] = (None, np.empty(0),
                                                                              None)
        self.jac_cache: tuple[Optional[np.ndarray], np.ndarray] = (None, np.empty((0, 0)))
        self.nfev = 0
        # the lowest-SSE point evaluated without error: lmfit ends a run stopped by its budget at
        # the *last* point evaluated, which may be a rejected trial step
        self.best: tuple[float, Optional[np.ndarray]] = (math.inf, None)

    def x_of(self, params: lmfit.Parameters) -> np.ndarray:
        """The point ``x`` of the fit problem (free parameters in ``problem.names`` order) that
        lmfit's ``params`` hold; not the simulator's full parameter vector
        (:attr:`~musclebench.model.combination.ModelParameters.vector`)."""
        return np.array([params[k].value for k in self.keys])

    def at(self, x: np.ndarray) -> tuple[np.ndarray, Optional[str]]:
        """Residuals at x and the reason they are a penalty (``FitProblem.safe_residuals``)."""
        cx, cr, cerr = self.cache
        if cx is not None and np.array_equal(cx, x):
            return cr.copy(), cerr
        r, err = self.problem.safe_residuals(x)
        self.nfev += 1
        if not err and float(r @ r) < self.best[0]:
            self.best = (float(r @ r), x.copy())
        self.cache = (x.copy(), r, err)
        return r.copy(), err

    def residual(self, params: lmfit.Parameters) -> np.ndarray:
        return self.at(self.x_of(params))[0]

    def jacobian(self, params: lmfit.Parameters) -> np.ndarray:
        x = self.x_of(params)
        jx, J = self.jac_cache
        if jx is not None and np.array_equal(jx, x):
            return J.copy()
        r0, _ = self.at(x)
        # a forward-difference Jacobian is k more residual evaluations; the exact one is one
        # integration of the augmented (sensitivity) system per trial, counted as one
        self.nfev += x.size if self.problem.jacobian_method == "fd" else 1
        J = self.problem.jacobian(x, r0)
        self.jac_cache = (x.copy(), J)
        return J.copy()


def _lmfit_parameters(problem: FitProblem, x: np.ndarray) -> lmfit.Parameters:
    params = lmfit.Parameters()
    for p, v in zip(problem.free, x):
        params.add(lmfit_name(p.name), value=float(v), min=p.lower, max=p.upper)
    return params


def fit_problem(problem: FitProblem, starts: int = DEFAULT_STARTS, seed: int = 0,
                max_nfev: int = DEFAULT_MAX_NFEV, refine: bool = True) -> FitResult:
    """Fit one problem from ``starts`` seeded starts and keep the best.

    Parameters
    ----------
    problem
        The fit problem.
    starts
        Number of starts (≥ 1).
    seed
        User seed; combined with the combination name.
    max_nfev
        Residual evaluations allowed per run of the local optimiser (each Jacobian counts as
        one evaluation in scipy's budget); a start is up to ``1 + RESTARTS`` runs.
    refine
        False: each start has its first run only and stays ``open`` (a comparison's first
        round; :func:`refine_fit` refines them).

    Returns
    -------
    FitResult
        ``status == "failed"`` with the reason if no start gave a finite, simulable optimum,
        or if law code raised anywhere in the fit.
    """
    # One BLAS thread: the Jacobians are tall and thin, and threaded BLAS on top of the
    # process-level parallelism of `compare` is 10-30x slower here (see README, Performance).
    with threadpool_limits(limits=1):
        return _fit_problem(problem, starts, seed, max_nfev, refine)


def _fit_problem(problem: FitProblem, starts: int, seed: int, max_nfev: int,
                 refine: bool = True) -> FitResult:
    comb = problem.combination
    if not problem.free:
        starts = 1
    starts = max(1, starts)
    cseed = combination_seed(seed, comb.name)
    run = _Starts(problem, max_nfev)
    try:
        run.run_all(list(start_points(problem, starts, cseed)), starts,
                    lambda: list(replacement_points(problem, REPLACEMENT_DRAWS * starts, cseed)),
                    refine=refine)
        return run.result()
    except LawRaisedError as exc:
        return run.failed(str(exc))


#: Starts whose end points lie within this relative distance (× max(abs(x), 1e-3 · bound range))
#: of each other in every parameter are the same point (a warm start is not run twice).
SAME_POINT_RTOL = 1e-6


def refine_fit(problem: FitProblem, previous: FitResult, max_nfev: int,
               warm: Sequence[Mapping[str, float]] = ()) -> FitResult:
    """Refine the ``open`` starts of a comparison's first round (``previous``) to convergence,
    the lowest SSE first, and run ``warm`` starts: the optima of other combinations, by
    qualified parameter name (parameters they do not have start at this problem's start
    values; a point equal to one already started from is skipped)."""
    with threadpool_limits(limits=1):
        run = _Starts(problem, max_nfev, previous)
        try:
            open_ = [i for i, s in enumerate(run.stops) if s == "open"]
            for i in sorted(open_, key=lambda i: (run.sse[i], i)):
                run.finish(run.resume(i))
            x0 = problem.x0
            span = problem.upper - problem.lower
            tried = [np.array(x, dtype=float) for x in run.start_x if len(x) == x0.size]
            for values in warm:
                x = np.array([float(values.get(n, v)) for n, v in zip(problem.names, x0)])
                x = np.clip(x, problem.lower + 1e-9 * span, problem.upper - 1e-9 * span)
                tol = SAME_POINT_RTOL * np.maximum(np.abs(x), 1e-3 * span)
                if any(np.all(np.abs(x - t) <= tol) for t in tried):
                    continue
                tried.append(x)
                out = run.begin(x)
                if isinstance(out, _Run):
                    run.finish(out)
            return run.result()
        except LawRaisedError as exc:
            return run.failed(str(exc))


def extend_fit(problem: FitProblem, previous: FitResult, more: int, starts: int, seed: int,
               max_nfev: int) -> FitResult:
    """Run ``more`` further starts of an earlier fit (``previous``, with ``starts`` requested
    starts) and merge them into it: the adaptive multi-start of a comparison.

    The further starts are the points of further seeded Latin hypercubes, batch b ≥ 1 of
    ``starts`` points drawn as :func:`start_points` draws its random ones but within
    [x/2^(b+1), x·2^(b+1)] of the preset (clipped to the bounds), so that they spread over the
    bounds as the batches go on. Start point j of the extension is always the same point, so
    extending in one go or in several gives the same result. Points that cannot be simulated are
    skipped and counted in ``n_rejected``; ``n_extra_drawn`` records how many were consumed.
    """
    with threadpool_limits(limits=1):
        cseed = combination_seed(seed, problem.combination.name)
        run = _Starts(problem, max_nfev, previous)
        j = previous.n_extra_drawn
        target = len(run.sse) + more
        try:
            while len(run.sse) < target and j < REPLACEMENT_DRAWS * (target + starts):
                batch, pos = 1 + j // starts, j % starts
                pts = _sample(problem, starts, (cseed + 104729 * batch) % (2**32),
                              2.0 ** (batch + 1), include_preset=False)
                out = run.begin(pts[pos])
                if isinstance(out, _Run):  # one at a time, so that the steps do not matter
                    run.finish(out)
                j += 1
            run.extra_drawn = j
            return run.result()
        except LawRaisedError as exc:
            run.extra_drawn = j
            return run.failed(str(exc))


@dataclass
class _Run:
    """A start being refined: its place in the start order, objective and current point."""

    index: int
    obj: "_Objective"
    x: np.ndarray
    sse: float = math.inf  # finite once a run ended at a point that can be simulated
    criterion: str = "none"
    stop: str = ""
    runs: int = 0


class _Starts:
    """The starts of one fit, run one at a time (optionally continuing an earlier fit)."""

    def __init__(self, problem: FitProblem, max_nfev: int,
                 previous: Optional[FitResult] = None):
        self.problem = problem
        self.max_nfev = max_nfev
        self.t0 = time.perf_counter()
        self.sse: list[float] = []
        self.stops: list[str] = []
        self.reasons: list[str] = []
        self.nfev = 0
        self.rejected = 0
        self.first_rejection = ""
        self.best: Optional[tuple[float, Any]] = None
        self.previous = previous
        self.extra_drawn = previous.n_extra_drawn if previous is not None else 0
        self.criteria: list[str] = []
        self.start_x: list[list[float]] = []
        self.start_runs: list[int] = []
        if previous is not None:
            self.sse = list(previous.start_sse)
            self.stops = list(previous.start_stops)
            self.criteria = list(previous.start_criteria)
            n = len(self.sse)
            self.start_x = (list(previous.start_x) + [[]] * n)[:n]
            self.start_runs = (list(previous.start_runs) + [0] * n)[:n]
            self.nfev = previous.nfev
            self.rejected = previous.n_rejected
            if not previous.ok:
                self.reasons.append(previous.message)

    def begin(self, x: np.ndarray) -> "str | _Run":
        """A start from x and its first run: ``"rejected"`` (x cannot be simulated: not a
        start), ``"failed"`` or ``"converged"`` (nothing to optimise), else the start, to be
        refined by :meth:`finish` (its place in the start order is kept)."""
        problem = self.problem
        obj = _Objective(problem)
        try:
            r0 = problem.residuals(x)
        except LawRaisedError:
            raise  # the whole fit fails
        except MusclebenchError as exc:
            self.reasons.append(str(exc))
            if not getattr(exc, "infeasible", False):  # a law's invalid value or exception
                return self._record(math.inf, "failed")
            self.rejected += 1
            self.first_rejection = self.first_rejection or str(exc)
            return "rejected"
        if not problem.free:
            self.best = (float(r0 @ r0), None)
            return self._record(float(r0 @ r0), "converged")  # nothing to optimise
        x = np.array(x, dtype=float)
        obj.cache, obj.best = (x.copy(), r0, None), (float(r0 @ r0), x.copy())
        run = _Run(len(self.sse), obj, x)
        self._record(math.inf, "failed")  # its place; filled in by finish()
        self._step(run)
        return run

    def _step(self, run: "_Run") -> None:
        """One run of the optimiser from ``run.x``; sets ``run.stop`` when the start ends."""
        obj = run.obj
        ftol = FTOL if run.runs == 0 else 0.1 * STATIONARY_RTOL  # a restart only tests
        run.runs += 1
        mini = lmfit.Minimizer(obj.residual, _lmfit_parameters(self.problem, run.x))
        try:
            new = mini.least_squares(jac=obj.jacobian, max_nfev=self.max_nfev, x_scale="jac",
                                     ftol=ftol, xtol=XTOL, gtol=GTOL)
            xn = obj.best[1]  # primed by begin() with the start point
            r, err = obj.at(xn)
            if err:
                raise MusclebenchError(err)
        except LawRaisedError:
            raise  # the whole fit fails
        except (MusclebenchError, ValueError, np.linalg.LinAlgError) as exc:
            # the start keeps the previous run's end point, which can be simulated
            self.reasons.append(str(exc))
            run.criterion, run.stop = "none", "failed"
            return
        previous = run.sse
        run.sse, run.criterion, run.x = float(r @ r), _criterion(new), xn
        if run.sse < self._best_sse():
            self.best = (run.sse, run.x)
        if previous - run.sse <= STATIONARY_RTOL * run.sse:
            run.stop = _stop_reason(run.criterion)

    def finish(self, run: "_Run") -> str:
        """Restart ``run`` from its end point until a restart shows no real progress left
        (``STATIONARY_RTOL``), it falls far behind the best start (``ABANDON_RATIO``), a
        restart fails, or the restarts run out (``budget``); record it in its place."""
        while not run.stop:
            if run.runs > RESTARTS:
                run.stop = "budget"  # still improving when the restarts ran out
            elif run.sse > ABANDON_RATIO * self._best_sse():
                run.stop = "abandoned"
            else:
                self._step(run)
        self._store(run)
        return run.stop

    def _store(self, run: "_Run") -> None:
        """Record ``run`` in its place (its stop, SSE, test, end point and runs)."""
        self.nfev += run.obj.nfev
        run.obj.nfev = 0
        self.sse[run.index], self.stops[run.index] = run.sse, run.stop
        self.criteria[run.index] = run.criterion
        self.start_x[run.index] = [float(v) for v in run.x]
        self.start_runs[run.index] = run.runs

    def resume(self, index: int) -> "_Run":
        """The ``open`` start ``index`` as a run to refine, from its end point."""
        x = np.array(self.start_x[index], dtype=float)
        obj = _Objective(self.problem)
        obj.best = (self.sse[index], x.copy())
        return _Run(index, obj, x, sse=self.sse[index], criterion=self.criteria[index],
                    runs=self.start_runs[index])

    def run_all(self, points: "list[np.ndarray]", wanted: int,
                more: Optional[Callable[[], "list[np.ndarray]"]] = None,
                refine: bool = True) -> None:
        """Begin starts from ``points`` until ``wanted`` starts have begun (``more()``: further
        points once a point is rejected), then refine them, the lowest SSE first, so that
        starts far behind the best are abandoned early. ``refine=False``: leave them ``open``
        after their first run (:func:`refine_fit` continues them)."""
        queue, runs, target = list(points), [], len(self.sse) + wanted
        extended = more is None
        while queue and len(self.sse) < target:
            out = self.begin(queue.pop(0))
            if isinstance(out, _Run):
                runs.append(out)
            elif out == "rejected" and not extended:
                queue.extend(more())
                extended = True
            if not self.problem.free and self.sse:
                break
        for run in sorted(runs, key=lambda r: (r.sse, r.index)):
            if refine:
                self.finish(run)
            else:
                if not run.stop:
                    run.stop = "open"
                self._store(run)

    def _best_sse(self) -> float:
        """The lowest SSE so far, the earlier fit's included."""
        best = self.best[0] if self.best else math.inf
        if self.previous is not None and self.previous.ok:
            best = min(best, self.previous.sse)
        return best

    def _record(self, sse: float, stop: str, criterion: str = "none") -> str:
        self.sse.append(sse)
        self.stops.append(stop)
        self.criteria.append(criterion)
        self.start_x.append([])
        self.start_runs.append(0)
        return stop

    def _common(self) -> dict[str, Any]:
        problem, prev = self.problem, self.previous
        seconds = time.perf_counter() - self.t0 + (prev.seconds if prev is not None else 0.0)
        return dict(free=problem.names, n_points=problem.n_points, k=len(problem.free),
                    n_starts=len(self.sse), n_rejected=self.rejected, start_sse=self.sse,
                    start_stops=self.stops, start_criteria=self.criteria, nfev=self.nfev,
                    seconds=seconds, start_x=self.start_x, start_runs=self.start_runs,
                    n_extra_drawn=self.extra_drawn)

    def failed(self, message: str) -> FitResult:
        """The fit failed as a whole (law code raised): no result, whatever the starts found."""
        comb = self.problem.combination
        return FitResult(comb.name, comb.key, "failed", message=message, **self._common())

    def result(self) -> FitResult:
        problem, comb = self.problem, self.problem.combination
        prev = self.previous
        common = self._common()
        if self.best is None and (prev is None or not prev.ok):
            reason = self.reasons[0] if self.reasons else "no start could be simulated"
            if not self.sse and self.rejected > 1:
                reason += (f" (and likewise at every one of the {self.rejected} start points "
                           "tried)")
            return FitResult(comb.name, comb.key, "failed", message=reason, **common)
        n_rej = self.rejected
        message = prev.message if prev is not None and prev.ok else ""
        if n_rej and (prev is None or n_rej != prev.n_rejected or not message):
            message = (f"{n_rej} start point{'s' if n_rej > 1 else ''} could not be simulated "
                       f"and {'were' if n_rej > 1 else 'was'} replaced"
                       + (f" (first: {self.first_rejection})" if self.first_rejection else ""))
        if self.best is None:  # the earlier fit's best stands
            assert prev is not None
            sse = prev.sse
            fields = dict(values=prev.values, stderr=prev.stderr,
                          stderr_naive=prev.stderr_naive, stderr_n_eff=prev.stderr_n_eff,
                          correlated=prev.correlated, at_bound=prev.at_bound,
                          residual_rho=prev.residual_rho, n_eff=prev.n_eff,
                          insensitive=prev.insensitive)
        else:
            sse, xbest = self.best
            at_bound: dict[str, str] = {}
            stderr: dict[str, Optional[float]] = {}
            correlated: list[tuple[str, str, float]] = []
            xb = problem.x0 if xbest is None else xbest
            r, err = problem.safe_residuals(xb)
            J = None
            if xbest is not None:
                J = problem.jacobian(xb, r) if not err else None
                at_bound = bound_hits(problem, xb, r if not err else None, J)
                stderr, correlated = _uncertainties(problem, xb, r, err, sse, at_bound, J)
            insensitive = [] if J is None else \
                [n for j, n in enumerate(problem.names) if not np.any(J[:, j])]
            rho, n_eff = residual_structure(problem, r, err)
            fields = dict(values=problem.values(xb), stderr_naive=stderr,
                          correlated=correlated, at_bound=at_bound, residual_rho=rho,
                          n_eff=n_eff, insensitive=insensitive)
        n_best = sum(1 for s in self.sse
                     if math.isfinite(s) and s <= sse * (1 + SAME_OPTIMUM_RTOL))
        # this fit's own N_eff; a comparison rescales to the N_eff of its criteria
        return FitResult(comb.name, comb.key, "ok", message=message, sse=sse, n_best=n_best,
                         **fields, **common).with_stderr_n_eff(fields["n_eff"])


def residual_structure(problem: FitProblem, r: np.ndarray, err: Optional[str] = None
                       ) -> tuple[dict[str, float], float]:
    """Lag-1 autocorrelation of each trial's residuals r (:meth:`FitProblem.safe_residuals`,
    with its error) and the effective sample size Σ n_i (1 − ρ_i)/(1 + ρ_i)
    (:func:`musclebench.fit.criteria.effective_size`)."""
    if err:
        return {}, math.nan
    rho: dict[str, float] = {}
    n_eff = 0.0
    for i, trial in enumerate(problem.trials):
        e = r[problem.offsets[i]:problem.offsets[i + 1]]
        rho[trial.label] = criteria.lag1_autocorrelation(e)
        n_eff += criteria.effective_size(e.size, rho[trial.label])
    return rho, n_eff


def _criterion(res) -> str:
    """Which of SciPy's tests stopped a run (see ``CRITERIA``)."""
    if getattr(res, "aborted", False):
        return "budget"
    return {0: "budget", 1: "gtol", 2: "ftol", 3: "xtol", 4: "ftol+xtol"}.get(
        getattr(res, "status", -1), "none")


def _stop_reason(criterion: str) -> str:
    """``converged`` for SciPy's gtol, ftol or xtol of a run that its restart did not improve
    on; ``budget``; else ``failed``."""
    if criterion in ("gtol", "ftol", "xtol", "ftol+xtol"):
        return "converged"
    return "budget" if criterion == "budget" else "failed"


def bound_hits(problem: FitProblem, x: np.ndarray, r: Optional[np.ndarray] = None,
               J: Optional[np.ndarray] = None) -> dict[str, str]:
    """Free parameters (switching times included) at a bound at the optimum x:
    ``{name: "lower" | "upper"}``.

    One rule for every fit (``BOUND_NEAR``): a value within ``BOUND_NEAR`` of its bound range
    from a bound is at that bound when the local quadratic model of the SSE puts the minimum on
    or beyond the bound — along the parameter alone, x_j − (J_jᵀr)/(J_jᵀJ_j) (the others held:
    the SSE's gradient points out of the box and its minimum lies outside), or with the others
    free, the Gauss–Newton step δ = −(JᵀJ)⁺ Jᵀr (the KKT condition of an active bound; a
    parameter it finds at a bound is held there and the step recomputed for the others, until
    no more are found). Either test suffices. An optimum just inside a bound has both steps ≈ 0 and is
    not at it, however close. ``r`` and ``J`` are the residuals and their Jacobian at x
    (computed if not given); if the residuals cannot be computed, a value within ``BOUND_RTOL``
    of its range from a bound is at it.
    """
    lo, hi = problem.lower, problem.upper
    near: dict[int, str] = {}
    for j, (v, a, b) in enumerate(zip(x, lo, hi)):
        span = b - a if math.isfinite(b - a) else max(abs(v), 1.0)
        if v - a <= BOUND_NEAR * span:
            near[j] = "lower"
        elif b - v <= BOUND_NEAR * span:
            near[j] = "upper"
    if not near:
        return {}
    if r is None:
        r, err = problem.safe_residuals(x)
        if err:
            return _close_to_bound(problem, x, near)
    if J is None:
        J = problem.jacobian(x, r)
    if not np.all(np.isfinite(J)):
        return _close_to_bound(problem, x, near)

    def beyond(j: int, step: float) -> bool:
        return x[j] + step <= lo[j] if near[j] == "lower" else x[j] + step >= hi[j]

    alone: dict[int, str] = {}
    for j in near:  # along the parameter alone, the others held
        curvature = float(J[:, j] @ J[:, j])
        if curvature > 0 and beyond(j, -float(J[:, j] @ r) / curvature):
            alone[j] = near[j]
    held: dict[int, str] = {}
    while True:  # with the others re-optimised
        free = [j for j in range(x.size) if j not in held]
        step = np.zeros(x.size)
        if free:
            Jf = J[:, free]
            norms = np.linalg.norm(Jf, axis=0)
            norms[norms == 0] = 1.0
            d, *_ = np.linalg.lstsq(Jf / norms, -r, rcond=1e-12)
            step[free] = d / norms
        found = {j: side for j, side in near.items() if j not in held and beyond(j, step[j])}
        if not found:
            break
        held.update(found)
    held.update(alone)
    return {problem.names[j]: side for j, side in sorted(held.items())}


def _close_to_bound(problem: FitProblem, x: np.ndarray, near: dict[int, str]) -> dict[str, str]:
    """The fallback of :func:`bound_hits`: candidates within ``BOUND_RTOL`` of a bound."""
    lo, hi = problem.lower, problem.upper
    out = {}
    for j, side in near.items():
        span = hi[j] - lo[j] if math.isfinite(hi[j] - lo[j]) else max(abs(x[j]), 1.0)
        gap = x[j] - lo[j] if side == "lower" else hi[j] - x[j]
        if gap <= BOUND_RTOL * span:
            out[problem.names[j]] = side
    return out


def _uncertainties(problem: FitProblem, x: np.ndarray, r0: np.ndarray, err: Optional[str],
                   sse: float, at_bound: dict[str, str], J_full: Optional[np.ndarray] = None
                   ) -> tuple[dict[str, Optional[float]], list[tuple[str, str, float]]]:
    """Naive standard errors and strong correlations at the optimum x, from the Jacobian
    (``J_full``, computed if not given).

    cov = s² (JᵀJ)⁻¹ with s² = SSE/(N − k), over the parameters *not* at a bound (a parameter
    at a bound is held there: its standard error is ``None`` and it is named in ``at_bound``,
    so that the others keep theirs). ``None`` also for a singular information matrix. Every
    residual counts as independent here; :meth:`FitResult.with_stderr_n_eff` scales them for
    the residuals' autocorrelation.
    """
    names = problem.names
    stderr: dict[str, Optional[float]] = {n: None for n in names}
    correlated: list[tuple[str, str, float]] = []
    inner = [j for j, n in enumerate(names) if n not in at_bound]
    dof = problem.n_points - len(names)
    if not inner or dof <= 0 or err:
        return stderr, correlated
    try:
        J = (problem.jacobian(x, r0) if J_full is None else J_full)[:, inner]
    except MusclebenchError as exc:  # a law's exception fails the fit; else no standard errors
        if isinstance(exc, LawRaisedError):
            raise
        return stderr, correlated
    scale = np.sqrt(np.sum(J * J, axis=0))
    if not np.all(np.isfinite(scale)):
        return stderr, correlated
    # a parameter the residuals do not depend on at all (an exact zero column of the
    # sensitivities) has no standard error; it is held aside so that the others keep theirs
    # (its column is zero, so it does not change theirs). FitResult.insensitive names it.
    keep = [a for a in range(len(inner)) if scale[a] > 0]
    if not keep:
        return stderr, correlated
    inner = [inner[a] for a in keep]
    J, scale = J[:, keep], scale[keep]
    Js = J / scale
    try:
        cov = np.linalg.inv(Js.T @ Js) * (sse / dof)
    except np.linalg.LinAlgError:
        return stderr, correlated
    d = np.diag(cov)
    if not np.all(np.isfinite(d)) or np.any(d <= 0):
        return stderr, correlated
    se = np.sqrt(d)
    for a, j in enumerate(inner):
        stderr[names[j]] = float(se[a] / scale[a])
    corr = cov / np.outer(se, se)
    for a in range(len(inner)):
        for b in range(a + 1, len(inner)):
            c = float(corr[a, b])
            if abs(c) >= CORRELATION_FLAG:
                pair = sorted((names[inner[a]], names[inner[b]]))
                correlated.append((pair[0], pair[1], c))
    return stderr, correlated
