"""Electromechanical delay (EMD): when force starts to rise and to fall, from force alone.

Three estimates per trial, side by side (docs/analyses.md, "EMD from force alone", explains the
choice); EMD = estimate − nominal stimulation time, for switch-on and switch-off:

1. **Model-free force onset / force-fall onset** — a two-phase regression change point
   (:mod:`.change_point`) in windows around the nominal times (:mod:`.detector`), with the
   noise level estimated from the data (:mod:`.noise`).
2. **Calibrated switching time** — a wide-window change point minus its median detection delay
   on noisy simulations of a reference model switched exactly at the nominal times
   (:mod:`.calibration`); it therefore depends on the reference model (fitted values when
   given).
3. **Model-based switching times** — the switching times of a fit (``switch.<trial>.t_on``,
   ``switch.<trial>.t_off``): from :func:`fit_switching` (:mod:`.fitted_switching`) or a file
   written by ``musclebench compare --output`` (:func:`musclebench.analyses.load_fit_values`).

:func:`emd` (:mod:`.estimate`) computes all three for a dataset; :mod:`.results` holds the
result types and their rows and JSON, :mod:`.figure` the figure.
"""
from __future__ import annotations

from .calibration import CALIBRATION_SETTINGS, detection_delay
from .change_point import P_GRID, ChangePoint, change_point
from .detector import DetectorSettings, detect_switches
from .estimate import emd
from .figure import emd_figure
from .fitted_switching import fit_switching
from .noise import noise_level
from .results import COLUMNS, EMDResult, TrialEMD

__all__ = ["noise_level", "ChangePoint", "change_point", "TrialEMD", "EMDResult", "emd",
           "detection_delay", "fit_switching", "DetectorSettings", "CALIBRATION_SETTINGS",
           "COLUMNS", "detect_switches", "emd_figure", "P_GRID"]
