"""The forward model: simulated forces, and their block-structured Jacobian, at a parameter vector.

One :class:`ForwardModel` owns every call into a combination's compiled kernel for a set of
trials: which model parameters are free (the rest stay at the base values), how switching
times are parameterised (per trial, shared, or nominal), one step budget, and one
finite-difference Jacobian. The fit (:mod:`musclebench.fit.problem`), the sensitivity and
experiment-design analyses, the EMD refits and the report's model curves all go through it, so
there is one place that knows how to simulate "at x".
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from .errors import FitError, LawRaisedError, MusclebenchError, ProtocolError
from .kernel import status as st
from .kernel.compose import kernel_for
from .model.combination import Combination, ModelParameters
from .simulate import COLUMNS, MAX_STEPS, RTOL, ICEResult, Protocol, run_kernel, simulate_ice
from .simulate import status_error


@dataclass(frozen=True)
class TrialSetup:
    """What the forward model needs of one trial: length, sample times, nominal protocol."""

    label: str
    l_mtc: float
    times: np.ndarray
    protocol: Protocol


@dataclass(frozen=True)
class FreeParameter:
    """One free entry of x: qualified name, start value, bounds, unit.

    ``kind`` is ``"model"`` for a model parameter, ``"t_on"`` or ``"t_off"`` for a switching
    time, which belongs to trial ``trial`` only (``None``: shared by every trial).
    """

    name: str
    value: float
    lower: float
    upper: float
    unit: str
    trial: Optional[int] = None
    kind: str = "model"


#: Relative forward-difference step of model parameters (× ``max(|x|, 1e-3 · bound range)``).
#: About sqrt(RTOL): the forces carry the integrator's error (~RTOL), so a smaller step turns
#: it into Jacobian noise that stalls the optimiser (docs/fitting.md, "When a start converges").
FD_REL_STEP = 1e-4
#: Forward-difference step of switching times [s].
FD_SWITCH_STEP = 1e-5


class ForwardModel:
    """Forces of ``combination`` at the trials for a parameter vector x.

    Parameters
    ----------
    combination, base
        The model and the values of every parameter not in x.
    trials
        The trials (:class:`TrialSetup`), each with its own nominal protocol.
    free
        The entries of x: the free model parameters first, then switching times.
    max_steps
        Step budget of every ICE; a parameter vector needing more fails.
    backend
        ``"compiled"`` (default) or ``"python"`` (the same kernel uncompiled).
    """

    def __init__(self, combination: Combination, base: ModelParameters,
                 trials: Sequence[TrialSetup], free: Sequence[FreeParameter],
                 max_steps: int = MAX_STEPS, rtol: float = RTOL, backend: str = "compiled"):
        self.combination = combination
        self.base = base
        # writable contiguous sample times: the kernel is compiled for those
        self.trials = [TrialSetup(t.label, float(t.l_mtc), np.array(t.times, dtype=float),
                                  t.protocol) for t in trials]
        self.free = list(free)
        kinds = [p.kind for p in self.free]
        self.n_model = kinds.index("t_on") if "t_on" in kinds else len(kinds)
        if any(k != "model" for k in kinds[: self.n_model]) or any(
                k == "model" for k in kinds[self.n_model:]):
            raise ValueError("free model parameters must come before switching times")
        self.names = [p.name for p in self.free]
        self.max_steps = int(max_steps)
        self.rtol = float(rtol)
        self.kernel = kernel_for(combination, compiled=backend != "python")
        self._p0 = np.array(base.vector)
        self._index = np.array([combination.vector_index(p.name)
                                for p in self.free[: self.n_model]], dtype=int)
        self._rows = len(COLUMNS) - 1 + self.kernel.n_state
        self._out = [np.empty((self._rows, t.times.size)) for t in self.trials]
        self._info = np.zeros(st.INFO_SIZE)
        self.offsets = np.cumsum([0] + [t.times.size for t in self.trials])

    # -- parameters ------------------------------------------------------------------------
    @property
    def x0(self) -> np.ndarray:
        return np.array([p.value for p in self.free])

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.lower for p in self.free])

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.upper for p in self.free])

    def parameter_vector(self, x: np.ndarray) -> np.ndarray:
        """The kernel's parameter vector at x (no validation: x is within bounds in a fit)."""
        p = self._p0.copy()
        p[self._index] = x[: self.n_model]
        return p

    def model_parameters(self, x: np.ndarray) -> ModelParameters:
        """Validated model parameters at x (switching times excluded)."""
        return self.base.replace({p.name: float(v)
                                  for p, v in zip(self.free, x[: self.n_model])})

    def values(self, x: np.ndarray) -> dict[str, float]:
        """Every parameter (fixed and free, switching times included) by qualified name."""
        out = self.model_parameters(x).flat()
        out.update({p.name: float(v) for p, v in zip(self.free[self.n_model:], x[self.n_model:])})
        return out

    def protocols(self, x: np.ndarray) -> list[Protocol]:
        """The switching times of every trial at x."""
        on = [t.protocol.t_on for t in self.trials]
        off = [t.protocol.t_off for t in self.trials]
        for p, v in zip(self.free[self.n_model:], x[self.n_model:]):
            targets = range(len(self.trials)) if p.trial is None else (p.trial,)
            for i in targets:
                if p.kind == "t_on":
                    on[i] = float(v)
                else:
                    off[i] = float(v)
        out = []
        for i, (t_on, t_off, trial) in enumerate(zip(on, off, self.trials)):
            if t_off < t_on:  # never reorder: a swapped pair is another stimulation
                raise ProtocolError(
                    f"trial {trial.label!r}: switching times cross, t_on = {t_on:.6g} s after "
                    f"t_off = {t_off:.6g} s ({self._switch_names(i)}); a fit keeps "
                    "t_on <= t_off by its windows (docs/fitting.md, \"Switching times\")")
            out.append(Protocol(t_on, t_off, trial.protocol.t_end))
        return out

    def _switch_names(self, i: int) -> str:
        """The free switching times of trial ``i``, or "nominal times" (for an error message)."""
        names = [p.name for p in self.free[self.n_model:] if p.trial in (None, i)]
        return ", ".join(names) or "nominal times"

    # -- forces ----------------------------------------------------------------------------
    def trial_forces(self, x: np.ndarray, i: int, p: Optional[np.ndarray] = None,
                     protocol: Optional[Protocol] = None) -> np.ndarray:
        """F_MTC [N] of trial ``i`` at its sample times.

        Raises
        ------
        MusclebenchError
            The typed simulation error (ill-posed, step budget, a law's invalid value).
        """
        p = self.parameter_vector(x) if p is None else p
        protocol = protocol or self.protocols(x)[i]
        trial = self.trials[i]
        out = self._out[i]
        status = run_kernel(self.kernel, self.combination, p, trial.l_mtc, protocol,
                            trial.times, self.rtol, self.max_steps, out, self._info)
        if status != st.OK:
            raise status_error(self.combination, self.kernel, status, self._info, trial.l_mtc,
                               self.max_steps, p)
        return out[0].copy()

    def forces(self, x: np.ndarray) -> list[np.ndarray]:
        """F_MTC of every trial at x."""
        p = self.parameter_vector(x)
        prots = self.protocols(x)
        return [self.trial_forces(x, i, p, prots[i]) for i in range(len(self.trials))]

    def simulate(self, x: np.ndarray, i: int, times: Optional[Sequence[float]] = None
                 ) -> ICEResult:
        """Every output of trial ``i`` at x, at ``times`` (default: the trial's sample times;
        for example a dense grid for figures)."""
        t = self.trials[i].times if times is None else np.asarray(times, float)
        return simulate_ice(self.combination, self.model_parameters(x), self.trials[i].l_mtc,
                            self.protocols(x)[i], times=t, rtol=self.rtol,
                            max_steps=self.max_steps,
                            backend="compiled" if self.kernel.compiled else "python")

    def directions(self, i: int) -> tuple[list[int], np.ndarray]:
        """The entries of x that move trial ``i``'s forces, and the kernel's direction of each
        (the parameter vector's index of a model parameter, -1 for t_on, -2 for t_off)."""
        cols, dirs = [], []
        for j, par in enumerate(self.free):
            if par.kind == "model":
                cols.append(j)
                dirs.append(int(self._index[j]))
            elif par.trial is None or par.trial == i:
                cols.append(j)
                dirs.append(-1 if par.kind == "t_on" else -2)
        return cols, np.array(dirs, dtype=np.int64)

    def trial_derivatives(self, x: np.ndarray, i: int, p: Optional[np.ndarray] = None,
                          protocol: Optional[Protocol] = None
                          ) -> tuple[np.ndarray, Optional[np.ndarray], list[int]]:
        """F_MTC of trial ``i`` and its exact derivatives (forward sensitivities, one
        integration) with respect to the entries of x that move it: (forces, dF/dx[cols]
        as samples × len(cols), cols). The derivatives are ``None`` if the stiff integrator
        could not carry them (status SENS_STIFF: a singular stage system); the forces are
        then simulated alone.

        Raises
        ------
        MusclebenchError
            The typed simulation error (ill-posed, step budget, a law's invalid value).
        """
        p = self.parameter_vector(x) if p is None else p
        protocol = protocol or self.protocols(x)[i]
        trial = self.trials[i]
        cols, dirs = self.directions(i)
        out = self._out[i]
        dF = np.empty((dirs.size, trial.times.size))
        status = run_kernel(self.kernel, self.combination, p, trial.l_mtc, protocol,
                            trial.times, self.rtol, self.max_steps, out, self._info, dirs, dF)
        if status == st.SENS_STIFF:
            return self.trial_forces(x, i, p, protocol), None, cols
        if status != st.OK:
            raise status_error(self.combination, self.kernel, status, self._info, trial.l_mtc,
                               self.max_steps, p)
        return out[0].copy(), dF.T, cols

    def jacobian(self, x: np.ndarray, f0: Sequence[np.ndarray],
                 steps: Optional[Sequence[float]] = None, central: bool = False,
                 strict: bool = False, method: str = "exact") -> np.ndarray:
        """∂F/∂x (stacked trials × entries of x), using the structure: a model-parameter column
        needs every trial, a switching-time column only its own trial.

        Parameters
        ----------
        x, f0
            The point and the forces there (one array per trial).
        method
            ``"exact"`` (default): the kernel's forward sensitivities, one integration per
            trial, exact to the integrator's tolerance (stiff ICEs included); a trial whose
            stiff stage system cannot be solved (SENS_STIFF) gets finite differences. ``"fd"``: finite differences for
            every column (``steps``/``central`` imply it).
        steps
            Absolute step of each entry of x for finite differences (default:
            ``FD_REL_STEP`` · max(abs(x), 10⁻³ · bound range) for model parameters,
            ``FD_SWITCH_STEP`` for switching times). A zero step gives a zero column.
        central
            Central differences where x ± h lie within the bounds; otherwise (and by default)
            one-sided, forward unless that leaves the upper bound.
        strict
            Raise the simulation error of a trial that cannot be simulated at a finite-
            difference step. By default a step that cannot be simulated (no force equilibrium,
            the step budget, a law's invalid value there) is replaced by the step on the other
            side of x (a one-sided difference): a zero column would claim the parameter has no
            effect, and a fit would stop there. If that step fails too (or leaves the bounds),
            the trial's part of the column is zero when every failure is infeasible (x is on the
            edge of the feasible region), else the error is raised. A law's exception
            (:class:`~musclebench.errors.LawRaisedError`) is always raised; so is any error of
            the exact derivatives at x itself but an infeasible one.
        """
        if method not in ("exact", "fd"):
            raise ValueError(f"unknown Jacobian method {method!r}")
        J = np.zeros((int(self.offsets[-1]), x.size))
        if method == "fd" or steps is not None or central:
            self._fd_columns(J, x, f0, range(len(self.trials)), steps, central, strict)
            return J
        p = self.parameter_vector(x)
        prots = self.protocols(x)
        stiff = []
        for i in range(len(self.trials)):
            try:
                _, d, cols = self.trial_derivatives(x, i, p, prots[i])
            except MusclebenchError as exc:
                if strict or not getattr(exc, "infeasible", False):
                    raise
                continue  # x itself has no trajectory for this trial: its rows stay zero
            if d is None:
                stiff.append(i)
                continue
            J[self.offsets[i]:self.offsets[i + 1], cols] = d
        if stiff:
            self._fd_columns(J, x, f0, stiff, steps, central, strict)
        return J

    def _fd_columns(self, J: np.ndarray, x: np.ndarray, f0: Sequence[np.ndarray], rows,
                    steps, central: bool, strict: bool) -> None:
        """Finite-difference columns of the trials ``rows`` into J (see :meth:`jacobian`)."""
        lo, hi = self.lower, self.upper
        rows = set(rows)
        for j, par in enumerate(self.free):
            if steps is not None:
                h = float(steps[j])
            elif par.kind == "model":
                h = FD_REL_STEP * max(abs(x[j]), 1e-3 * (hi[j] - lo[j]))
            else:
                h = FD_SWITCH_STEP
            if h == 0.0:
                continue
            if central and x[j] - h >= lo[j] and x[j] + h <= hi[j]:
                points = (x[j] - h, x[j] + h)
            elif x[j] + h <= hi[j]:
                points = (x[j], x[j] + h)
            else:
                points = (x[j] - h, x[j])
            trials = [i for i in (range(len(self.trials)) if par.trial is None else (par.trial,))
                      if i in rows]
            if not trials:
                continue
            ends = [self._forces_at(x, j, v, trials, f0, strict) for v in points]
            for i in trials:
                sl = slice(self.offsets[i], self.offsets[i + 1])
                J[sl, j] = self._quotient(x, j, i, points, [e[i] for e in ends], f0)

    def _quotient(self, x: np.ndarray, j: int, i: int, points, got, f0) -> np.ndarray:
        """The difference quotient of trial i for entry j from the forces at ``points`` (an
        array, or the error of a step that cannot be simulated), see :meth:`jacobian`."""
        if all(isinstance(g, np.ndarray) for g in got):
            return (got[1] - got[0]) / (points[1] - points[0])
        xj = x[j]
        errors = [g for g in got if not isinstance(g, np.ndarray)]
        ok = [(v, g) for v, g in zip(points, got) if isinstance(g, np.ndarray) and v != xj]
        if ok:  # central: the end that could be simulated, against x
            v, g = ok[0]
            return (g - f0[i]) / (v - xj)
        if any(v == xj for v in points):  # one-sided: the step the other way
            other = 2.0 * xj - next(v for v in points if v != xj)
            if self.lower[j] <= other <= self.upper[j] and other != xj:
                g = self._forces_at(x, j, other, (i,), f0, strict=False)[i]
                if isinstance(g, np.ndarray):
                    return (f0[i] - g) / (xj - other)
                errors.append(g)
        # Both sides fail. On the edge of the feasible region (every error infeasible: e.g. a
        # step budget that x itself only just meets) there is no derivative to take: this
        # trial's part of the column stays zero, as the optimiser cannot go there anyway.
        # Anything else (a law's invalid value) is the law's failure.
        for err in errors:
            if not getattr(err, "infeasible", False):
                raise err
        return np.zeros_like(f0[i])

    def _forces_at(self, x: np.ndarray, j: int, v: float, trials, f0, strict: bool
                   ) -> dict[int, "np.ndarray | MusclebenchError"]:
        """Forces of ``trials`` with entry j of x set to v (f0 where v is x[j]); the error of a
        trial that cannot be simulated there instead, unless ``strict`` (a law's exception is
        raised)."""
        if v == x[j]:
            return {i: f0[i] for i in trials}
        xp = x.copy()
        xp[j] = v
        p = self.parameter_vector(xp)
        prots = self.protocols(xp)
        out: dict[int, np.ndarray] = {}
        for i in trials:
            try:
                out[i] = self.trial_forces(xp, i, p, prots[i])
            except MusclebenchError as exc:
                if strict or isinstance(exc, LawRaisedError):
                    raise
                out[i] = exc
        return out


