"""The fit problem: which parameters vary, their bounds, and the residual vector.

One stated objective (docs/fitting.md): residuals in newtons,

    r_ij = sqrt(w_i) · (F_model,i(t_ij) − F_ij),   w_i = N / (n_trials · N_i)

for point j of trial i (N_i points, N in total), so that every trial carries the same total
weight whatever its sampling density (``weighting="trial"``, the default); ``weighting="point"``
sets w_i = 1. Every combination fitted to a dataset sees the same data and weights, so their
criteria are comparable.

Switching times are parameters too (``switch.<trial>.t_on``, ``switch.<trial>.t_off``) inside a
window around the nominal protocol, since the effective stimulation lags the recorded one (the
electro-mechanical delay); the windows end at the midpoint of the nominal stimulation, so that
t_on ≤ t_off holds at every point a fit can reach (:func:`musclebench.forward.switching_windows`).
A switching time touches one trial only; the forward model
(:class:`musclebench.forward.ForwardModel`), which owns every simulation of the fit, uses that
structure for the Jacobian and re-simulates just that trial for its column.
"""
from __future__ import annotations

import math
import re
from dataclasses import replace
from typing import Mapping, Optional, Sequence

import numpy as np

from ..errors import FitError, LawRaisedError, MusclebenchError, ParameterError
from ..forward import (FreeParameter, ForwardModel, TrialSetup, model_free, switching_parameters,
                       window_truncations)
from ..model.combination import Combination, ModelParameters
from .defaults import DEFAULT_WINDOW
from ..simulate import MAX_STEPS, Protocol

__all__ = ["FitProblem", "FreeParameter", "lmfit_name", "SWITCHING_MODES", "DEFAULT_WINDOW",
           "WEIGHTINGS", "fitted_model_names"]

SWITCHING_MODES = ("per-trial", "shared", "fixed")
#: Switching times are fitted within [nominal − 50 ms, nominal + 50 ms]. Recorded switch-off
#: times in particular are unreliable (Rockenfeller et al. 2016); on the measured piglet curves a
#: −20 ms limit was reached by half of the trials.
WEIGHTINGS = ("trial", "point")
#: How a fit differentiates its residuals (:attr:`FitProblem.jacobian_method`).
JACOBIANS = ("exact", "fd")


def _narrowed(free: list[FreeParameter], ranges: Mapping[str, tuple[float, float]]
              ) -> list[FreeParameter]:
    """``free`` with the fit ranges of ``ranges`` (which must lie within each parameter's own
    bounds); a start value outside its range is moved to the nearest end."""
    out = []
    for p in free:
        if p.name not in ranges:
            out.append(p)
            continue
        lo, hi = (float(x) for x in ranges[p.name])
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"fit range of {p.name}: [{lo!r}, {hi!r}] must be two finite "
                                 "numbers, lower < upper")
        if lo < p.lower or hi > p.upper:
            raise ParameterError(f"fit range of {p.name}: [{lo:g}, {hi:g}] is not within its "
                                 f"bounds [{p.lower:g}, {p.upper:g}]")
        out.append(replace(p, value=min(max(p.value, lo), hi), lower=lo, upper=hi))
    return out


def fitted_model_names(combination: Combination, dataset_fixed: Mapping[str, float],
                       fit: Optional[Sequence[str]] = None,
                       fix: Optional[Mapping[str, float]] = None) -> list[str]:
    """The model parameters a fit of ``combination`` varies: ``fit`` (those the combination
    has) or else its defaults, less those held by ``fix``; the dataset's fixed parameters
    (``dataset_fixed``) are held unless ``fit`` names them (then their value is the start).
    Switching times are not included."""
    specs = combination.specs()
    held = dict(fix or {})
    if fit is None:
        held.update(dataset_fixed)
        return [n for n in combination.fitted_by_default() if n not in held]
    return [n for n in fit if n in specs and n not in held]


def _check_modes(switching: str, weighting: str) -> None:
    if switching not in SWITCHING_MODES:
        raise FitError(f"switching must be one of {SWITCHING_MODES}, got {switching!r}")
    if weighting not in WEIGHTINGS:
        raise FitError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")


def trial_setups(dataset) -> list[TrialSetup]:
    """The trials of ``dataset`` as the forward model sees them: label, length, sample times
    and nominal protocol (the dataset's or the trial's own, ending no earlier than its last
    sample)."""
    setups = []
    for t in dataset.trials:
        ts = np.ascontiguousarray(t.time, dtype=float)
        nominal = dataset.trial_protocol(t.id)
        setups.append(TrialSetup(t.id, t.l_mtc, ts, Protocol(
            nominal.t_on, nominal.t_off, max(nominal.t_end, float(ts[-1])))))
    return setups


