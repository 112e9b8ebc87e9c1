"""Calibration of the switching time by simulation: the detection delay of a change-point
detector on noisy simulations of a reference model switched exactly at the nominal times.

The force onset is not the switching time: after t_on the activation builds up first (Hatze:
q − q₀ ∝ (t − t_on)^ν) and the force departs even more slowly, so a detectable departure from
the baseline lags the switch by a delay that grows with the noise and shrinks with the
amplitude. The calibrated switching time is the change point of a wide-window detector
(:data:`CALIBRATION_SETTINGS`) minus that detector's median delay on simulations with the
trial's noise level and sample times (docs/analyses.md, "EMD from force alone"); it depends on
the reference model by construction.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

import numpy as np

from ...forward import TrialSetup, forces_at
from ...simulate import Protocol
from .detector import DetectorSettings, detect_switches

__all__ = ["CALIBRATION_SETTINGS", "detection_delay"]

#: Detector used for the calibrated switching times: wide windows (75 % of the rise, 90 % of
#: the fall) make the change point far less noisy; it is then no longer a "force onset" (the
#: power law fitted over most of the rise extrapolates to before the switch), but after
#: subtracting the simulated detection delay it estimates the switching time (tuned on
#: synthetic piglet data, docs/analyses.md).
CALIBRATION_SETTINGS = DetectorSettings(pre=0.08, frac=0.75, search_before=0.05, pre_off=0.1,
                                        search_before_off=0.05, frac_off=0.9)


def detection_delay(comb, params, l_mtc: float, time: np.ndarray, protocol: Protocol,
                    sigma: float, settings: Optional[DetectorSettings] = None,
                    replicates: int = 10, seed: int = 0) -> dict[str, Optional[float]]:
    """Median delay (change point − switching time) of the detector on simulated data.

    The reference model ``comb`` at ``params`` is switched exactly at ``protocol`` and sampled
    at ``time`` (within 0 … t_end); Gaussian noise of sd ``sigma`` is added (``replicates``
    seeded draws; one noise-free run if sigma is 0). The detector runs without bootstrap.
    Returns ``{"on", "off"}`` medians and ``{"on_sd", "off_sd"}`` spreads [s] (None where
    the detector found no change point).
    """
    detector = replace(settings or DetectorSettings(), bootstrap=0)
    t = np.asarray(time, float)
    t = t[(t >= 0) & (t <= protocol.t_end)]
    clean = forces_at(comb, params, [TrialSetup("ice", l_mtc, t, protocol)])[0]
    rng = np.random.default_rng(seed)
    n = replicates if sigma > 0 else 1
    d_on, d_off = [], []
    for _ in range(n):
        f = clean + (rng.normal(0.0, sigma, t.size) if sigma > 0 else 0.0)
        points = detect_switches(t, f, protocol.t_on, protocol.t_off, sigma, detector)
        if points["on"].tau is not None:
            d_on.append(points["on"].tau - protocol.t_on)
        if points["off"].tau is not None:
            d_off.append(points["off"].tau - protocol.t_off)
    return {"on": float(np.median(d_on)) if d_on else None,
            "off": float(np.median(d_off)) if d_off else None,
            "on_sd": float(np.std(d_on, ddof=1)) if len(d_on) > 1 else None,
            "off_sd": float(np.std(d_off, ddof=1)) if len(d_off) > 1 else None}
