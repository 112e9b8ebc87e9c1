"""EMD result types and their table rows and JSON form (``musclebench emd --output``)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Optional

import numpy as np

from ...simulate import Protocol
from .change_point import ChangePoint
from .detector import DetectorSettings

__all__ = ["TrialEMD", "EMDResult", "COLUMNS"]

#: Columns of the table and CSV of ``musclebench emd``.
COLUMNS = ("trial", "l_mtc", "noise_sd", "onset_emd_ms", "onset_se_ms", "calibrated_on_emd_ms",
           "model_on_emd_ms", "onset_lag_ms", "fall_emd_ms", "fall_se_ms",
           "calibrated_off_emd_ms", "model_off_emd_ms", "fall_lag_ms", "notes")


@dataclass
class TrialEMD:
    """EMD estimates of one trial (times in s; EMD = estimate − nominal).

    Attributes
    ----------
    trial, l_mtc
        Trial id and MTC length [m].
    noise_sd
        Noise sd σ̂ [N] estimated from the trial (:func:`~.noise.noise_level`).
    onset, fall
        Change points of the force rise and fall (the reported detector).
    nominal
        Nominal (t_on, t_off) [s].
    calibration_delay
        Median detection delay of the calibration detector on simulations
        (:func:`~.calibration.detection_delay`: ``on``, ``off``, ``on_sd``, ``off_sd``; an
        ``error`` if the reference model could not be simulated); empty if not calibrated.
    fitted_switching
        Fitted ``t_on`` / ``t_off`` of the trial (empty without fitted values).
    calibration_change_points
        ``{"on", "off"}`` change points of the calibration detector; empty if not calibrated.
    time, force
        The trial's samples, for :func:`~.figure.emd_figure` (not serialised).
    """

    trial: str
    l_mtc: float
    noise_sd: float
    onset: ChangePoint
    fall: ChangePoint
    nominal: tuple[float, float]
    calibration_delay: dict[str, Any] = field(default_factory=dict)
    fitted_switching: dict[str, float] = field(default_factory=dict)
    calibration_change_points: dict[str, ChangePoint] = field(default_factory=dict)
    time: Optional[np.ndarray] = field(default=None, repr=False, compare=False)
    force: Optional[np.ndarray] = field(default=None, repr=False, compare=False)

    def calibrated(self, which: str) -> Optional[float]:
        """Calibrated switching time [s] of ``"on"`` or ``"off"``: the calibration detector's
        change point minus its simulated delay (None if either is missing)."""
        cp = self.calibration_change_points.get(which)
        delay = self.calibration_delay.get(which)
        if cp is None or cp.tau is None or delay is None:
            return None
        return cp.tau - delay

    def row(self) -> dict[str, Any]:
        """The table row: every estimate as EMD [ms]."""
        t_on, t_off = self.nominal
        cal_on, cal_off = self.calibrated("on"), self.calibrated("off")

        def ms(x: Optional[float], ref: float = 0.0) -> Optional[float]:
            return None if x is None else (x - ref) * 1e3

        r: dict[str, Any] = {
            "trial": self.trial, "l_mtc": self.l_mtc, "noise_sd": self.noise_sd,
            "onset_emd_ms": ms(self.onset.tau, t_on),
            "onset_se_ms": ms(self.onset.se),
            "onset_p": self.onset.p,
            "fall_emd_ms": ms(self.fall.tau, t_off),
            "fall_se_ms": ms(self.fall.se),
            "fall_p": self.fall.p,
            "calibrated_on_emd_ms": ms(cal_on, t_on),
            "calibrated_off_emd_ms": ms(cal_off, t_off),
            # how the observable force onset relates to the (estimated) switch
            "onset_lag_ms": None if self.onset.tau is None or cal_on is None
            else ms(self.onset.tau, cal_on),
            "fall_lag_ms": None if self.fall.tau is None or cal_off is None
            else ms(self.fall.tau, cal_off),
            "model_on_emd_ms": ms(self.fitted_switching.get("t_on"), t_on),
            "model_off_emd_ms": ms(self.fitted_switching.get("t_off"), t_off),
        }
        notes = []
        if self.onset.reason:
            notes.append(f"onset: {self.onset.reason}")
        if self.fall.reason:
            notes.append(f"fall: {self.fall.reason}")
        r["notes"] = "; ".join(notes) or None
        return r

    def to_dict(self) -> dict[str, Any]:
        """JSON form: the row, the nominal times and every change point in full."""
        d = self.row()
        d["nominal"] = {"t_on": self.nominal[0], "t_off": self.nominal[1]}
        d["force_onset"] = self.onset.to_dict()
        d["force_fall"] = self.fall.to_dict()
        d["calibrated"] = {"t_on": self.calibrated("on"), "t_off": self.calibrated("off"),
                           "delay": self.calibration_delay,
                           "change_points": {k: v.to_dict() for k, v in
                                             self.calibration_change_points.items()}}
        d["model_based"] = dict(self.fitted_switching)
        return d


@dataclass
class EMDResult:
    """EMD estimates of a dataset.

    Attributes
    ----------
    dataset
        Dataset name.
    protocol
        The nominal protocol.
    trials
        One :class:`TrialEMD` per trial.
    reference_model
        Name of the calibration's reference combination (None if not calibrated).
    model_source
        Where the fitted switching times came from (a file, a fit), for the output.
    settings, calibration_settings
        The reported and the calibration detector (the latter None if not calibrated).
    """

    dataset: str
    protocol: Protocol
    trials: list[TrialEMD]
    reference_model: Optional[str] = None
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
                "settings": asdict(s),
                "calibration_settings": None if self.calibration_settings is None
                else asdict(self.calibration_settings),
            },
            "reference_model": self.reference_model,
            "model_source": self.model_source,
            "trials": [t.to_dict() for t in self.trials],
        }

    def figure(self):
        """Force around both switches with the estimates marked (:func:`~.figure.emd_figure`)."""
        from .figure import emd_figure

        return emd_figure(self)
