"""Two-phase regression change point: where a linear baseline gives way to a power-law departure.

Near a switch the force is modelled as F(t) = b + s·(t − t₀) ± a·(t − τ)₊^p, p ∈ [1, 6]
(:data:`P_GRID`). b, s and a are linear and solved exactly for every (τ, p); τ and p are profiled
on a grid (τ at ``grid`` resolution, then refined ten times finer around the best). τ̂ minimises
the residual sum of squares; its 68 % interval is the likelihood profile
{τ : SSE(τ) − SSE_min ≤ σ̂²} (χ²₁ with σ̂ known), optionally also a residual bootstrap
(docs/analyses.md, "EMD from force alone").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

__all__ = ["P_GRID", "ChangePoint", "change_point"]

#: Powers p of the departure that are profiled.
P_GRID = np.arange(1.0, 6.0001, 0.5)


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
    bootstrap_sd
        Residual-bootstrap sd of τ̂ [s], if a bootstrap was run.
    reason
        Why ``tau`` is None, or what makes it doubtful.
    """

    tau: Optional[float]
    ci: Optional[tuple[float, float]] = None
    se: Optional[float] = None
    p: Optional[float] = None
    window: Optional[tuple[float, float]] = None
    n: int = 0
    bootstrap_sd: Optional[float] = None
    reason: Optional[str] = None

    def to_dict(self) -> dict:
        """JSON form (``ci`` as ``ci68``, ``p`` as ``power``)."""
        return {"tau": self.tau, "ci68": self.ci, "se": self.se, "power": self.p,
                "window": self.window, "n": self.n, "bootstrap_sd": self.bootstrap_sd,
                "reason": self.reason}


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
    grid
        Resolution of the first τ grid [s].
    bootstrap
        Number of residual-bootstrap replicates (0: profile interval only); each replicate
        is profiled on a grid twice as coarse.
    seed
        Seed of the bootstrap.
    powers
        Powers p profiled.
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
    tau_hat, p_hat, sse_min, taus, sse = _best_tau(t, f, lo, hi, grid, powers, direction)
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
            tb, *_ = _best_tau(t, fb, lo, hi, grid * 2, powers, direction)
            if tb is not None:
                est.append(tb)
        if len(est) > 1:
            cp.bootstrap_sd = float(np.std(est, ddof=1))
            cp.se = cp.bootstrap_sd
    if cp.tau <= lo + 0.5 * grid:
        cp.reason = "change point at the start of the search range (rise began earlier?)"
    return cp


def _best_tau(t, f, lo, hi, grid, powers, direction):
    """τ̂, p̂ and SSE_min on a grid of ``grid`` refined ten times around the best point, and the
    whole profile (τ, SSE(τ)) sorted by τ; τ̂ is None if no τ admits a departure of the sign."""
    taus = np.arange(lo, hi + 0.5 * grid, grid)
    sse, p_best = _signed_profile(t, f, taus, powers, direction)
    if not np.isfinite(sse).any():
        return None, None, None, taus, sse
    k = int(np.argmin(sse))
    fine = np.arange(max(lo, taus[k] - grid), min(hi, taus[k] + grid) + 1e-12, grid / 10)
    sse_fine, p_fine = _signed_profile(t, f, fine, powers, direction)
    kf = int(np.argmin(sse_fine))
    taus_all = np.concatenate([taus, fine])
    sse_all = np.concatenate([sse, sse_fine])
    order = np.argsort(taus_all)
    return fine[kf], p_fine[kf], sse_fine[kf], taus_all[order], sse_all[order]


def _signed_profile(t, f, taus, powers, direction):
    """SSE(τ) minimised over ``powers``, only over departures of the right sign
    (a·direction > 0; inf where there is none), and the minimising power."""
    sse_best = np.full(taus.size, np.inf)
    p_best = np.full(taus.size, np.nan)
    for p in powers:
        sse, a = _profile_at_power(t, f, taus, p)
        ok = np.sign(a) == direction
        better = ok & (sse < sse_best)
        sse_best[better] = sse[better]
        p_best[better] = p
    return sse_best, p_best


def _profile_at_power(t, f, taus, p):
    """SSE and departure amplitude a at every τ for one power p."""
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
    """Fitted curve and residuals of the full model at (τ, p)."""
    d = np.clip(t - tau, 0.0, None) ** p
    X = np.column_stack([np.ones_like(t), t - t[0], d])
    coef, *_ = np.linalg.lstsq(X, f, rcond=None)
    fit = X @ coef
    return fit, f - fit
