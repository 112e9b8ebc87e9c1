"""The isometric contraction experiment (ICE): protocol, simulator and its result.

``simulate_ice`` integrates a combination from its static equilibrium at t = 0 through a full
stimulation (σ = 1 on [t_on, t_off)), piecewise so that no step crosses a switching time, and
returns every output at the requested sample times. Combinations whose three sub-models have a
compiled kernel run in :mod:`musclebench.kernels`; any other runs the same equations in plain
Python (:mod:`musclebench.model.equilibrium` with scipy's ``RK45`` stepped by hand).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from scipy.integrate import RK45
from scipy.optimize import brentq

from . import kernels
from .errors import IllPosedStateError, ProtocolError, SimulationError
from .model.combination import Combination, ModelParameters
from .model.elements import f_isom, f_pee
from .model.equilibrium import NoEquilibrium, solve_velocity

#: Default integration tolerances (chosen with benchmarks/bench_simulate.py: max |ΔF| ≪ 1e-4 N).
RTOL = 2e-8
ATOL_L = 1e-10
ATOL_X = 1e-9
#: Step budget of one ICE. Smooth damped ICEs need 100-300 steps; the undamped models become
#: stiff near the eccentric asymptote (MODEL.md §5) and may need far more.
MAX_STEPS = 200_000

COLUMNS = kernels.ROWS


@dataclass(frozen=True)
class Protocol:
    """Stimulation protocol of an ICE: σ = 1 for t_on ≤ t < t_off, 0 otherwise, until t_end [s]."""

    t_on: float = 0.1
    t_off: float = 1.1
    t_end: float = 1.5

    def __post_init__(self) -> None:
        for name in ("t_on", "t_off", "t_end"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ProtocolError(f"protocol {name} = {v!r} is not a finite number")
        if self.t_on < 0:
            raise ProtocolError(f"protocol t_on = {self.t_on} s is negative")
        if self.t_off < self.t_on:
            raise ProtocolError(
                f"protocol t_off = {self.t_off} s is before t_on = {self.t_on} s"
            )
        if self.t_end < self.t_off:
            raise ProtocolError(
                f"protocol t_end = {self.t_end} s is before t_off = {self.t_off} s"
            )

    def times(self, dt: float) -> np.ndarray:
        """Uniform sample times 0, dt, …, t_end."""
        if not (math.isfinite(dt) and dt > 0):
            raise ProtocolError(f"dt = {dt} must be a positive number of seconds")
        n = int(math.floor(self.t_end / dt + 1e-9)) + 1
        return np.arange(n) * dt


@dataclass(frozen=True)
class ICEResult:
    """Outputs of one simulated ICE, each an array over ``time``.

    Forces in N, lengths in m, velocities in m/s (v < 0 shortening), ``q`` dimensionless,
    ``state`` the activation state (γ for Hatze, q for Zajac).
    """

    time: np.ndarray
    F_MTC: np.ndarray
    l_CE: np.ndarray
    v_CE: np.ndarray
    q: np.ndarray
    F_CE: np.ndarray
    F_PEE: np.ndarray
    F_SEE: np.ndarray
    F_SDE: np.ndarray
    state: np.ndarray
    l_MTC: float
    n_steps: int = 0

    def columns(self) -> dict[str, np.ndarray]:
        return {"time": self.time, **{c: getattr(self, c) for c in COLUMNS}}


def _check_times(times: np.ndarray, protocol: Protocol) -> np.ndarray:
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size == 0:
        raise ProtocolError("sample times must be a non-empty 1-D sequence")
    if not np.all(np.isfinite(times)):
        raise ProtocolError("sample times contain NaN or infinite values")
    if times[0] < 0:
        raise ProtocolError(f"sample time {times[0]} s is negative")
    bad = np.nonzero(np.diff(times) <= 0)[0]
    if bad.size:
        i = int(bad[0])
        raise ProtocolError(
            f"sample times must increase strictly: times[{i + 1}] = {times[i + 1]} s "
            f"follows {times[i]} s"
        )
    if times[-1] > protocol.t_end + 1e-12:
        raise ProtocolError(f"sample time {times[-1]} s is after t_end = {protocol.t_end} s")
    return times


def kernel_arrays(params: ModelParameters) -> tuple[np.ndarray, ...]:
    """Parameter vectors in field order, as the compiled kernel reads them (cached)."""
    return params.vectors


def simulate_ice(
    combination: Combination,
    params: ModelParameters,
    l_mtc: float,
    protocol: Protocol = Protocol(),
    times: Optional[Sequence[float]] = None,
    dt: float = 1e-3,
    rtol: float = RTOL,
    backend: str = "auto",
    max_steps: int = MAX_STEPS,
) -> ICEResult:
    """Simulate one isometric contraction experiment.

    Parameters
    ----------
    combination, params
        The model and its parameter values (``combination.parameters(preset="piglet")``).
    l_mtc
        Fixed MTC length [m].
    protocol
        Switching times and end time.
    times
        Increasing sample times in [0, t_end] (irregular allowed); default every ``dt``.
    rtol
        Relative tolerance of the integrator.
    backend
        ``"auto"`` (compiled when available), ``"compiled"`` or ``"python"``.
    max_steps
        Step budget of the integrator; exceeding it raises :class:`SimulationError`.

    Raises
    ------
    IllPosedStateError
        No finite CE velocity balances the forces (undamped beyond the eccentric asymptote).
    ProtocolError
        Impossible protocol or sample times.
    """
    if not (isinstance(l_mtc, (int, float, np.floating)) and math.isfinite(l_mtc) and l_mtc > 0):
        raise ProtocolError(f"l_MTC = {l_mtc!r} must be a positive length in metres")
    t = _check_times(protocol.times(dt) if times is None else times, protocol)
    slack = combination.series.slack_length(params.series)
    if l_mtc <= slack:
        raise ProtocolError(
            f"l_MTC = {l_mtc} m is not longer than the SEE slack length {slack} m: "
            "no isometric equilibrium"
        )
    if backend == "auto":
        backend = "compiled" if combination.compiled else "python"
    if backend == "compiled":
        if not combination.compiled:
            raise SimulationError(f"{combination.name} has no compiled kernel")
        return _simulate_compiled(combination, params, float(l_mtc), protocol, t, rtol, max_steps)
    if backend == "python":
        return _simulate_python(combination, params, float(l_mtc), protocol, t, rtol, max_steps)
    raise ValueError(f"unknown backend {backend!r}")


def _ill_posed(comb: Combination, t: float, l: float, q: float, params: ModelParameters,
               l_mtc: float) -> IllPosedStateError:
    ce = params.ce
    fsee = comb.series.see_force(l_mtc - l, params.series)
    net = fsee - f_pee(l, ce)
    cap = ce.F_max * q * f_isom(l, ce)
    return IllPosedStateError(
        f"{comb.name}: no finite CE velocity balances the forces at t = {t:.6g} s "
        f"(l_CE = {l:.6g} m, q = {q:.4g}, F_SEE - F_PEE = {net:.5g} N vs isometric CE force "
        f"{cap:.5g} N): the model is ill-posed here (undamped series element beyond the "
        "eccentric asymptote); use a damped series element",
        time=t, l_ce=l, q=q,
    )


def _simulate_compiled(comb, params, l_mtc, protocol, t, rtol, max_steps) -> ICEResult:
    c, a, e, s = kernel_arrays(params)
    out = np.empty((len(COLUMNS), t.size))
    status, tf, lf, qf, nsteps = kernels.simulate_kernel(
        comb.activation.kernel, comb.eccentric.kernel, comb.series.kernel, c, a, e, s,
        l_mtc, protocol.t_on, protocol.t_off, protocol.t_end, t, rtol, ATOL_L, ATOL_X,
        max_steps, out,
    )
    if status == kernels.ILL_POSED:
        raise _ill_posed(comb, tf, lf, qf, params, l_mtc)
    if status == kernels.NO_EQUILIBRIUM:
        raise SimulationError(f"{comb.name}: no static equilibrium at l_MTC = {l_mtc} m")
    if status == kernels.STEP_BUDGET:
        raise SimulationError(
            f"{comb.name}: more than {max_steps} integrator steps by t = {tf:.6g} s "
            f"(l_CE = {lf:.6g} m, q = {qf:.4g}): the ICE is stiff here (undamped series "
            "element close to the eccentric asymptote)"
        )
    if status != kernels.OK:
        raise SimulationError(
            f"{comb.name}: integrator step size underflow at t = {tf:.6g} s (l_CE = {lf:.6g} m)"
        )
    return ICEResult(time=t, l_MTC=l_mtc, n_steps=int(nsteps),
                     **{name: out[i] for i, name in enumerate(COLUMNS)})


def initial_length(comb: Combination, params: ModelParameters, l_mtc: float) -> float:
    """ℓ_CE of the static equilibrium at rest (MODEL.md §6)."""
    ce = params.ce
    x0 = comb.activation.initial_state(params.activation)

    def h(l: float) -> float:
        q = comb.activation.activity(x0, l, ce, params.activation)
        return (comb.series.see_force(l_mtc - l, params.series)
                - ce.F_max * q * f_isom(l, ce) - f_pee(l, ce))

    hi = l_mtc - comb.series.slack_length(params.series)
    lo = 1e-9 * ce.l_opt
    if h(lo) <= 0:
        raise SimulationError(f"{comb.name}: no static equilibrium at l_MTC = {l_mtc} m")
    return brentq(h, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=500)


class _NoStep(Exception):
    """A failed stage so close to the accepted state that no smaller step can help."""


def _simulate_python(comb, params, l_mtc, protocol, t, rtol, max_steps) -> ICEResult:
    ce, act = params.ce, params.activation
    nx = len(comb.activation.state_names)
    y = np.concatenate([[initial_length(comb, params, l_mtc)],
                        np.asarray(comb.activation.initial_state(act), float)])
    ys = np.empty((t.size, 1 + nx))
    ys[t <= 0.0] = y
    failure: list[tuple[float, np.ndarray]] = []
    accepted = [0.0]

    def rhs(time, yy, sigma):
        q = comb.activation.activity(yy[1:], yy[0], ce, act)
        try:
            v = solve_velocity(yy[0], q, l_mtc, comb, params).v
        except NoEquilibrium:
            # NaN makes the solver reject this trial stage and retry with a smaller step, as
            # the compiled kernel does; only an accepted state without equilibrium is ill-posed:
            # that is a failed stage less than 1e-12 s after the last accepted time.
            failure.append((time, yy.copy()))
            if time - accepted[0] < 1e-12:
                raise _NoStep from None
            return np.full(yy.size, np.nan)
        return np.concatenate([[v], comb.activation.derivative(yy[1:], sigma, yy[0], ce, act)])

    bounds = [0.0, protocol.t_on, protocol.t_off, protocol.t_end]
    atol = np.array([ATOL_L] + [ATOL_X] * nx)
    nsteps = 0
    for seg in range(3):
        t0, t1 = bounds[seg], bounds[seg + 1]
        if t1 <= t0:
            continue
        sigma = 1.0 if seg == 1 else 0.0
        # The solver is stepped by hand, as in the kernel: a step below 1e-12 s after a failed
        # stage means the accepted state itself has no equilibrium, and a step budget bounds
        # stiff cases.
        accepted[0] = t0
        try:
            solver = RK45(lambda tt, yy: rhs(tt, yy, sigma), t0, y, t1, rtol=rtol, atol=atol,
                          first_step=min(1e-5, t1 - t0))
        except _NoStep:
            raise _ill_posed(comb, t0, y[0], comb.activation.activity(y[1:], y[0], ce, act),
                             params, l_mtc) from None
        j0 = np.searchsorted(t, t0, side="right")
        while solver.status == "running":
            failure.clear()
            t_prev = accepted[0] = solver.t
            try:
                message = solver.step()
            except _NoStep:
                message = "no equilibrium at the accepted state"
                solver.status = "failed"
            if solver.status == "failed":
                if failure:
                    yf = solver.y
                    raise _ill_posed(comb, float(solver.t), yf[0],
                                     comb.activation.activity(yf[1:], yf[0], ce, act),
                                     params, l_mtc)
                raise SimulationError(
                    f"{comb.name}: integrator failed at t = {solver.t:.6g} s: {message}")
            if solver.t == t_prev:
                continue
            nsteps += 1
            if nsteps > max_steps:
                raise SimulationError(
                    f"{comb.name}: more than {max_steps} integrator steps by t = {solver.t:.6g}"
                    " s: the ICE is stiff here (undamped series element close to the "
                    "eccentric asymptote)")
            j1 = np.searchsorted(t, solver.t, side="right")
            if j1 > j0:
                ys[j0:j1] = solver.dense_output()(t[j0:j1]).T
                j0 = j1
        y = solver.y
    cols = {c: np.empty(t.size) for c in COLUMNS}
    for i in range(t.size):
        l, x = ys[i, 0], ys[i, 1:]
        q = comb.activation.activity(x, l, ce, act)
        try:
            f = solve_velocity(l, q, l_mtc, comb, params)
        except NoEquilibrium:
            raise _ill_posed(comb, float(t[i]), l, q, params, l_mtc) from None
        cols["F_MTC"][i] = f.F_MTC
        cols["l_CE"][i] = l
        cols["v_CE"][i] = f.v
        cols["q"][i] = q
        cols["F_CE"][i] = f.F_CE
        cols["F_PEE"][i] = f.F_PEE
        cols["F_SEE"][i] = f.F_SEE
        cols["F_SDE"][i] = f.F_SDE
        cols["state"][i] = x[0]
    return ICEResult(time=t, l_MTC=l_mtc, n_steps=nsteps, **cols)
