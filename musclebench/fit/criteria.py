"""Information criteria (conventions as in lmfit).

With N residuals, k fitted parameters (switching times included) and SSE the weighted sum of
squared residuals:

- AIC  = N ln(SSE/N) + 2k
- AICc = AIC + 2k(k + 1)/(N − k − 1)
- BIC  = N ln(SSE/N) + k ln N
- ΔAIC = AIC − min AIC, Akaike weight w = exp(−ΔAIC/2) / Σ exp(−ΔAIC/2)

Corrected for autocorrelated residuals (docs/fitting.md, "Evidence that respects the
residuals"): with N_eff the effective sample size of the residuals,

- AIC_eff = N_eff ln(SSE/N) + 2k,  BIC_eff = N_eff ln(SSE/N) + k ln N_eff,

so the log-likelihood ratio of two models is counted for N_eff independent observations, not N.
For one trial of n residuals with lag-1 autocorrelation ρ (an AR(1) process), the variance of
their mean is inflated by (1 + ρ)/(1 − ρ): n_eff = n (1 − ρ)/(1 + ρ).
"""
from __future__ import annotations

import math
from typing import Sequence


def aic(sse: float, n: int, k: int) -> float:
    return n * math.log(sse / n) + 2 * k


def aicc(sse: float, n: int, k: int) -> float:
    if n - k - 1 <= 0:
        return math.inf
    return aic(sse, n, k) + 2 * k * (k + 1) / (n - k - 1)


def bic(sse: float, n: int, k: int) -> float:
    return n * math.log(sse / n) + k * math.log(n)


def akaike_weights(values: Sequence[float]) -> list[float]:
    """Akaike weights of criterion values (non-finite values get weight 0)."""
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return [0.0 for _ in values]
    best = min(finite)
    raw = [math.exp(-(v - best) / 2) if math.isfinite(v) else 0.0 for v in values]
    total = sum(raw)
    return [r / total for r in raw]


def aic_eff(sse: float, n: int, k: int, n_eff: float) -> float:
    """AIC with the likelihood counted for ``n_eff`` independent observations."""
    return n_eff * math.log(sse / n) + 2 * k


def bic_eff(sse: float, n: int, k: int, n_eff: float) -> float:
    """BIC with the likelihood and the penalty counted for ``n_eff`` observations."""
    return n_eff * math.log(sse / n) + k * math.log(n_eff)


def lag1_autocorrelation(e: Sequence[float]) -> float:
    """Lag-1 sample autocorrelation of a residual series (NaN for fewer than 3 values or a
    constant series)."""
    import numpy as np

    x = np.asarray(e, float)
    if x.size < 3:
        return math.nan
    x = x - x.mean()
    den = float(x @ x)
    if den == 0.0:
        return math.nan
    return float(x[:-1] @ x[1:]) / den


def effective_size(n: int, rho: float) -> float:
    """n (1 − ρ)/(1 + ρ) for lag-1 autocorrelation ρ, with ρ clipped to [0, 0.999] (negative
    correlation is not credited with more than n observations); n for an undefined ρ;
    at least 1."""
    if not math.isfinite(rho):
        return float(n)
    r = min(max(rho, 0.0), 0.999)
    return max(1.0, n * (1.0 - r) / (1.0 + r))
