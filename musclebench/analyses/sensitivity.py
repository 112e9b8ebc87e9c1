"""Relative local sensitivities of the MTC force (Rockenfeller et al. 2016, docs/model.md §8).

S_p(t) = (∂F_MTC/∂p)(t) · p / F_MTC(t), by central differences with the relative step
``rel_step`` (default ±0.1 %), checked against a second evaluation with half the step (±0.05 %):
the maximum discrepancy between both estimates is reported per parameter. The summary statistic
is ``max_t |S_p(t)|`` over the samples where F_MTC exceeds ``threshold`` (5 %) of the trial's peak,
per trial and over all trials; parameters are ranked by it.

A parameter at (or within one step of) a bound is differenced one-sidedly (forward or backward,
first order) and flagged; a parameter whose value is 0 has S_p ≡ 0 by definition. Hatze's ``c``
and ``eta`` enter only as the product c·η and have identical relative sensitivities, so only the
first of each exclusive group is analysed and labelled ``c (or eta)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np

from ..errors import MusclebenchError, SimulationError
from ..model.combination import Combination, ModelParameters
from ..forward import ForwardModel, FreeParameter, TrialSetup, model_free
from ..simulate import Protocol

__all__ = ["SensitivityResult", "sensitivity", "default_parameters", "force_jacobian",
           "display_name"]


def default_parameters(comb: Combination, which: str = "all") -> list[str]:
    """Parameter names analysed by default.

    ``"all"``: every parameter of the combination except the second and later members of an
    exclusive group (Hatze ``eta``); ``"fitted"``: the parameters a comparison fits by default.
    """
    skip = {n for g in comb.exclusive_groups() for n in g[1:]}
    if which == "fitted":
        return [n for n in comb.fitted_by_default() if n not in skip]
    if which != "all":
        raise MusclebenchError(f"unknown parameter selection {which!r} (use 'all' or 'fitted')")
    return [n for n in comb.specs() if n not in skip]


def display_name(comb: Combination, name: str) -> str:
    """``activation.c (or eta)`` for the representative of an exclusive group."""
    for g in comb.exclusive_groups():
        if name == g[0] and len(g) > 1:
            return name + " (or " + ", ".join(x.split(".", 1)[1] for x in g[1:]) + ")"
    return name


def _steps(value: float, lower: float, upper: float, h: float) -> tuple[float, float, str]:
    """Perturbed values (lo, hi) and the scheme ('central', 'forward', 'backward')."""
    up, dn = value * (1 + h), value * (1 - h)
    lo_v, hi_v = min(up, dn), max(up, dn)
    if lo_v >= lower and hi_v <= upper:
        return lo_v, hi_v, "central"
    if hi_v > upper:
        return lo_v, value, "backward"
    return value, hi_v, "forward"


def force_jacobian(comb: Combination, params: ModelParameters, l_mtc: float, protocol: Protocol,
                   times: np.ndarray, names: Sequence[str], rel_step: float = 1e-3,
                   switching: bool = False, switch_step: float = 1e-4
                   ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """F_MTC and its derivatives with respect to log-parameters at ``times``.

    Returns ``(F, J, columns)``: ``J[:, j] = p_j ∂F/∂p_j`` [N] for each name (central differences
    of relative step ``rel_step``, one-sided at a bound), followed when ``switching`` by
    ∂F/∂t_on and ∂F/∂t_off [N/s] (central differences of ``switch_step`` seconds, shrunk so that
    the protocol stays valid). Zero-valued parameters get a zero column. The simulations go
    through the forward model (:class:`musclebench.forward.ForwardModel`), as in a fit.

    Raises
    ------
    SimulationError
        If the ICE cannot be simulated at the point or at one of the steps.
    """
    times = np.asarray(times, float)
    free = model_free(comb, params, names)
    steps = [rel_step * abs(p.value) for p in free]
    names_out = list(names)
    if switching:
        t_on, t_off, t_end = protocol.t_on, protocol.t_off, protocol.t_end
        free += [FreeParameter("t_on", t_on, 0.0, t_off, "s", 0, "t_on"),
                 FreeParameter("t_off", t_off, t_on, t_end, "s", 0, "t_off")]
        for room_lo, room_hi in ((t_on, t_off - t_on), (t_off - t_on, t_end - t_off)):
            steps.append(min(switch_step, 0.5 * room_lo if room_lo > 0 else switch_step,
                             0.5 * room_hi if room_hi > 0 else switch_step))
        names_out += ["t_on", "t_off"]
    forward = ForwardModel(comb, params, [TrialSetup("ice", l_mtc, times, protocol)], free)
    x = forward.x0
    F = forward.trial_forces(x, 0)
    J = forward.jacobian(x, [F], steps=steps, central=True, strict=True)
    k = len(names)
    J[:, :k] *= x[:k]
    return F, J, names_out


@dataclass
class SensitivityResult:
    """Relative sensitivities of one combination over a set of ICEs.

    Attributes
    ----------
    combination
        ``activation/eccentric/series``.
    parameters
        Qualified names analysed (rows of ``S``).
    labels
        Display names (``activation.c (or eta)``).
    values
        Parameter values at which the derivatives were taken.
    lengths, trial_ids
        MTC lengths [m] and trial labels (columns).
    times
        Output times [s].
    force
        F_MTC [N], shape (trials, times).
    S
        Relative sensitivities, shape (parameters, trials, times).
    S_check
        The same with half the step.
    schemes
        Difference scheme per parameter ("central", "forward", "backward", "zero").
    rel_step, check_step, threshold
        Settings.
    failures
        ``{trial_id: message}`` for trials whose simulation failed (their entries are NaN).
    """

    combination: str
    parameters: list[str]
    labels: list[str]
    values: dict[str, float]
    lengths: list[float]
    trial_ids: list[str]
    times: np.ndarray
    force: np.ndarray
    S: np.ndarray
    S_check: np.ndarray
    schemes: dict[str, str]
    protocol: Protocol
    rel_step: float = 1e-3
    check_step: float = 5e-4
    threshold: float = 0.05
    failures: dict[str, str] = field(default_factory=dict)

    # -- summaries -------------------------------------------------------------------------
    def mask(self) -> np.ndarray:
        """Samples where F_MTC > threshold · its per-trial peak, shape (trials, times)."""
        peak = np.nanmax(self.force, axis=1, initial=-np.inf)[:, None]
        with np.errstate(invalid="ignore"):
            return self.force > self.threshold * peak

    def max_abs(self, check: bool = False) -> np.ndarray:
        """``max_t |S_p|`` over the masked samples, shape (parameters, trials); NaN if failed."""
        S = self.S_check if check else self.S
        m = self.mask()
        out = np.full(S.shape[:2], np.nan)
        for j in range(S.shape[1]):
            if m[j].any() and np.all(np.isfinite(S[:, j][:, m[j]])):
                out[:, j] = np.max(np.abs(S[:, j][:, m[j]]), axis=1)
        return out

    def overall(self) -> dict[str, float]:
        """max over trials of :meth:`max_abs`, by parameter."""
        mx = self.max_abs()
        return {p: float(np.nanmax(mx[i])) if np.isfinite(mx[i]).any() else float("nan")
                for i, p in enumerate(self.parameters)}

    def discrepancy(self) -> dict[str, float]:
        """Error check: max over masked samples and trials of ``|S(h) − S(h/2)|``, by parameter."""
        m = self.mask()
        out = {}
        for i, p in enumerate(self.parameters):
            d = np.abs(self.S[i] - self.S_check[i])[m]
            d = d[np.isfinite(d)]
            out[p] = float(d.max()) if d.size else float("nan")
        return out

    def ranking(self) -> list[str]:
        """Parameters from most to least influential (overall ``max |S_p|``)."""
        ov = self.overall()
        return sorted(self.parameters,
                      key=lambda p: -ov[p] if math.isfinite(ov[p]) else math.inf)

    def rows(self) -> list[dict[str, Any]]:
        """One summary row per parameter, most influential first."""
        ov, disc, mx = self.overall(), self.discrepancy(), self.max_abs()
        idx = {p: i for i, p in enumerate(self.parameters)}
        rows = []
        for rank, p in enumerate(self.ranking(), 1):
            i = idx[p]
            row: dict[str, Any] = {"rank": rank, "parameter": self.labels[i],
                                   "value": self.values[p], "max_abs_S": ov[p]}
            j = int(np.nanargmax(mx[i])) if np.isfinite(mx[i]).any() else None
            row["at_trial"] = self.trial_ids[j] if j is not None else None
            row["check_discrepancy"] = disc[p]
            row["scheme"] = self.schemes[p]
            rows.append(row)
        return rows

    def trial_rows(self) -> list[dict[str, Any]]:
        """``max |S_p|`` per parameter and trial (long format)."""
        mx = self.max_abs()
        return [{"parameter": self.labels[i], "trial": self.trial_ids[j],
                 "l_mtc": self.lengths[j], "max_abs_S": float(mx[i, j])}
                for i in range(len(self.parameters)) for j in range(len(self.lengths))]

    def time_course_rows(self) -> list[dict[str, Any]]:
        """S_p(t) for every parameter, trial and output time (long format, for CSV)."""
        rows = []
        for j, tid in enumerate(self.trial_ids):
            for k, t in enumerate(self.times):
                row: dict[str, Any] = {"trial": tid, "time": float(t),
                                       "F_MTC": float(self.force[j, k])}
                for i, p in enumerate(self.parameters):
                    row[p] = float(self.S[i, j, k])
                rows.append(row)
        return rows

    def to_dict(self, time_courses: bool = True) -> dict[str, Any]:
        out: dict[str, Any] = {
            "analysis": "sensitivity",
            "combination": self.combination,
            "definition": "S_p(t) = (dF_MTC/dp)(t) * p / F_MTC(t), central differences",
            "rel_step": self.rel_step,
            "check_step": self.check_step,
            "threshold": self.threshold,
            "protocol": {"t_on": self.protocol.t_on, "t_off": self.protocol.t_off,
                         "t_end": self.protocol.t_end},
            "values": self.values,
            "trials": [{"id": t, "l_mtc": l} for t, l in zip(self.trial_ids, self.lengths)],
            "summary": self.rows(),
            "per_trial": self.trial_rows(),
            "max_check_discrepancy": max((v for v in self.discrepancy().values()
                                          if math.isfinite(v)), default=float("nan")),
            "failures": self.failures,
        }
        if time_courses:
            out["times"] = self.times
            out["force"] = self.force
            out["S"] = {p: self.S[i] for i, p in enumerate(self.parameters)}
        return out

    # -- figures -----------------------------------------------------------------------------
    def figures(self) -> dict[str, Any]:
        """``{"sensitivity_timecourses": Figure, "sensitivity_heatmap": Figure}`` (Agg)."""
        import matplotlib
        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure

        n = len(self.parameters)
        ncol = min(4, max(n, 1))
        nrow = max(1, math.ceil(n / ncol))
        fig = Figure(figsize=(max(3.4 * ncol, 5.0), 2.6 * nrow + 0.4), constrained_layout=True)
        axes = fig.subplots(nrow, ncol, squeeze=False)
        m = self.mask()
        cmap = matplotlib.colormaps["viridis"]
        for i, p in enumerate(self.parameters):
            ax = axes[i // ncol][i % ncol]
            for j, tid in enumerate(self.trial_ids):
                s = np.where(m[j], self.S[i, j], np.nan)
                ax.plot(self.times, s, color=cmap(j / max(len(self.trial_ids) - 1, 1)),
                        lw=0.9, label=tid)
            ax.set_title(self.labels[i], fontsize=9)
            ax.axhline(0, color="0.6", lw=0.5)
            ax.set_xlabel("t [s]", fontsize=8)
            ax.set_ylabel("S_p", fontsize=8)
            ax.tick_params(labelsize=7)
        for k in range(n, nrow * ncol):
            axes[k // ncol][k % ncol].set_visible(False)
        if n:
            axes[0][0].legend(fontsize=6, ncol=2)
        fig.suptitle(f"Relative sensitivity of F_MTC, {self.combination}", fontsize=10)

        mx = self.max_abs()
        order = [self.parameters.index(p) for p in self.ranking()]
        fig2 = Figure(figsize=(max(4.5, 2.5 + 0.7 * len(self.trial_ids)),
                               max(2.5, 1.0 + 0.35 * n)), constrained_layout=True)
        ax = fig2.subplots()
        data = mx[order]
        im = ax.imshow(np.log10(np.where(data > 0, data, np.nan)), aspect="auto", cmap="magma")
        ax.set_xticks(range(len(self.trial_ids)), self.trial_ids, rotation=45, fontsize=7)
        ax.set_yticks(range(n), [self.labels[i] for i in order], fontsize=7)
        for a in range(data.shape[0]):
            for b in range(data.shape[1]):
                if np.isfinite(data[a, b]):
                    ax.text(b, a, f"{data[a, b]:.2g}", ha="center", va="center", fontsize=6,
                            color="w" if data[a, b] < np.nanmedian(data) else "k")
        fig2.colorbar(im, ax=ax, label="log10 max |S_p|")
        ax.set_title("max |S_p| where F_MTC > 5 % of peak", fontsize=9)
        return {"sensitivity_timecourses": fig, "sensitivity_heatmap": fig2}


def sensitivity(combination: Combination, params: ModelParameters, lengths: Sequence[float],
                protocol: Protocol = Protocol(), times: Optional[Sequence[float]] = None,
                parameters: Optional[Sequence[str]] = None, rel_step: float = 1e-3,
                check_step: Optional[float] = None, threshold: float = 0.05,
                trial_ids: Optional[Sequence[str]] = None, dt: float = 5e-3
                ) -> SensitivityResult:
    """Relative local sensitivities of F_MTC to each parameter over a set of ICEs.

    Parameters
    ----------
    combination, params
        Model and the values at which to differentiate.
    lengths
        MTC lengths [m], one ICE each.
    protocol
        Stimulation protocol (shared by all ICEs).
    times
        Output times; default every ``dt`` (5 ms) from 0 to ``protocol.t_end``.
    parameters
        Qualified names; default :func:`default_parameters` (all, without Hatze ``eta``).
    rel_step
        Relative step of the central differences (±0.1 %).
    check_step
        Relative step of the check evaluation (default ``rel_step / 2``).
    threshold
        Summary only over samples where F_MTC > threshold · peak (per trial).
    """
    if not (0 < rel_step < 0.5):
        raise MusclebenchError(f"rel_step = {rel_step} must be in (0, 0.5)")
    check_step = rel_step / 2 if check_step is None else check_step
    names = list(parameters) if parameters is not None else default_parameters(combination)
    specs = combination.specs()
    unknown = [n for n in names if n not in specs]
    if unknown:
        raise MusclebenchError(
            f"unknown parameter(s) {', '.join(unknown)} for {combination.name} "
            f"(known: {', '.join(specs)})")
    lengths = [float(x) for x in lengths]
    if not lengths:
        raise MusclebenchError("sensitivity needs at least one MTC length")
    ids = list(trial_ids) if trial_ids is not None else [_label(x) for x in lengths]
    t = protocol.times(dt) if times is None else np.asarray(times, float)
    flat = params.flat()
    nP, nL = len(names), len(lengths)
    force = np.full((nL, t.size), np.nan)
    S = np.full((nP, nL, t.size), np.nan)
    S2 = np.full_like(S, np.nan)
    schemes: dict[str, str] = {}
    failures: dict[str, str] = {}
    for j, l in enumerate(lengths):
        try:
            F, J, _ = force_jacobian(combination, params, l, protocol, t, names, rel_step)
            _, J2, _ = force_jacobian(combination, params, l, protocol, t, names, check_step)
        except SimulationError as exc:
            failures[ids[j]] = str(exc)
            continue
        force[j] = F
        with np.errstate(divide="ignore", invalid="ignore"):
            S[:, j] = (J / F[:, None]).T
            S2[:, j] = (J2 / F[:, None]).T
    for n in names:
        sp = specs[n]
        schemes[n] = "zero" if flat[n] == 0 else _steps(flat[n], sp.lower, sp.upper, rel_step)[2]
    if len(failures) == nL:
        raise SimulationError("sensitivity: every simulation failed: "
                              + "; ".join(f"{k}: {v}" for k, v in failures.items()))
    return SensitivityResult(
        combination=combination.name, parameters=names,
        labels=[display_name(combination, n) for n in names],
        values={n: flat[n] for n in names}, lengths=lengths, trial_ids=ids, times=t,
        force=force, S=S, S_check=S2, schemes=schemes, protocol=protocol, rel_step=rel_step,
        check_step=check_step, threshold=threshold, failures=failures,
    )


def _label(l_mtc: float) -> str:
    from . import trial_label
    return trial_label(l_mtc)
