"""Noise level of a force recording, from the data alone (docs/analyses.md, "EMD")."""
from __future__ import annotations

import numpy as np

__all__ = ["noise_level"]


def noise_level(time: np.ndarray, force: np.ndarray) -> float:
    """Noise sd [N] from the MAD of local linear-interpolation residuals.

    r_i = F_i − [(1 − w) F_{i−1} + w F_{i+1}], w = (t_i − t_{i−1})/(t_{i+1} − t_{i−1});
    for white noise var r_i = σ²(1 + w² + (1 − w)²), so σ̂ = 1.4826·median|r_i/√(1+w²+(1−w)²)|.
    Works for irregular sampling; the signal's curvature contributes negligibly at 1 kHz (for
    sparse digitised curves σ̂ also holds digitisation error and curvature). NaN for fewer
    than 5 samples.
    """
    t = np.asarray(time, float)
    f = np.asarray(force, float)
    if t.size < 5:
        return float("nan")
    w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
    r = f[1:-1] - ((1 - w) * f[:-2] + w * f[2:])
    r = r / np.sqrt(1 + w**2 + (1 - w) ** 2)
    return float(1.4826 * np.median(np.abs(r - np.median(r))))
