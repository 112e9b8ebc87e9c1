"""The fit problem: which parameters vary, their bounds, and the residual vector.

One stated objective (docs/fitting.md): residuals in newtons,

    r_ij = sqrt(w_i) · (F_model,i(t_ij) − F_ij),   w_i = N / (n_trials · N_i)

for point j of trial i (N_i points, N in total), so that every trial carries the same total
weight whatever its sampling density (``weighting="trial"``, the default); ``weighting="point"``
sets w_i = 1. Every combination fitted to a dataset sees the same data and weights, so their
criteria are comparable.

Switching times are parameters too (``switch.<trial>.t_on``, ``switch.<trial>.t_off``) inside a
window around the nominal protocol, since the effective stimulation lags the recorded one (the
electro-mechanical delay). A switching time touches one trial only; :meth:`FitProblem.jacobian`
uses that structure and re-simulates just that trial for its column.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from .. import kernels
from ..errors import FitError, MusclebenchError, ParameterError
from ..model.combination import Combination, ModelParameters
from ..simulate import ATOL_L, ATOL_X, RTOL, Protocol, kernel_arrays, simulate_ice

SWITCHING_MODES = ("per-trial", "shared", "fixed")
#: Switching times are fitted within [nominal − 50 ms, nominal + 50 ms]. Recorded switch-off
#: times in particular are unreliable (Rockenfeller et al. 2016); on the measured piglet curves a
#: −20 ms limit was reached by half of the trials.
DEFAULT_WINDOW = (0.05, 0.05)
WEIGHTINGS = ("trial", "point")
#: Step budget of one ICE inside a fit: a parameter set whose ICE needs more steps counts as a
#: failed evaluation. Damped built-ins need 100-300 steps; undamped ones near the eccentric
#: asymptote become stiff (docs/model.md §5) and would otherwise dominate the run time.
FIT_MAX_STEPS = 5_000
_GROUP_INDEX = {"ce": 0, "activation": 1, "eccentric": 2, "series": 3}


@dataclass(frozen=True)
class FreeParameter:
    """One fitted parameter: qualified name, start value, bounds, unit."""

    name: str
    value: float
    lower: float
    upper: float
    unit: str
    trial: Optional[int] = None  # switching time of this trial only
    kind: str = "model"  # "model", "t_on" or "t_off"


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
    """

    def __init__(self, dataset, combination: Combination, fit: Optional[Sequence[str]] = None,
                 fix: Optional[Mapping[str, float]] = None, switching: str = "per-trial",
                 window: tuple[float, float] = DEFAULT_WINDOW, weighting: str = "trial"):
        if switching not in SWITCHING_MODES:
            raise FitError(f"switching must be one of {SWITCHING_MODES}, got {switching!r}")
        if weighting not in WEIGHTINGS:
            raise FitError(f"weighting must be one of {WEIGHTINGS}, got {weighting!r}")
        self.dataset = dataset
        self.combination = combination
        self.switching = switching
        self.window = (float(window[0]), float(window[1]))
        self.weighting = weighting
        self.trials = tuple(dataset.trials)
        if not self.trials:
            raise FitError("the dataset has no trials")
        specs = combination.specs()
        fixed = dict(dataset.fixed_parameters)
        fixed.update(fix or {})
        fixed = {k: v for k, v in fixed.items() if k in specs}  # other combinations' parameters
        self.base: ModelParameters = combination.parameters(dataset.preset, fixed)
        if fit is None:
            names = [n for n in combination.fitted_by_default() if n not in fixed]
        else:
            unknown = [n for n in fit if n not in specs]
            if unknown:
                raise ParameterError(
                    f"--fit: {combination.name} has no parameter {', '.join(map(repr, unknown))}"
                )
            names = [n for n in fit if n not in (fix or {})]
        for group in combination.exclusive_groups():
            both = [n for n in group if n in names]
            if len(both) > 1:
                raise FitError(
                    f"{' and '.join(both)} enter the model only as a product and cannot be "
                    "fitted together; fit one of them"
                )
        values = self.base.flat()
        self.free: list[FreeParameter] = [
            FreeParameter(n, values[n], specs[n].lower, specs[n].upper, specs[n].unit)
            for n in names
        ]
        self.n_model = len(self.free)
        self.free += self._switching_parameters()
        self.names = [p.name for p in self.free]
        # sample times, data and weights
        self.times = [np.asarray(t.time, float) for t in self.trials]
        self.data = [np.asarray(t.force, float) for t in self.trials]
        n_total = sum(t.size for t in self.times)
        self.n_points = n_total
        if weighting == "trial":
            w = [n_total / (len(self.trials) * t.size) for t in self.times]
        else:
            w = [1.0] * len(self.trials)
        self.sqrt_w = [math.sqrt(x) for x in w]
        self.offsets = np.cumsum([0] + [t.size for t in self.times])
        nominal = dataset.protocol
        self.t_end = [max(nominal.t_end, float(t[-1])) for t in self.times]
        # fast path: parameter vectors for the compiled kernel
        self._compiled = combination.compiled
        self._arrays = kernel_arrays(self.base)
        self._slots = []
        for p in self.free[: self.n_model]:
            group, _, field = p.name.partition(".")
            model = combination.parameter_models()[group]
            self._slots.append((_GROUP_INDEX[group], list(model.model_fields).index(field)))
        self._out = [np.empty((len(kernels.ROWS), t.size)) for t in self.times]
        self.last_error: Optional[str] = None

    # -- parameters ---------------------------------------------------------------------------
    def _switching_parameters(self) -> list[FreeParameter]:
        nominal = self.dataset.protocol
        before, after = self.window
        if self.switching == "fixed":
            return []

        def window(t0: float, kind: str, trial: Optional[int], name: str) -> FreeParameter:
            return FreeParameter(name, t0, max(0.0, t0 - before), t0 + after, "s", trial, kind)

        if self.switching == "shared":
            return [window(nominal.t_on, "t_on", None, "switch.t_on"),
                    window(nominal.t_off, "t_off", None, "switch.t_off")]
        out = []
        for i, trial in enumerate(self.trials):
            out.append(window(nominal.t_on, "t_on", i, f"switch.{trial.id}.t_on"))
            out.append(window(nominal.t_off, "t_off", i, f"switch.{trial.id}.t_off"))
        return out

    @property
    def x0(self) -> np.ndarray:
        return np.array([p.value for p in self.free])

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.lower for p in self.free])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.upper for p in self.free])

    def protocols(self, x: np.ndarray) -> list[Protocol]:
        """The switching times of every trial at parameter vector ``x``."""
        nominal = self.dataset.protocol
        on = [nominal.t_on] * len(self.trials)
        off = [nominal.t_off] * len(self.trials)
        for p, v in zip(self.free[self.n_model:], x[self.n_model:]):
            targets = range(len(self.trials)) if p.trial is None else (p.trial,)
            for i in targets:
                if p.kind == "t_on":
                    on[i] = float(v)
                else:
                    off[i] = float(v)
        return [Protocol(min(a, b), max(a, b), self.t_end[i])
                for i, (a, b) in enumerate(zip(on, off))]

    def model_parameters(self, x: np.ndarray) -> ModelParameters:
        """Validated model parameters at ``x`` (switching times excluded)."""
        return self.base.replace({p.name: float(v) for p, v in zip(self.free, x[: self.n_model])})

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Every parameter (fixed and fitted, switching times included) by qualified name."""
        out = self.model_parameters(x).flat()
        out.update({p.name: float(v) for p, v in zip(self.free[self.n_model:], x[self.n_model:])})
        return out

    # -- simulation and residuals -----------------------------------------------------------
    def _arrays_at(self, x: np.ndarray) -> tuple[np.ndarray, ...]:
        arrays = [a.copy() for a in self._arrays]
        for (g, j), v in zip(self._slots, x[: self.n_model]):
            arrays[g][j] = v
        return tuple(arrays)

    def simulate_trial(self, x: np.ndarray, i: int, arrays=None, protocol=None) -> np.ndarray:
        """Model F_MTC at the sample times of trial ``i``; raises MusclebenchError on failure."""
        protocol = protocol or self.protocols(x)[i]
        trial = self.trials[i]
        if self._compiled:
            c, a, e, s = arrays if arrays is not None else self._arrays_at(x)
            comb = self.combination
            out = self._out[i]
            status, tf, lf, qf, _ = kernels.simulate_kernel(
                comb.activation.kernel, comb.eccentric.kernel, comb.series.kernel, c, a, e, s,
                trial.l_mtc, protocol.t_on, protocol.t_off, protocol.t_end, self.times[i],
                RTOL, ATOL_L, ATOL_X, FIT_MAX_STEPS, out,
            )
            if status != kernels.OK:
                # Re-run through the public simulator for its precise, typed error message.
                simulate_ice(comb, self.model_parameters(x), trial.l_mtc, protocol,
                             times=self.times[i], max_steps=FIT_MAX_STEPS)
                raise MusclebenchError(f"simulation failed with status {status}")
            return out[0].copy()
        res = simulate_ice(self.combination, self.model_parameters(x), trial.l_mtc, protocol,
                           times=self.times[i])
        return res.F_MTC

    def trial_residual(self, x: np.ndarray, i: int, arrays=None, protocol=None) -> np.ndarray:
        return self.sqrt_w[i] * (self.simulate_trial(x, i, arrays, protocol) - self.data[i])

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """The weighted residual vector [N] at ``x``.

        Raises
        ------
        MusclebenchError
            If the model cannot be simulated at ``x`` (ill-posed, stiff, invalid).
        """
        arrays = self._arrays_at(x) if self._compiled else None
        protocols = self.protocols(x)
        return np.concatenate([self.trial_residual(x, i, arrays, protocols[i])
                               for i in range(len(self.trials))])

    def safe_residuals(self, x: np.ndarray) -> tuple[np.ndarray, Optional[str]]:
        """Residuals, or a large constant penalty and the reason if the model fails at ``x``."""
        try:
            return self.residuals(x), None
        except MusclebenchError as exc:
            return self.penalty(), str(exc)

    def penalty(self) -> np.ndarray:
        scale = 10.0 * self.base.ce.F_max
        return np.concatenate([np.full(t.size, scale * w) for t, w in zip(self.times, self.sqrt_w)])

    def jacobian(self, x: np.ndarray, r0: Optional[np.ndarray] = None) -> np.ndarray:
        """Forward-difference Jacobian exploiting the block structure: a model parameter column
        needs every trial, a switching-time column only its own trial."""
        if r0 is None:
            r0, _ = self.safe_residuals(x)
        J = np.zeros((r0.size, x.size))
        lo, hi = self.lower, self.upper
        for j, p in enumerate(self.free):
            h = 1e-7 * max(abs(x[j]), 1e-3 * (hi[j] - lo[j]))
            if p.kind != "model":
                h = 1e-6
            sign = 1.0 if x[j] + h <= hi[j] else -1.0
            xp = x.copy()
            xp[j] += sign * h
            trials = range(len(self.trials)) if p.trial is None else (p.trial,)
            arrays = self._arrays_at(xp) if self._compiled else None
            protocols = self.protocols(xp)
            for i in trials:
                sl = slice(self.offsets[i], self.offsets[i + 1])
                try:
                    ri = self.trial_residual(xp, i, arrays, protocols[i])
                except MusclebenchError:
                    continue  # column part left at zero: the step left the feasible region
                J[sl, j] = (ri - r0[sl]) / (sign * h)
        return J
