"""Peak CE velocities of isometric contractions as % of v_max (docs/model.md §8).

For each ICE: the peak shortening speed max(−v_CE) while stimulated (t_on ≤ t < t_off) and the
peak lengthening speed max(v_CE) after switch-off (t ≥ t_off), both as a percentage of the
reference v_max = ℓ_opt B_rel0 / A_rel0 (the maximum shortening speed at q = 1 and
ℓ_CE ≤ ℓ_opt; 0.15 m/s for the piglet). The simulation is sampled every ``dt`` (0.1 ms by
default), so each peak is the largest sample; at dt = 0.1 ms it agrees with a 0.01 ms sampling to
better than 0.05 % of v_max.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from ..errors import MusclebenchError, SimulationError
from ..model.combination import Combination, ModelParameters
from ..model.elements import v_max as _v_max
from ..forward import ForwardModel, TrialSetup
from ..simulate import Protocol

__all__ = ["VelocityResult", "velocities"]


@dataclass
class VelocityResult:
    """Peak CE velocities per trial.

    Attributes
    ----------
    combination
        ``activation/eccentric/series``.
    v_max
        Reference speed ℓ_opt B_rel0 / A_rel0 [m/s].
    trials
        One dict per trial: ``trial``, ``l_mtc`` [m], ``t_on``, ``t_off`` [s],
        ``shortening_pct``, ``lengthening_pct``, ``t_shortening``, ``t_lengthening`` [s]
        (time of the peak), ``shortening_m_s``, ``lengthening_m_s``; ``error`` when the
        simulation failed (values None).
    """

    combination: str
    v_max: float
    trials: list[dict[str, Any]]
    dt: float
    values: dict[str, float] = field(default_factory=dict)

    def ok(self) -> list[dict[str, Any]]:
        return [t for t in self.trials if t.get("error") is None]

    def ranges(self) -> dict[str, Optional[tuple[float, float]]]:
        """(min, max) over trials of the peak shortening and lengthening percentages."""
        out: dict[str, Optional[tuple[float, float]]] = {}
        for key in ("shortening_pct", "lengthening_pct"):
            vals = [t[key] for t in self.ok()]
            out[key] = (min(vals), max(vals)) if vals else None
        return out

    def rows(self) -> list[dict[str, Any]]:
        return [dict(t) for t in self.trials]

    def to_dict(self) -> dict[str, Any]:
        return {
            "analysis": "velocities",
            "combination": self.combination,
            "v_max": self.v_max,
            "definition": "peak -v_CE during stimulation and peak v_CE after switch-off, "
                          "as % of v_max = l_opt B_rel0 / A_rel0",
            "dt": self.dt,
            "trials": self.trials,
            "ranges": self.ranges(),
            "values": self.values,
        }

    def figure(self):
        """Bar chart of both peaks per trial (Agg)."""
        import matplotlib
        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure

        ok = self.ok()
        fig = Figure(figsize=(1.5 + 0.8 * max(len(ok), 1), 3.2), constrained_layout=True)
        ax = fig.subplots()
        x = np.arange(len(ok))
        ax.bar(x - 0.2, [t["shortening_pct"] for t in ok], 0.4, label="shortening (on)")
        ax.bar(x + 0.2, [t["lengthening_pct"] for t in ok], 0.4, label="lengthening (off)")
        ax.set_xticks(x, [t["trial"] for t in ok], rotation=45, fontsize=7)
        ax.set_ylabel(f"peak |v_CE| [% of v_max = {self.v_max:.3g} m/s]", fontsize=8)
        ax.set_title(self.combination, fontsize=9)
        ax.legend(fontsize=7)
        return fig


def velocities(combination: Combination, params: ModelParameters, lengths: Sequence[float],
               protocol: Protocol = Protocol(), dt: float = 1e-4,
               trial_ids: Optional[Sequence[str]] = None,
               protocols: Optional[Sequence[Protocol]] = None,
               v_ref: Optional[float] = None) -> VelocityResult:
    """Peak CE shortening during activation and lengthening after switch-off, per ICE.

    Parameters
    ----------
    combination, params
        Model and parameter values.
    lengths
        MTC lengths [m].
    protocol
        Shared protocol; ``protocols`` (one per length, e.g. fitted switching times) overrides.
    dt
        Sampling interval of the simulation [s].
    v_ref
        Reference speed [m/s] for the percentages instead of ℓ_opt B_rel0/A_rel0 of ``params``
        (e.g. the literature 0.15 m/s when ``params`` are fitted values).
    """
    from . import trial_label

    lengths = [float(x) for x in lengths]
    if not lengths:
        raise MusclebenchError("velocities needs at least one MTC length")
    if protocols is not None and len(protocols) != len(lengths):
        raise MusclebenchError("velocities: one protocol per length expected")
    ids = list(trial_ids) if trial_ids is not None else [trial_label(x) for x in lengths]
    if v_ref is not None and not (math.isfinite(v_ref) and v_ref > 0):
        raise MusclebenchError(f"v_ref = {v_ref} must be a positive speed in m/s")
    vmax = float(_v_max(params.ce)) if v_ref is None else float(v_ref)
    rows = []
    for j, l in enumerate(lengths):
        prot = protocols[j] if protocols is not None else protocol
        row: dict[str, Any] = {"trial": ids[j], "l_mtc": l, "t_on": prot.t_on,
                               "t_off": prot.t_off}
        try:
            forward = ForwardModel(combination, params,
                                   [TrialSetup(ids[j], l, prot.times(dt), prot)], [])
            res = forward.simulate(np.empty(0), 0)
        except SimulationError as exc:
            row.update(shortening_pct=None, lengthening_pct=None, error=str(exc))
            rows.append(row)
            continue
        t, v = res.time, res.v_CE
        on = (t >= prot.t_on) & (t < prot.t_off)
        off = t >= prot.t_off
        if not on.any() or not off.any():
            row.update(shortening_pct=None, lengthening_pct=None,
                       error="no samples in the stimulated or relaxation phase")
            rows.append(row)
            continue
        i_s = np.nonzero(on)[0][np.argmin(v[on])]
        i_l = np.nonzero(off)[0][np.argmax(v[off])]
        row.update(
            shortening_pct=float(max(-v[i_s], 0.0) / vmax * 100.0),
            lengthening_pct=float(max(v[i_l], 0.0) / vmax * 100.0),
            t_shortening=float(t[i_s]), t_lengthening=float(t[i_l]),
            shortening_m_s=float(-v[i_s]), lengthening_m_s=float(v[i_l]), error=None,
        )
        rows.append(row)
    if all(r.get("error") for r in rows):
        raise SimulationError("velocities: every simulation failed: "
                              + "; ".join(f"{r['trial']}: {r['error']}" for r in rows))
    return VelocityResult(combination.name, vmax, rows, dt, params.flat())