def forces_at(combination: Combination, params: ModelParameters,
              trials: Sequence[TrialSetup]) -> list[np.ndarray]:
    """F_MTC [N] of every trial at ``params`` (a forward model with nothing free).

    Raises
    ------
    MusclebenchError
        The typed simulation error of the first trial that cannot be simulated.
    """
    return ForwardModel(combination, params, trials, []).forces(np.empty(0))


def switching_windows(protocol: Protocol, window: tuple[float, float]
                      ) -> tuple[tuple[float, float], tuple[float, float]]:
    """The fit ranges ``((lo, hi) of t_on, (lo, hi) of t_off)`` of a trial with the nominal
    ``protocol``: [nominal − window[0], nominal + window[1]], truncated so that neither window
    leaves the stimulation — t_on ≤ m ≤ t_off with m the midpoint of the nominal train, so the
    two can never cross — nor the recording (t_on ≥ 0, t_off ≤ t_end).

    Raises
    ------
    FitError
        If a window is empty (a stimulation of zero length at the end of the recording).
    """
    before, after = window
    mid = 0.5 * (protocol.t_on + protocol.t_off)
    on = (max(0.0, protocol.t_on - before), min(protocol.t_on + after, mid))
    off = (max(protocol.t_off - before, mid), min(protocol.t_off + after, protocol.t_end))
    for which, (lo, hi) in (("t_on", on), ("t_off", off)):
        if not lo < hi:
            raise FitError(f"switching time {which}: no room to fit it within "
                           f"[{lo:.6g}, {hi:.6g}] s (nominal t_on = {protocol.t_on:g} s, "
                           f"t_off = {protocol.t_off:g} s, t_end = {protocol.t_end:g} s, "
                           f"--window {before:g} {after:g}); use --switching fixed")
    return on, off


