"""Electromechanical delay (EMD): when force starts to rise and to fall, from force alone.

Three estimates per trial, side by side (docs/analyses.md explains the choice):

1. **Model-free force onset / force-fall onset** — a two-phase regression change point. Near
   each switch the force is modelled as a linear baseline that is joined, at the change point τ,
   by a power-law departure: F(t) = b + s·(t − t₀) ± a·(t − τ)₊^p, p ∈ [1, 6]. b, s, a are
   linear and solved exactly; τ and p are profiled on a grid (τ at ``grid`` resolution, then
   refined ten times finer). τ̂ minimises the residual sum of squares; its 68 % interval is the
   likelihood profile {τ : SSE(τ) − SSE_min ≤ σ̂²} (χ²₁, σ̂ known), optionally also a residual
   bootstrap. The noise level σ̂ is estimated from the data: the MAD of the residuals of local
   linear interpolation between neighbours (works for irregular sampling; the signal's
   curvature contributes negligibly at 1 kHz).
2. **Calibrated switching time** — the force onset is *not* the switching time: after t_on the
   activation must build up (Hatze: q − q₀ ∝ (t − t_on)^ν, the force departs even more slowly)
   so the detectable departure from baseline lags the switch by a detection delay that grows
   with noise and shrinks with amplitude. The switching time is estimated by a wide-window
   change point (:data:`CALIBRATION_SETTINGS`, far less noisy) minus its median delay on noisy
   simulations (σ̂, the trial's sample times) of a reference model switched exactly at the
   nominal times. It therefore depends on the reference model (fitted values when given).
3. **Model-based switching times** — the switching times of a fit (``switch.<trial>.t_on``,
   ``switch.<trial>.t_off``), from :func:`musclebench.fit.optimise.fit_problem` or a JSON file
   written by ``musclebench compare --output``.

EMD = estimate − nominal stimulation time, for switch-on and switch-off.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from ..errors import MusclebenchError, SimulationError
from ..forward import TrialSetup, forces_at
from ..simulate import Protocol

__all__ = ["noise_level", "ChangePoint", "change_point", "TrialEMD", "EMDResult", "emd",
           "detection_delay", "fit_switching", "DetectorSettings"]

P_GRID = np.arange(1.0, 6.0001, 0.5)


def noise_level(time: np.ndarray, force: np.ndarray) -> float:
    """Noise sd [N] from the MAD of local linear-interpolation residuals.

    r_i = F_i − [(1 − w) F_{i−1} + w F_{i+1}], w = (t_i − t_{i−1})/(t_{i+1} − t_{i−1});
    for white noise var r_i = σ²(1 + w² + (1 − w)²), so σ̂ = 1.4826·median|r_i/√(1+w²+(1−w)²)|.
    """
    t = np.asarray(time, float)
    f = np.asarray(force, float)
    if t.size < 5:
        return float("nan")
    w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
    r = f[1:-1] - ((1 - w) * f[:-2] + w * f[2:])
    r = r / np.sqrt(1 + w**2 + (1 - w) ** 2)
    return float(1.4826 * np.median(np.abs(r - np.median(r))))


@dataclass
class ChangePoint:
    """A two-phase regression change point.

    Attributes
    ----------
    tau
        Change point [s] (``None`` if not estimable).
    ci
        68 % likelihood-profile interval (lo, hi) [s].
    se
        Half width of ``ci`` [s]; with ``bootstrap`` > 0 the bootstrap sd instead.
    p
        Power of the departure at τ̂.
    window
        Fitting window (start, end) [s].
    n
        Points in the window.
    reason
        Why ``tau`` is None.
    """

    tau: Optional[float]
    ci: Optional[tuple[float, float]] = None
    se: Optional[float] = None
    p: Optional[float] = None
    window: Optional[tuple[float, float]] = None
    n: int = 0
    bootstrap_sd: Optional[float] = None
    reason: Optional[str] = None


def change_point(time: np.ndarray, force: np.ndarray, window: tuple[float, float],
                 search: tuple[float, float], sigma: float, direction: int = 1,
                 grid: float = 2e-4, bootstrap: int = 0, seed: int = 0,
                 powers: np.ndarray = P_GRID) -> ChangePoint:
    """Change point of a linear baseline followed by a power-law departure.

    Parameters
    ----------
    time, force
        Samples (any spacing).
    window
        Samples used (start, end) [s].
    search
        Range of τ searched [s].
    sigma
        Noise sd [N] for the likelihood-profile interval.
    direction
        +1 for a rise, −1 for a fall (a must be of that sign; fits of the wrong sign are
        rejected).
    bootstrap
        Number of residual-bootstrap replicates (0: profile interval only).
    """
    t = np.asarray(time, float)
    f = np.asarray(force, float)
    sel = (t >= window[0]) & (t <= window[1])
    t, f = t[sel], f[sel]
    cp = ChangePoint(None, window=(float(window[0]), float(window[1])), n=int(t.size))
    if t.size < 8:
        cp.reason = f"only {t.size} samples in the window"
        return cp
    lo, hi = max(search[0], t[0]), min(search[1], t[-1])
    if hi - lo < grid:
        cp.reason = "search range empty (no samples before the change)"
        return cp
    tau_hat, p_hat, sse_min, taus, sse = _fit_tau(t, f, lo, hi, grid, powers, direction)
    if tau_hat is None:
        cp.reason = "no departure of the expected sign"
        return cp
    cp.tau, cp.p = float(tau_hat), float(p_hat)
    if sigma > 0 and math.isfinite(sigma):
        inside = taus[sse - sse_min <= sigma**2]
        cp.ci = (float(inside.min()), float(inside.max()))
        cp.se = 0.5 * (cp.ci[1] - cp.ci[0])
    if bootstrap > 0:
        fitted, resid = _fitted(t, f, tau_hat, p_hat)
        rng = np.random.default_rng(seed)
        est = []
        for _ in range(bootstrap):
            fb = fitted + rng.choice(resid, size=resid.size, replace=True)
            tb, *_ = _fit_tau(t, fb, lo, hi, grid * 2, powers, direction)
            if tb is not None:
                est.append(tb)
        if len(est) > 1:
            cp.bootstrap_sd = float(np.std(est, ddof=1))
            cp.se = cp.bootstrap_sd
    if cp.tau <= lo + 0.5 * grid:
        cp.reason = "change point at the start of the search range (rise began earlier?)"
    return cp


def _fit_tau(t, f, lo, hi, grid, powers, direction):
    taus = np.arange(lo, hi + 0.5 * grid, grid)
    sse, pb = _signed_profile(t, f, taus, powers, direction)
    if not np.isfinite(sse).any():
        return None, None, None, taus, sse
    k = int(np.argmin(sse))
    fine = np.arange(max(lo, taus[k] - grid), min(hi, taus[k] + grid) + 1e-12, grid / 10)
    sse_f, pb_f = _signed_profile(t, f, fine, powers, direction)
    kf = int(np.argmin(sse_f))
    taus_all = np.concatenate([taus, fine])
    sse_all = np.concatenate([sse, sse_f])
    order = np.argsort(taus_all)
    return fine[kf], pb_f[kf], sse_f[kf], taus_all[order], sse_all[order]


def _signed_profile(t, f, taus, powers, direction):
    """Profile restricted to departures of the right sign (a·direction > 0)."""
    sse_best = np.full(taus.size, np.inf)
    p_best = np.full(taus.size, np.nan)
    for p in powers:
        sse, a = _profile_one(t, f, taus, p)
        ok = np.sign(a) == direction
        better = ok & (sse < sse_best)
        sse_best[better] = sse[better]
        p_best[better] = p
    return sse_best, p_best


def _profile_one(t, f, taus, p):
    tc = t - t[0]
    n = t.size
    d = np.clip(t[None, :] - taus[:, None], 0.0, None) ** p
    # Orthogonalise the departure column against [1, tc] (closed form): residual SSE after
    # fitting the baseline minus the explained part of the departure column.
    X = np.column_stack([np.ones(n), tc])
    Q, _ = np.linalg.qr(X)
    fr = f - Q @ (Q.T @ f)
    dr = d - (d @ Q) @ Q.T
    dd = np.einsum("ij,ij->i", dr, dr)
    df = dr @ fr
    with np.errstate(divide="ignore", invalid="ignore"):
        a = np.where(dd > 1e-300, df / dd, 0.0)
        sse = fr @ fr - np.where(dd > 1e-300, df**2 / dd, 0.0)
    return sse, a


def _fitted(t, f, tau, p):
    d = np.clip(t - tau, 0.0, None) ** p
    X = np.column_stack([np.ones_like(t), t - t[0], d])
    c, *_ = np.linalg.lstsq(X, f, rcond=None)
    fit = X @ c
    return fit, f - fit


# -- the per-trial detector ------------------------------------------------------------------

@dataclass
class DetectorSettings:
    """Windows of the detector, relative to the nominal switching times.

    The onset window runs from ``t_on − pre`` (at least 5 samples) to the first sample at which
    the force exceeds baseline + ``frac`` × (plateau − baseline); τ is searched in
    [t_on − search_before, that sample]. The fall window runs from ``t_off − pre_off`` to the
    first sample after t_off at which the force has fallen by ``frac_off`` × (plateau − final
    force); τ is searched from t_off − search_before_off.
    """

    pre: float = 0.08
    frac: float = 0.25
    search_before: float = 0.03
    pre_off: float = 0.04
    search_before_off: float = 0.02
    frac_off: float = 0.25
    grid: float = 5e-4
    bootstrap: int = 0


#: Detector used for the calibrated switching times: wide windows (75 % of the rise, 90 % of
#: the fall) make the change point far less noisy; it is then no longer a "force onset" (the
#: power law fitted over most of the rise extrapolates to before the switch), but after
#: subtracting the simulated detection delay it estimates the switching time (tuned on
#: synthetic piglet data, docs/analyses.md).
CALIBRATION_SETTINGS = DetectorSettings(pre=0.08, frac=0.75, search_before=0.05, pre_off=0.1,
                                        search_before_off=0.05, frac_off=0.9)


def _detect(time, force, t_on_nom, t_off_nom, sigma, s: DetectorSettings, seed=0):
    t = np.asarray(time, float)
    f = np.asarray(force, float)
    out: dict[str, ChangePoint] = {}
    # --- onset (sparse, e.g. digitised, curves: the window reaches back >= 5 samples)
    start_on = _window_start(t, t_on_nom, s.pre, 0.0)
    pre = (t < t_on_nom) & (t >= start_on)
    stim = (t >= t_on_nom) & (t < t_off_nom)
    if pre.sum() < 3 or not stim.any():
        why = ("recording starts after the stimulus" if not np.any(t < t_on_nom)
               else f"only {int(pre.sum())} samples before the stimulus")
        out["on"] = ChangePoint(None, reason=f"no pre-stimulus baseline ({why})")
    else:
        base = float(np.median(f[pre]))
        plateau = float(np.max(f[stim]))
        thr = base + s.frac * (plateau - base)
        above = np.nonzero(stim & (f > thr))[0]
        if plateau - base < 5 * sigma or not above.size:
            out["on"] = ChangePoint(None, reason="no rise above the noise")
        else:
            end = float(t[above[0]])
            out["on"] = change_point(t, f, (start_on, end),
                                     (t_on_nom - s.search_before, end), sigma, +1, s.grid,
                                     s.bootstrap, seed)
    # --- fall
    start_off = _window_start(t, t_off_nom, s.pre_off, 0.5 * (t_on_nom + t_off_nom))
    before = (t >= start_off) & (t < t_off_nom)
    after = t >= t_off_nom
    if before.sum() < 3 or after.sum() < 3:
        out["off"] = ChangePoint(None, reason="no samples around switch-off")
    else:
        plateau = float(np.median(f[before]))
        final = float(np.min(f[after]))
        thr = plateau - s.frac_off * (plateau - final)
        below = np.nonzero(after & (f < thr))[0]
        if plateau - final < 5 * sigma or not below.size:
            out["off"] = ChangePoint(None, reason="no fall above the noise")
        else:
            end = float(t[below[0]])
            out["off"] = change_point(t, f, (start_off, end),
                                      (t_off_nom - s.search_before_off, end), sigma, -1, s.grid,
                                      s.bootstrap, seed + 1)
    return out


def _window_start(t: np.ndarray, nominal: float, pre: float, earliest: float) -> float:
    """``nominal − pre``, moved back so that the window holds >= 5 samples before
    ``nominal`` (never before ``earliest``)."""
    start = nominal - pre
    before = t[(t < nominal) & (t >= earliest)]
    k = min(5, before.size)
    if k and np.sum(before >= start) < k:
        start = float(before[-k])
    return start


def detection_delay(comb, params, l_mtc: float, time: np.ndarray, protocol: Protocol,
                    sigma: float, settings: Optional[DetectorSettings] = None,
                    replicates: int = 10, seed: int = 0) -> dict[str, Optional[float]]:
    """Median delay (change point − switching time) of the detector on simulated data.

    The reference model is switched exactly at ``protocol`` and sampled at ``time``; Gaussian
    noise of sd ``sigma`` is added (``replicates`` seeded draws; none if sigma is 0).
    """
    s = settings or DetectorSettings()
    s = DetectorSettings(**{**s.__dict__, "bootstrap": 0})
    t = np.asarray(time, float)
    t = t[(t >= 0) & (t <= protocol.t_end)]
    clean = forces_at(comb, params, [TrialSetup("ice", l_mtc, t, protocol)])[0]
    rng = np.random.default_rng(seed)
    n = replicates if sigma > 0 else 1
    d_on, d_off = [], []
    for _ in range(n):
        f = clean + (rng.normal(0.0, sigma, t.size) if sigma > 0 else 0.0)
        cps = _detect(t, f, protocol.t_on, protocol.t_off, sigma, s)
        if cps["on"].tau is not None:
            d_on.append(cps["on"].tau - protocol.t_on)
        if cps["off"].tau is not None:
            d_off.append(cps["off"].tau - protocol.t_off)
    return {"on": float(np.median(d_on)) if d_on else None,
            "off": float(np.median(d_off)) if d_off else None,
            "on_sd": float(np.std(d_on, ddof=1)) if len(d_on) > 1 else None,
            "off_sd": float(np.std(d_off, ddof=1)) if len(d_off) > 1 else None}


@dataclass
class TrialEMD:
    """EMD estimates of one trial (times in s; EMD = estimate − nominal)."""

    trial: str
    l_mtc: float
    sigma: float
    on: ChangePoint
    off: ChangePoint
    nominal: tuple[float, float]
    delay: dict[str, Optional[float]] = field(default_factory=dict)
    model: dict[str, float] = field(default_factory=dict)
    wide: dict[str, ChangePoint] = field(default_factory=dict)

    def _cal(self, which: str) -> Optional[float]:
        cp = self.wide.get(which)
        d = self.delay.get(which)
        if cp is None:
            return None
        return None if cp.tau is None or d is None else cp.tau - d

    def row(self) -> dict[str, Any]:
        t_on, t_off = self.nominal

        def ms(x: Optional[float], ref: float) -> Optional[float]:
            return None if x is None else (x - ref) * 1e3

        r: dict[str, Any] = {
            "trial": self.trial, "l_mtc": self.l_mtc, "noise_sd": self.sigma,
            "onset_emd_ms": ms(self.on.tau, t_on),
            "onset_se_ms": None if self.on.se is None else self.on.se * 1e3,
            "onset_p": self.on.p,
            "fall_emd_ms": ms(self.off.tau, t_off),
            "fall_se_ms": None if self.off.se is None else self.off.se * 1e3,
            "fall_p": self.off.p,
            "calibrated_on_emd_ms": ms(self._cal("on"), t_on),
            "calibrated_off_emd_ms": ms(self._cal("off"), t_off),
            # how the observable force onset relates to the (estimated) switch
            "onset_lag_ms": None if self.on.tau is None or self._cal("on") is None
            else (self.on.tau - self._cal("on")) * 1e3,
            "fall_lag_ms": None if self.off.tau is None or self._cal("off") is None
            else (self.off.tau - self._cal("off")) * 1e3,
            "model_on_emd_ms": ms(self.model.get("t_on"), t_on),
            "model_off_emd_ms": ms(self.model.get("t_off"), t_off),
        }
        notes = [f"onset: {self.on.reason}" for _ in [0] if self.on.reason]
        notes += [f"fall: {self.off.reason}" for _ in [0] if self.off.reason]
        r["notes"] = "; ".join(notes) or None
        return r

    def to_dict(self) -> dict[str, Any]:
        d = self.row()
        d["nominal"] = {"t_on": self.nominal[0], "t_off": self.nominal[1]}
        d["force_onset"] = _cp_dict(self.on)
        d["force_fall"] = _cp_dict(self.off)
        d["calibrated"] = {"t_on": self._cal("on"), "t_off": self._cal("off"),
                           "delay": self.delay,
                           "change_points": {k: _cp_dict(v) for k, v in self.wide.items()}}
        d["model_based"] = dict(self.model)
        return d


def _cp_dict(cp: ChangePoint) -> dict[str, Any]:
    return {"tau": cp.tau, "ci68": cp.ci, "se": cp.se, "power": cp.p, "window": cp.window,
            "n": cp.n, "bootstrap_sd": cp.bootstrap_sd, "reason": cp.reason}


COLUMNS = ("trial", "l_mtc", "noise_sd", "onset_emd_ms", "onset_se_ms", "calibrated_on_emd_ms",
           "model_on_emd_ms", "onset_lag_ms", "fall_emd_ms", "fall_se_ms",
           "calibrated_off_emd_ms", "model_off_emd_ms", "fall_lag_ms", "notes")


@dataclass
class EMDResult:
    """EMD estimates of a dataset."""

    dataset: str
    protocol: Protocol
    trials: list[TrialEMD]
    reference: Optional[str] = None
    model_source: Optional[str] = None
    settings: Optional[DetectorSettings] = None
    calibration_settings: Optional[DetectorSettings] = None

    def rows(self) -> list[dict[str, Any]]:
        return [t.row() for t in self.trials]

    def to_dict(self) -> dict[str, Any]:
        s = self.settings or DetectorSettings()
        return {
            "analysis": "emd",
            "dataset": self.dataset,
            "nominal": {"t_on": self.protocol.t_on, "t_off": self.protocol.t_off},
            "method": {
                "force_onset": "two-phase regression change point: linear baseline + "
                               "power-law departure a*(t-tau)_+^p, p in [1, 6]; 68 % interval "
                               "from the likelihood profile (SSE - SSE_min <= sigma^2)",
                "noise": "MAD of local linear-interpolation residuals",
                "calibrated": "change point of a wide-window detector minus its median delay "
                              "on noisy simulations of the reference model switched at the "
                              "nominal times",
                "model_based": "fitted switching times",
                "settings": s.__dict__,
                "calibration_settings": None if self.calibration_settings is None
                else self.calibration_settings.__dict__,
            },
            "reference_model": self.reference,
            "model_source": self.model_source,
            "trials": [t.to_dict() for t in self.trials],
        }


def emd(dataset: Any, fit_values: Optional[Mapping[str, float]] = None,
        reference: Optional[tuple[Any, Any]] = None, calibrate: bool = True,
        settings: Optional[DetectorSettings] = None, replicates: int = 5, seed: int = 0,
        model_source: Optional[str] = None,
        calibration_settings: Optional[DetectorSettings] = None) -> EMDResult:
    """EMD of every trial of a dataset.

    Parameters
    ----------
    dataset
        A :class:`musclebench.Dataset` (trials, nominal protocol).
    fit_values
        Fitted values (qualified names and ``switch.<trial>.t_on/t_off``) for the model-based
        estimates, a mapping or an object with ``.values`` (a FitResult) or ``.best.values``
        (a Ranking); also the reference model's parameters for the calibration.
    reference
        ``(combination, ModelParameters)`` of the calibration model; default the
        hatze/haeufle2014/haeufle2014 combination at the dataset's preset (or ``piglet``),
        fixed parameters and ``fit_values``.
    calibrate
        Compute the calibrated switching times (``replicates`` noisy simulations per trial).
    settings
        Detector of the reported force onset / fall onset (:class:`DetectorSettings`).
    calibration_settings
        Detector of the calibrated estimate (default :data:`CALIBRATION_SETTINGS`).
    """
    from . import DEFAULT_COMBINATION, resolve_parameters, switching_from_values
    from ..model.combination import combination as _combination

    if fit_values is not None and not isinstance(fit_values, Mapping):
        holder = getattr(fit_values, "best", fit_values)
        fit_values = dict(getattr(holder, "values"))
    s = settings or DetectorSettings()
    cs = calibration_settings or CALIBRATION_SETTINGS
    prot = dataset.protocol
    ref_name = None
    if calibrate:
        if reference is None:
            comb = _combination(*DEFAULT_COMBINATION)
            params = resolve_parameters(comb, getattr(dataset, "preset", None) or "piglet",
                                        fit_values, getattr(dataset, "fixed_parameters", None))
            reference = (comb, params)
        ref_name = reference[0].name
    out = []
    for k, tr in enumerate(dataset.trials):
        t, f = np.asarray(tr.time, float), np.asarray(tr.force, float)
        sigma = noise_level(t, f)
        cps = _detect(t, f, prot.t_on, prot.t_off, sigma, s, seed + 2 * k)
        delay: dict[str, Optional[float]] = {}
        wide: dict[str, ChangePoint] = {}
        if calibrate and reference is not None:
            wide = _detect(t, f, prot.t_on, prot.t_off, sigma,
                           DetectorSettings(**{**cs.__dict__, "bootstrap": 0}), seed + 2 * k)
            try:
                delay = detection_delay(reference[0], reference[1], tr.l_mtc, t, prot, sigma,
                                        cs, replicates, seed + 1000 + k)
            except SimulationError as exc:
                delay = {"on": None, "off": None, "error": str(exc)}  # type: ignore[dict-item]
        model = switching_from_values(fit_values or {}, str(tr.id))
        out.append(TrialEMD(str(tr.id), float(tr.l_mtc), sigma, cps["on"], cps["off"],
                            (prot.t_on, prot.t_off), delay, model, wide))
    res = EMDResult(getattr(dataset, "name", "dataset"), prot, out, ref_name, model_source, s,
                    cs if calibrate else None)
    res._data = [(np.asarray(tr.time, float), np.asarray(tr.force, float))  # type: ignore
                 for tr in dataset.trials]
    return res


def fit_switching(dataset: Any, comb=None, params=None, names: Optional[Sequence[str]] = None,
                  max_nfev: int = 30, starts: int = 1, seed: int = 0,
                  fitter: str = "auto") -> dict[str, float]:
    """Model-based switching times: fit the model and each trial's t_on/t_off.

    ``fitter="auto"`` uses the project's fitter
    (:func:`musclebench.fit.optimise.fit_problem` on a per-trial-switching
    :class:`~musclebench.fit.problem.FitProblem`, ``starts`` starts, the first at the preset)
    when ``params`` and ``names`` are not given; otherwise (or with ``fitter="local"``) a
    local least-squares fit (:func:`musclebench.analyses.design.refit`) of ``names`` (default:
    the default fitted parameters not fixed by the dataset) from ``params`` (default: the
    dataset's preset and fixed values) and the nominal times. Returns
    ``{"switch.<trial>.t_on": ..., "switch.<trial>.t_off": ..., <qualified name>: ...}``.
    """
    from . import DEFAULT_COMBINATION, resolve_parameters
    from .design import Candidate, refit
    from .sensitivity import default_parameters
    from ..errors import FitError
    from ..model.combination import combination as _combination

    comb = comb or _combination(*DEFAULT_COMBINATION)
    if fitter not in ("auto", "local", "project"):
        raise MusclebenchError(f"unknown fitter {fitter!r} (auto, local, project)")
    if fitter != "local" and params is None and names is None:
        try:
            from ..fit.optimise import fit_problem
            from ..fit.problem import FitProblem
        except ImportError:
            if fitter == "project":
                raise
        else:
            res = fit_problem(FitProblem(dataset, comb), starts=starts, seed=seed)
            if not res.ok:
                raise FitError(f"fit of {comb.name} failed: {res.message}")
            return dict(res.values)
    if params is None:
        params = resolve_parameters(comb, getattr(dataset, "preset", None) or "piglet", None,
                                    getattr(dataset, "fixed_parameters", None))
    fixed = set(getattr(dataset, "fixed_parameters", None) or {})
    names = list(names) if names is not None else [
        n for n in default_parameters(comb, "fitted") if n not in fixed]
    prot = dataset.protocol
    trials = list(dataset.trials)
    exp = [Candidate(float(t.l_mtc), prot.t_on, prot.t_off,
                     max(prot.t_end, float(np.max(t.time)))) for t in trials]
    r = refit(comb, params, exp, [np.asarray(t.force, float) for t in trials], names,
              max_nfev=max_nfev, times=[np.asarray(t.time, float) for t in trials])
    out = dict(r["values"])
    for t, (on, off) in zip(trials, r["switching"]):
        out[f"switch.{t.id}.t_on"] = on
        out[f"switch.{t.id}.t_off"] = off
    return out


def _figure(self: EMDResult):
    """Force around both switches with the estimates marked (Agg)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    data = getattr(self, "_data", None)
    if data is None:
        raise MusclebenchError("EMD figure needs the data (use the result of emd())")
    n = len(self.trials)
    fig = Figure(figsize=(8, 1.9 * max(n, 1)), constrained_layout=True)
    axes = fig.subplots(max(n, 1), 2, squeeze=False)
    for i, (tr, (t, f)) in enumerate(zip(self.trials, data)):
        for j, (nom, cp, key) in enumerate(((self.protocol.t_on, tr.on, "t_on"),
                                            (self.protocol.t_off, tr.off, "t_off"))):
            ax = axes[i][j]
            w = (t > nom - 0.06) & (t < nom + 0.12)
            ax.plot(t[w], f[w], ".", ms=2, color="0.3")
            ax.axvline(nom, color="k", lw=0.8, ls=":", label="nominal")
            if cp.tau is not None:
                ax.axvline(cp.tau, color="C0", lw=1, label="force change point")
                if cp.ci:
                    ax.axvspan(*cp.ci, color="C0", alpha=0.2)
                cal = tr._cal("on" if j == 0 else "off")
                if cal is not None:
                    ax.axvline(cal, color="C2", lw=1, ls="--", label="calibrated switch")
            if key in tr.model:
                ax.axvline(tr.model[key], color="C3", lw=1, ls="-.", label="fitted switch")
            ax.set_title(f"{tr.trial} {'on' if j == 0 else 'off'}", fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=6)
    return fig


EMDResult.figure = _figure  # type: ignore[assignment]
