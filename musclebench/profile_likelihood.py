"""Profile likelihoods: which parameters a protocol determines, with 95 % intervals.

For one combination fitted to a dataset, the profile of a free model parameter θ is the best
fit with θ held at each value of a grid, the other parameters (switching times included)
re-optimised from the neighbouring grid point's optimum. Its deviance is measured on the
residual-corrected likelihood of the comparison (docs/fitting.md, "Evidence that respects the
residuals"):

    D(θ) = N_eff · ln(SSE(θ) / SSE_min),

with N_eff the effective sample size of the best fit's residuals; with white noise N_eff ≈ N and
D is the usual −2 Δlog L of Gaussian least squares. The 95 % interval is where D stays below the
χ²₁ quantile 3.84 (pointwise, one parameter at a time), its ends interpolated linearly between
the grid points around the crossing. A parameter is

- ``identifiable``: D crosses the threshold on both sides of the estimate;
- ``one-sided``: on one side only (the interval reaches a bound on the other);
- ``flat``: on neither side within the bounds (the data do not determine it).

The grid walks outward from the estimate in each direction, steps growing geometrically from a
first step of one standard error (or 5 % of the value when there is none), until D exceeds the
threshold, the bound is reached, or ``points`` steps are used. If a profile finds a lower SSE
than the fit, the fit was not at the global optimum: every deviance is then measured from the
lowest SSE found and the result says so.

Each parameter's profile is an independent task on the executors of
:func:`musclebench.comparison.compare`; with ``output`` every finished profile is saved at once
(``profiles/<parameter>.json``, with a fingerprint of everything it depends on) and
``resume=True`` reuses those that match.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

from .comparison import CompareSettings, compare, problem_for
from .comparison import fit_fingerprint
from .errors import FitError, MusclebenchError
from .fit.optimise import FitResult, fit_problem
from .fit.problem import fitted_model_names
from .model.combination import Combination
from .files import digest, safe_filename
from .resumable import run_resumable

__all__ = ["THRESHOLD_95", "threshold", "ProfilePoint", "ParameterProfile", "ProfileResult",
           "profile_parameter", "profile"]

#: χ²₁ 0.95 quantile: the deviance bound of a pointwise 95 % profile-likelihood interval.
THRESHOLD_95 = 3.841458820694124


def threshold(level: float = 0.95, df: int = 1) -> float:
    """Deviance bound of a profile interval at confidence ``level``: the χ²_df quantile. df = 1
    gives pointwise intervals (one parameter at a time); df = the number of parameters gives
    simultaneous ones (projections of the joint confidence region: all of them cover their
    true values together with probability ``level``)."""
    from scipy.stats import chi2

    if not 0.0 < level < 1.0:
        raise FitError(f"--level must lie strictly between 0 and 1, got {level}")
    return float(chi2.ppf(level, df))
#: Grid steps per side (at most), and their growth factor.
DEFAULT_POINTS = 10
STEP_GROWTH = 1.6
#: First step when the fit gives no standard error: this fraction of max(|value|, 1e-3·range).
FALLBACK_STEP = 0.05
KINDS = ("identifiable", "one-sided", "flat")


@dataclass
class ProfilePoint:
    """The best fit with the parameter held at ``value``."""

    value: float
    sse: float
    status: str  # "ok" or "failed"
    message: str = ""
    deviance: float = math.nan


@dataclass
class ParameterProfile:
    """The profile of one parameter: its grid, 95 % interval and class (module docstring)."""

    parameter: str
    estimate: float
    lower_bound: float
    upper_bound: float
    points: list[ProfilePoint] = field(default_factory=list)
    interval: tuple[Optional[float], Optional[float]] = (None, None)
    kind: str = "flat"
    sse_min: float = math.nan
    n_eff: float = math.nan
    lower_sse_found: bool = False
    threshold: float = THRESHOLD_95  # the deviance bound of the interval
    #: why the walk ended on each side: "crossed" (the threshold), "bound", "grid" (``points``
    #: used up) or "failed" (a grid point could not be fitted)
    ends: tuple[str, str] = ("", "")
    status: str = "ok"  # "failed": the profile's task was lost (message says why)
    message: str = ""
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["interval"] = list(self.interval)
        d["ends"] = list(self.ends)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "ParameterProfile":
        d = dict(d)
        d["points"] = [ProfilePoint(**{k: (math.nan if v is None and k in ("sse", "deviance")
                                           else v) for k, v in p.items()})
                       for p in d.get("points", [])]
        d["interval"] = tuple(d.get("interval", (None, None)))
        d["ends"] = tuple(d.get("ends", ("", "")))
        for k in ("sse_min", "n_eff"):
            if d.get(k) is None:
                d[k] = math.nan
        return cls(**d)

    def rows(self) -> list[dict[str, Any]]:
        """CSV rows, one per grid point (the estimate included), by value."""
        return [{"parameter": self.parameter, "value": p.value, "sse": p.sse,
                 "deviance": p.deviance, "status": p.status, "message": p.message}
                for p in sorted(self.points, key=lambda p: p.value)]


@dataclass
class ProfileResult:
    """Profiles of several parameters of one fitted combination."""

    dataset_name: str
    dataset_hash: str
    combination: str
    settings: CompareSettings
    fit: FitResult
    profiles: dict[str, ParameterProfile]
    level: float = 0.95
    simultaneous: bool = False

    @property
    def bound(self) -> float:
        """The deviance bound of the intervals (see :func:`threshold`)."""
        first = next(iter(self.profiles.values()), None)
        return first.threshold if first is not None else \
            threshold(self.level, len(self.profiles) if self.simultaneous else 1)

    @property
    def level_text(self) -> str:
        kind = "simultaneous" if self.simultaneous else "pointwise"
        return f"{kind} {100 * self.level:g} %"

    def interval_rows(self) -> list[dict[str, Any]]:
        rows = []
        for name, p in self.profiles.items():
            lo, hi = p.interval
            rows.append({"parameter": name, "estimate": p.estimate,
                         "stderr": self.fit.stderr.get(name),
                         "stderr_naive": self.fit.stderr_naive.get(name),
                         "lower_95": lo, "upper_95": hi,
                         "kind": p.kind if p.status == "ok" else "failed",
                         "lower_end": p.ends[0], "upper_end": p.ends[1],
                         "bounds": f"[{p.lower_bound:g}, {p.upper_bound:g}]",
                         "points": len(p.points),
                         "failed_points": sum(q.status != "ok" for q in p.points),
                         "lower_sse_found": p.lower_sse_found, "message": p.message})
        return rows

    def to_dict(self) -> dict[str, Any]:
        return {"analysis": "profile likelihood", "level": self.level,
                "simultaneous": self.simultaneous, "threshold": self.bound,
                "deviance": "N_eff ln(SSE/SSE_min)",
                "dataset": {"name": self.dataset_name, "sha256": self.dataset_hash},
                "combination": self.combination, "settings": self.settings.to_dict(),
                "fit": self.fit.to_dict(), "intervals": self.interval_rows(),
                "profiles": {n: p.to_dict() for n, p in self.profiles.items()}}


def _first_step(fit: FitResult, name: str, lower: float, upper: float) -> float:
    """One standard error on the likelihood of the deviance (the naive one × sqrt(N/N_eff),
    N_eff the fit's, as :attr:`ParameterProfile.n_eff`: the same scaling as the fit's
    ``stderr`` in a comparison of this one combination); else ``FALLBACK_STEP`` of the
    value; half the range for a parameter the residuals do not depend on at the optimum
    (:attr:`~musclebench.fit.optimise.FitResult.insensitive`: its profile is flat)."""
    estimate = fit.values[name]
    if name in fit.insensitive:
        return 0.5 * (upper - lower)
    stderr = fit.stderr_naive.get(name, fit.stderr.get(name))
    scale = max(abs(estimate), 1e-3 * (upper - lower))
    if stderr is not None and math.isfinite(stderr) and stderr > 0:
        if math.isfinite(fit.n_eff) and fit.n_eff > 0:
            stderr *= math.sqrt(fit.n_points / fit.n_eff)
        return min(max(stderr, 1e-3 * scale), 0.5 * (upper - lower))
    return FALLBACK_STEP * scale


def profile_parameter(dataset, combination: Combination, settings: CompareSettings,
                      fit: FitResult, name: str, points: int = DEFAULT_POINTS,
                      bound: float = THRESHOLD_95) -> ParameterProfile:
    """Profile of parameter ``name`` around the fit ``fit`` (see the module docstring).

    Each grid point is a fit with ``name`` fixed (the comparison's settings otherwise), one
    start from the previous point's optimum, so the walk follows the valley of the optimum.
    """
    t0 = time.perf_counter()
    problem = problem_for(dataset, combination, settings)
    free = {p.name: p for p in problem.free}
    if name not in free or free[name].kind != "model":
        raise FitError(f"{combination.name}: {name!r} is not a free model parameter of this fit "
                       f"(free: {', '.join(n for n, p in free.items() if p.kind == 'model')})")
    lower, upper = free[name].lower, free[name].upper
    estimate = fit.values[name]
    step0 = _first_step(fit, name, lower, upper)
    out = ParameterProfile(name, estimate, lower, upper, sse_min=fit.sse, n_eff=fit.n_eff,
                           threshold=bound)
    out.points.append(ProfilePoint(estimate, fit.sse, "ok"))
    n_eff = fit.n_eff if math.isfinite(fit.n_eff) else float(fit.n_points)
    ends = []
    for direction in (-1.0, 1.0):
        warm = dict(fit.values)
        value, step, end = estimate, step0, "grid"
        for _ in range(points):
            if (direction < 0 and value <= lower) or (direction > 0 and value >= upper):
                end = "bound"
                break
            value = min(max(value + direction * step, lower), upper)
            step *= STEP_GROWTH
            point, warm_next = _point(dataset, combination, settings, name, value, warm)
            out.points.append(point)
            if point.status != "ok":
                end = "failed"
                break
            warm = warm_next
            if n_eff * math.log(point.sse / fit.sse) > bound:
                end = "crossed"
                break
        else:
            if value in (lower, upper):
                end = "bound"
        ends.append(end)
    out.ends = (ends[0], ends[1])
    sse_min = min([p.sse for p in out.points if p.status == "ok"])
    out.lower_sse_found = sse_min < fit.sse * (1 - 1e-9)
    out.sse_min = sse_min
    for p in out.points:
        if p.status == "ok":
            p.deviance = n_eff * math.log(p.sse / sse_min)
    out.interval, out.kind = _interval(out, estimate)
    out.seconds = time.perf_counter() - t0
    return out


def _point(dataset, combination: Combination, settings: CompareSettings, name: str,
           value: float, warm: dict[str, float]
           ) -> tuple[ProfilePoint, dict[str, float]]:
    """The fit at one grid point, and its optimum (the next point's start)."""
    held = settings.holding({name: value})
    try:
        problem = problem_for(dataset, combination, held,
                              start={k: v for k, v in warm.items() if k != name})
        res = fit_problem(problem, starts=1, seed=settings.seed, max_nfev=settings.max_nfev)
    except MusclebenchError as exc:
        return ProfilePoint(value, math.nan, "failed", str(exc)), warm
    if not res.ok:
        return ProfilePoint(value, math.nan, "failed", res.message), warm
    return ProfilePoint(value, res.sse, "ok"), res.values


def _interval(prof: ParameterProfile, estimate: float
              ) -> tuple[tuple[Optional[float], Optional[float]], str]:
    """Interval ends where the deviance crosses the threshold on each side (``None``: no
    crossing), interpolated linearly in sqrt(D) — exact for a quadratic profile — and the
    class."""
    ends: list[Optional[float]] = []
    for side in (-1, 1):
        pts = sorted((p for p in prof.points if (p.value - estimate) * side >= 0),
                     key=lambda p: abs(p.value - estimate))
        end = None
        for inner, outer in zip(pts, pts[1:]):
            if outer.status != "ok":
                break
            if outer.deviance > prof.threshold:
                r0, r1 = math.sqrt(max(inner.deviance, 0.0)), math.sqrt(outer.deviance)
                f = (math.sqrt(prof.threshold) - r0) / (r1 - r0) if r1 > r0 else 1.0
                end = inner.value + min(max(f, 0.0), 1.0) * (outer.value - inner.value)
                break
        ends.append(end)
    crossed = sum(e is not None for e in ends)
    return (ends[0], ends[1]), KINDS[2 - crossed]


def _fingerprint(dataset_hash: str, combination: Combination, settings: CompareSettings,
                 fit: FitResult, name: str, points: int, bound: float) -> str:
    """The comparison's fingerprint of the fit (version, data, settings, code), with the fit
    found and the profile's own settings."""
    parts = [fit_fingerprint(dataset_hash, combination, settings), "profile", fit.sse,
             sorted(fit.values.items()), name, points, bound, STEP_GROWTH]
    return digest(parts)


def profile(dataset, combination: Combination, parameters: Optional[Sequence[str]] = None,
            points: int = DEFAULT_POINTS, *, level: float = 0.95,
            simultaneous: bool = False, jobs: int = 1, scheduler: Optional[str] = None,
            output: Optional[str | Path] = None, resume: bool = False,
            progress: Optional[Callable[[int, int, Any], None]] = None,
            fit_timeout: Optional[float] = None, **options: Any) -> ProfileResult:
    """Profile likelihoods of ``parameters`` (default: every free model parameter) of
    ``combination`` on ``dataset`` (module docstring).

    Parameters
    ----------
    dataset, combination
        The data and the combination to fit.
    parameters
        Qualified names of free model parameters (default: all of them).
    points
        Grid points per side at most.
    level, simultaneous
        Confidence level of the intervals; pointwise (default: each covers its parameter's true
        value with probability ``level``) or simultaneous (all of them together; the
        threshold is the χ² quantile with one degree of freedom per profiled parameter).
    jobs, scheduler, fit_timeout
        Executors, as for :func:`musclebench.comparison.compare` (one task per parameter).
    output, resume
        Directory for the fit (``fits/``) and each finished profile (``profiles/``); reuse
        those that match.
    progress
        ``progress(done, total, profile)`` after each parameter.
    **options
        The fit's settings, as the keyword arguments of
        :func:`~musclebench.comparison.compare` (``starts``, ``switching``, ``fit``, ``fix``,
        ``bounds``, …); each profile point is fitted with the same settings.

    Returns
    -------
    ProfileResult
    """
    if points < 1:
        raise FitError(f"--points must be at least 1, got {points}")
    threshold(level)  # before the fit: the level, and that the names to profile are free
    # model parameters of it
    model = fitted_model_names(combination, dataset.fixed_parameters, options.get("fit"),
                               options.get("fix"))
    names = list(parameters) if parameters else model
    unknown = [n for n in names if n not in model]
    if unknown:
        held = [n for n in unknown if n in dataset.fixed_parameters or n in
                (options.get("fix") or {})]
        hint = (f"; {', '.join(held)} held fixed (by the dataset or --fix): to profile a "
                "parameter, fit it (--fit, docs/fitting.md)") if held else ""
        raise FitError(f"--parameter: {', '.join(unknown)} not a free model parameter of "
                       f"{combination.name} here (free: {', '.join(model) or 'none'}){hint}")
    ranking = compare(dataset, combos=[combination], jobs=jobs, scheduler=scheduler,
                      output=output, resume=resume, fit_timeout=fit_timeout, **options)
    settings = ranking.settings
    fit = ranking.results[combination.name]
    if not fit.ok:
        raise FitError(f"{combination.name}: the fit to profile failed: {fit.message}")
    bound = threshold(level, len(names) if simultaneous else 1)
    dataset_hash = dataset.sha256()
    found = run_resumable(
        names, lambda n: (profile_parameter, (dataset, combination, settings, fit, n, points,
                                              bound)),
        directory=Path(output) / "profiles" if output is not None else None,
        filename=lambda n: f"{safe_filename(n)}.json",
        fingerprint=lambda n: _fingerprint(dataset_hash, combination, settings, fit, n, points,
                                           bound),
        to_dict=lambda prof: prof.to_dict(), from_dict=ParameterProfile.from_dict,
        lost=lambda n, reason: ParameterProfile(n, fit.values[n], math.nan, math.nan,
                                                status="failed", message=reason),
        keep=lambda prof: prof.status == "ok", resume=resume, progress=progress, jobs=jobs,
        scheduler=scheduler, timeout=fit_timeout or None)
    ordered = {n: found[n] for n in names}
    return ProfileResult(dataset.name, dataset_hash, combination.name, settings, fit, ordered,
                         level, simultaneous)