def switching_notes(dataset, switching: str,
                    window: tuple[float, float] = DEFAULT_WINDOW) -> list[str]:
    """What the switching-time windows of a fit of ``dataset`` had to cut off the requested
    ``window`` (:func:`musclebench.forward.window_truncations`); empty if nothing."""
    _check_modes(switching, "trial")
    return window_truncations(trial_setups(dataset), switching,
                              (float(window[0]), float(window[1])))


def lmfit_name(qualified: str) -> str:
    """A valid lmfit parameter name for a qualified name (``activation.m`` → ``activation__m``)."""
    return re.sub(r"[^0-9a-zA-Z_]", "_", qualified.replace(".", "__"))


class FitProblem:
    """Everything one fit needs: data, model, free parameters and residuals.

    Parameters
    ----------
    dataset
        A :class:`musclebench.data.dataset.Dataset`.
    combination
        The sub-model combination to fit.
    fit
        Qualified parameter names to fit instead of the sub-models' defaults.
    fix
        ``{qualified name: value}`` held fixed (in addition to the dataset's fixed parameters).
    switching
        ``"per-trial"`` (default), ``"shared"`` (one t_on and one t_off for all trials) or
        ``"fixed"`` (nominal protocol).
    window
        (before, after) [s]: switching times are fitted in [nominal − before, nominal + after].
    weighting
        ``"trial"`` (default) or ``"point"``, see the module docstring.
    max_steps
        Step budget of every ICE (a parameter vector needing more is a failed evaluation).
    bounds
        ``{name: (lower, upper)}``: narrower fit ranges, over the dataset's ``[fit_bounds]``.
    start
        ``{name: value}``: start values of free parameters (switching times included) instead
        of the preset and nominal ones, e.g. an earlier optimum (clipped to the bounds).
    """

    def __init__(self, dataset, combination: Combination, fit: Optional[Sequence[str]] = None,
                 fix: Optional[Mapping[str, float]] = None, switching: str = "per-trial",
                 window: tuple[float, float] = DEFAULT_WINDOW, weighting: str = "trial",
                 max_steps: int = MAX_STEPS,
                 bounds: Optional[Mapping[str, tuple[float, float]]] = None,
                 start: Optional[Mapping[str, float]] = None, jacobian: str = "exact"):
        _check_modes(switching, weighting)
        if jacobian not in JACOBIANS:
            raise FitError(f"--jacobian: {jacobian!r} is not one of {', '.join(JACOBIANS)}")
        self.jacobian_method = jacobian
        self.dataset = dataset
        trials = tuple(dataset.trials)
        if not trials:
            raise FitError("the dataset has no trials")
        specs = combination.specs()
        fixed = dict(dataset.fixed_parameters)
        fixed.update(fix or {})
        fixed = {k: v for k, v in fixed.items() if k in specs}  # other combinations' parameters
        base = combination.parameters(dataset.preset, fixed)
        if fit is not None:
            unknown = [n for n in fit if n not in specs]
            if unknown:
                raise ParameterError(
                    f"--fit: {combination.name} has no parameter {', '.join(map(repr, unknown))}"
                )
        names = fitted_model_names(combination, dataset.fixed_parameters, fit, fix)
        setups = trial_setups(dataset)
        ranges = dict(getattr(dataset, "fit_bounds", {}) or {})
        ranges.update(bounds or {})
        self._build(combination, base, names, setups, [t.force for t in trials], switching,
                    window, weighting, max_steps, ranges, start)

    @classmethod
    def from_trials(cls, combination: Combination, base: ModelParameters,
                    trials: Sequence[TrialSetup], data: Sequence[np.ndarray],
                    fit: Sequence[str], switching: str = "per-trial",
                    window: tuple[float, float] = DEFAULT_WINDOW, weighting: str = "trial",
                    max_steps: int = MAX_STEPS) -> "FitProblem":
        """A fit problem of in-memory trials, each with its own nominal protocol (simulated
        experiments, for example): ``data[i]`` are the forces [N] at ``trials[i].times``, and
        ``fit`` the model parameters to fit (the rest stay at ``base``)."""
        _check_modes(switching, weighting)
        if not trials:
            raise FitError("a fit needs at least one trial")
        specs = combination.specs()
        unknown = [n for n in fit if n not in specs]
        if unknown:
            raise ParameterError(f"{combination.name} has no parameter "
                                 f"{', '.join(map(repr, unknown))}")
        self = cls.__new__(cls)
        self.dataset = None
        setups = [TrialSetup(t.label, t.l_mtc, np.ascontiguousarray(t.times, dtype=float),
                             t.protocol) for t in trials]
        self._build(combination, base, list(fit), setups, data, switching, window, weighting,
                    max_steps)
        return self

    def _build(self, combination: Combination, base: ModelParameters, names: Sequence[str],
               setups: Sequence[TrialSetup], data: Sequence[np.ndarray], switching: str,
               window: tuple[float, float], weighting: str, max_steps: int,
               ranges: Optional[Mapping[str, tuple[float, float]]] = None,
               start: Optional[Mapping[str, float]] = None) -> None:
        self.combination = combination
        self.switching = switching
        self.window = (float(window[0]), float(window[1]))
        self.weighting = weighting
        for group in combination.exclusive_groups():
            both = [n for n in group if n in names]
            if len(both) > 1:
                raise FitError(
                    f"{' and '.join(both)} enter the model only as a product and cannot be "
                    "fitted together; fit one of them"
                )
        self.base: ModelParameters = base
        # sample times, data and weights
        self.times = [s.times for s in setups]
        self.data = [np.asarray(d, float) for d in data]
        n_total = sum(t.size for t in self.times)
        self.n_points = n_total
        if weighting == "trial":
            w = [n_total / (len(setups) * t.size) for t in self.times]
        else:
            w = [1.0] * len(setups)
        self.sqrt_w = [math.sqrt(x) for x in w]
        self.t_end = [s.protocol.t_end for s in setups]
        free = _narrowed(model_free(combination, base, names), ranges or {})
        self.fit_bounds = {p.name: (p.lower, p.upper) for p in free if p.name in (ranges or {})}
        self.n_model = len(free)
        free += switching_parameters(setups, switching, self.window)
        #: what the switching windows had to cut off ``window`` (docs/fitting.md)
        self.window_notes = window_truncations(setups, switching, self.window)
        if start:  # start values other than the preset (a warm start), kept within the bounds
            free = [replace(p, value=min(max(float(start[p.name]), p.lower), p.upper))
                    if p.name in start else p for p in free]
        self.forward = ForwardModel(combination, base, setups, free, max_steps=max_steps)
        self.free: list[FreeParameter] = self.forward.free
        self.names = self.forward.names
        self.offsets = self.forward.offsets
        self.trials = self.forward.trials  # TrialSetup: label, l_mtc, times, protocol

    # -- parameters (delegated to the forward model) --------------------------------------------
    @property
    def x0(self) -> np.ndarray:
        return self.forward.x0

    @property
    def lower(self) -> np.ndarray:
        return self.forward.lower

    @property
    def upper(self) -> np.ndarray:
        return self.forward.upper

    def protocols(self, x: np.ndarray) -> list[Protocol]:
        """The switching times of every trial at parameter vector ``x``."""
        return self.forward.protocols(x)

    def model_parameters(self, x: np.ndarray) -> ModelParameters:
        """Validated model parameters at ``x`` (switching times excluded)."""
        return self.forward.model_parameters(x)

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Every parameter (fixed and fitted, switching times included) by qualified name."""
        return self.forward.values(x)

    # -- simulation and residuals -----------------------------------------------------------
    def simulate_trial(self, x: np.ndarray, i: int) -> np.ndarray:
        """Model F_MTC at the sample times of trial ``i``; raises MusclebenchError on failure."""
        return self.forward.trial_forces(x, i)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """The weighted residual vector [N] at ``x``.

        Raises
        ------
        MusclebenchError
            If the model cannot be simulated at ``x`` (ill-posed, stiff, invalid).
        """
        forces = self.forward.forces(x)
        return np.concatenate([w * (f - d) for w, f, d in zip(self.sqrt_w, forces, self.data)])

    def safe_residuals(self, x: np.ndarray) -> tuple[np.ndarray, Optional[str]]:
        """Residuals, or a large constant penalty and the reason if the model fails at ``x``.

        Raises
        ------
        LawRaisedError
            Law code raised: a bug of the plugin, never a penalty.
        """
        try:
            return self.residuals(x), None
        except LawRaisedError:
            raise
        except MusclebenchError as exc:
            return self.penalty(), str(exc)

    def penalty(self) -> np.ndarray:
        scale = 10.0 * self.base.ce.F_max
        return np.concatenate([np.full(t.size, scale * w) for t, w in zip(self.times, self.sqrt_w)])

    #: how :meth:`jacobian` differentiates: ``"exact"`` (the kernel's forward sensitivities)
    #: or ``"fd"`` (forward differences, the earlier method; a test oracle and baseline)
    jacobian_method: str = "exact"

    def jacobian(self, x: np.ndarray, r0: Optional[np.ndarray] = None) -> np.ndarray:
        """Jacobian of the weighted residuals: the forward model's block-structured Jacobian
        of the forces (:meth:`~musclebench.forward.ForwardModel.jacobian` with
        :attr:`jacobian_method`), rows weighted."""
        if r0 is None:
            r0, _ = self.safe_residuals(x)
        f0 = [r0[self.offsets[i]:self.offsets[i + 1]] / w + d
              for i, (w, d) in enumerate(zip(self.sqrt_w, self.data))]
        J = self.forward.jacobian(x, f0, method=self.jacobian_method)
        for i, w in enumerate(self.sqrt_w):
            J[self.offsets[i]:self.offsets[i + 1]] *= w
        return J