def window_truncations(trials: Sequence[TrialSetup], mode: str,
                       window: tuple[float, float]) -> list[str]:
    """What :func:`switching_windows` cut off the requested windows, one sentence per kind
    (empty when nothing was cut, and for ``mode == "fixed"``): the notes a comparison reports
    beside its result."""
    if mode == "fixed" or not trials:
        return []
    before, after = window
    first = trials[0].protocol
    if mode == "shared" and any((t.protocol.t_on, t.protocol.t_off) != (first.t_on, first.t_off)
                                for t in trials):
        return []  # no shared switching times: the fits refuse them (switching_parameters)
    shown = [TrialSetup("shared", 0.0, trials[0].times, _shared_protocol(trials))] \
        if mode == "shared" else trials
    mid_cut, end_cut = [], []
    for t in shown:
        p = t.protocol
        try:
            on, off = switching_windows(p, window)
        except FitError:  # an empty window: the fits refuse it with this message
            continue
        if on[1] < p.t_on + after or off[0] > p.t_off - before:
            mid_cut.append((t.label, p.t_off - p.t_on, on, off))
        if off[1] < p.t_off + after:
            end_cut.append(t.label)
    what = "the shared switching times" if mode == "shared" else \
        f"{{n}} of {len(trials)} trials"
    notes = []
    if mid_cut:
        lengths = sorted(1e3 * d for _, d, _, _ in mid_cut)
        span = f"{lengths[0]:.4g}" + (f"-{lengths[-1]:.4g}" if lengths[-1] > lengths[0] else "")
        label, _, on, off = mid_cut[0]
        notes.append(
            f"switching windows truncated at the midpoint of the stimulation (t_on <= midpoint "
            f"<= t_off, so that they cannot cross) for {what.format(n=len(mid_cut))}: "
            f"stimulation {span} ms against "
            f"--window {before:g} {after:g} s; e.g. {label}: t_on in [{on[0]:.6g}, {on[1]:.6g}] "
            f"s, t_off in [{off[0]:.6g}, {off[1]:.6g}] s")
    if end_cut:
        notes.append(f"t_off windows truncated at the end of the recording for "
                     f"{what.format(n=len(end_cut))} (e.g. {end_cut[0]})")
    return notes


