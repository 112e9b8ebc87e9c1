"""Information criteria (conventions as in lmfit).

With N residuals, k fitted parameters (switching times included) and SSE the weighted sum of
squared residuals:

- AIC  = N ln(SSE/N) + 2k
- AICc = AIC + 2k(k + 1)/(N − k − 1)
- BIC  = N ln(SSE/N) + k ln N
- ΔAIC = AIC − min AIC, Akaike weight w = exp(−ΔAIC/2) / Σ exp(−ΔAIC/2)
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
