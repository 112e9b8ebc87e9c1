"""EMD of every trial of a dataset: the three estimates side by side (docs/analyses.md)."""
from __future__ import annotations

from dataclasses import replace
from typing import Any, Mapping, Optional

import numpy as np

from ...errors import SimulationError
from ...registry import combination
from .. import DEFAULT_COMBINATION, resolve_parameters, switching_from_values
from .calibration import CALIBRATION_SETTINGS, detection_delay
from .detector import DetectorSettings, detect_switches
from .noise import noise_level
from .results import EMDResult, TrialEMD

__all__ = ["emd"]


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
    replicates, seed
        Simulations per trial of the calibration, and the seed of the bootstrap and the
        simulated noise (trial k: ``seed + 2k`` for the change points, ``seed + 1000 + k``
        for the calibration's noise).
    model_source
        Where ``fit_values`` come from, for the output.
    calibration_settings
        Detector of the calibrated estimate (default :data:`CALIBRATION_SETTINGS`).
    """
    if fit_values is not None and not isinstance(fit_values, Mapping):
        holder = getattr(fit_values, "best", fit_values)
        fit_values = dict(getattr(holder, "values"))
    detector = settings or DetectorSettings()
    calibration = calibration_settings or CALIBRATION_SETTINGS
    ref_name = None
    if calibrate:
        if reference is None:
            comb = combination(*DEFAULT_COMBINATION)
            params = resolve_parameters(comb, getattr(dataset, "preset", None) or "piglet",
                                        fit_values, getattr(dataset, "fixed_parameters", None))
            reference = (comb, params)
        ref_name = reference[0].name
    trial_protocol = getattr(dataset, "trial_protocol", lambda _id: dataset.protocol)
    out = []
    for k, tr in enumerate(dataset.trials):
        prot = trial_protocol(tr.id)  # the trial's own nominal protocol, if it has one
        t, f = np.asarray(tr.time, float), np.asarray(tr.force, float)
        sigma = noise_level(t, f)
        points = detect_switches(t, f, prot.t_on, prot.t_off, sigma, detector, seed + 2 * k)
        delay: dict[str, Any] = {}
        calibration_points = {}
        if calibrate and reference is not None:
            calibration_points = detect_switches(t, f, prot.t_on, prot.t_off, sigma,
                                                 replace(calibration, bootstrap=0), seed + 2 * k)
            try:
                delay = detection_delay(reference[0], reference[1], tr.l_mtc, t, prot, sigma,
                                        calibration, replicates, seed + 1000 + k)
            except SimulationError as exc:
                delay = {"on": None, "off": None, "error": str(exc)}
        out.append(TrialEMD(
            str(tr.id), float(tr.l_mtc), sigma, points["on"], points["off"],
            (prot.t_on, prot.t_off), calibration_delay=delay,
            fitted_switching=switching_from_values(fit_values or {}, str(tr.id)),
            calibration_change_points=calibration_points, time=t, force=f))
    return EMDResult(getattr(dataset, "name", "dataset"), dataset.protocol, out, ref_name,
                     model_source,
                     detector, calibration if calibrate else None)