def _shared_protocol(trials: Sequence[TrialSetup]) -> Protocol:
    """The nominal protocol of shared switching times: the first trial's, ending with the
    shortest recording (the shared t_off must lie within every trial)."""
    p = trials[0].protocol
    return Protocol(p.t_on, p.t_off, min(t.protocol.t_end for t in trials))


def switching_parameters(trials: Sequence[TrialSetup], mode: str,
                         window: tuple[float, float]) -> list[FreeParameter]:
    """Free switching times: ``"per-trial"`` (``switch.<label>.t_on`` / ``.t_off``),
    ``"shared"`` (``switch.t_on``, ``switch.t_off``) or ``"fixed"`` (none), each within
    [nominal − window[0], nominal + window[1]] truncated by :func:`switching_windows` (t_on
    never after the midpoint of the nominal stimulation, t_off never before it: the fitted
    times cannot cross)."""
    if mode == "fixed":
        return []

    def pair(protocol: Protocol, trial: Optional[int], prefix: str) -> list[FreeParameter]:
        try:
            on, off = switching_windows(protocol, window)
        except FitError as exc:
            raise FitError(f"{prefix.rstrip('.') or 'switch'}: {exc}") from None
        return [FreeParameter(f"{prefix}t_on", protocol.t_on, on[0], on[1], "s", trial, "t_on"),
                FreeParameter(f"{prefix}t_off", protocol.t_off, off[0], off[1], "s", trial,
                              "t_off")]

    if mode == "shared":
        nominal = trials[0].protocol
        differ = [t.label for t in trials
                  if (t.protocol.t_on, t.protocol.t_off) != (nominal.t_on, nominal.t_off)]
        if differ:
            raise FitError(f"--switching shared: one t_on and t_off for all trials, but trial "
                           f"{differ[0]!r} has a stimulation protocol of its own "
                           f"({len(differ)} of {len(trials)} differ from trial "
                           f"{trials[0].label!r}); use --switching per-trial or fixed")
        return pair(_shared_protocol(trials), None, "switch.")
    out = []
    for i, t in enumerate(trials):
        out += pair(t.protocol, i, f"switch.{t.label}.")
    return out


def model_free(combination: Combination, base: ModelParameters, names: Sequence[str]
               ) -> list[FreeParameter]:
    """Free-parameter entries for model parameters ``names`` at their base values and bounds."""
    specs = combination.specs()
    values = base.flat()
    return [FreeParameter(n, values[n], specs[n].lower, specs[n].upper, specs[n].unit)
            for n in names]
