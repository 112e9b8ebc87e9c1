"""Force onset and force-fall onset of one trial: change points in windows around the nominal
switching times (docs/analyses.md, "EMD from force alone")."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .change_point import ChangePoint, change_point

__all__ = ["DetectorSettings", "detect_switches"]


@dataclass
class DetectorSettings:
    """Windows of the detector, relative to the nominal switching times.

    The onset window runs from ``t_on − pre`` (at least 5 samples) to the first sample at which
    the force exceeds baseline + ``frac`` × (plateau − baseline); τ is searched in
    [t_on − search_before, that sample]. The fall window runs from ``t_off − pre_off`` to the
    first sample after t_off at which the force has fallen by ``frac_off`` × (plateau − final
    force); τ is searched from t_off − search_before_off. ``grid`` is the τ resolution [s] and
    ``bootstrap`` the number of residual-bootstrap replicates (:func:`change_point`).
    """

    pre: float = 0.08
    frac: float = 0.25
    search_before: float = 0.03
    pre_off: float = 0.04
    search_before_off: float = 0.02
    frac_off: float = 0.25
    grid: float = 5e-4
    bootstrap: int = 0


def detect_switches(time: np.ndarray, force: np.ndarray, t_on_nom: float, t_off_nom: float,
                    sigma: float, settings: DetectorSettings, seed: int = 0
                    ) -> dict[str, ChangePoint]:
    """``{"on": rise change point, "off": fall change point}`` of one trial.

    ``sigma`` is the noise sd [N]: a rise or fall smaller than 5σ is not estimated, and σ sets
    the likelihood-profile interval. A change point that cannot be estimated has ``tau`` None
    and a ``reason``. ``seed`` seeds the onset's bootstrap, ``seed + 1`` the fall's.
    """
    t = np.asarray(time, float)
    f = np.asarray(force, float)
    out: dict[str, ChangePoint] = {}
    # onset; for sparse (e.g. digitised) curves the window reaches back >= 5 samples
    start_on = _window_start(t, t_on_nom, settings.pre, 0.0)
    pre = (t < t_on_nom) & (t >= start_on)
    stim = (t >= t_on_nom) & (t < t_off_nom)
    if pre.sum() < 3 or not stim.any():
        why = ("recording starts after the stimulus" if not np.any(t < t_on_nom)
               else f"only {int(pre.sum())} samples before the stimulus")
        out["on"] = ChangePoint(None, reason=f"no pre-stimulus baseline ({why})")
    else:
        base = float(np.median(f[pre]))
        plateau = float(np.max(f[stim]))
        thr = base + settings.frac * (plateau - base)
        above = np.nonzero(stim & (f > thr))[0]
        if plateau - base < 5 * sigma or not above.size:
            out["on"] = ChangePoint(None, reason="no rise above the noise")
        else:
            end = float(t[above[0]])
            out["on"] = change_point(t, f, (start_on, end),
                                     (t_on_nom - settings.search_before, end), sigma, +1,
                                     settings.grid, settings.bootstrap, seed)
    # fall; the window never reaches back before the middle of the stimulation
    start_off = _window_start(t, t_off_nom, settings.pre_off, 0.5 * (t_on_nom + t_off_nom))
    before = (t >= start_off) & (t < t_off_nom)
    after = t >= t_off_nom
    if before.sum() < 3 or after.sum() < 3:
        out["off"] = ChangePoint(None, reason="no samples around switch-off")
    else:
        plateau = float(np.median(f[before]))
        final = float(np.min(f[after]))
        thr = plateau - settings.frac_off * (plateau - final)
        below = np.nonzero(after & (f < thr))[0]
        if plateau - final < 5 * sigma or not below.size:
            out["off"] = ChangePoint(None, reason="no fall above the noise")
        else:
            end = float(t[below[0]])
            out["off"] = change_point(t, f, (start_off, end),
                                      (t_off_nom - settings.search_before_off, end), sigma, -1,
                                      settings.grid, settings.bootstrap, seed + 1)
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
