"""The isometric contraction experiment (ICE): protocol, simulator and its result.

``simulate_ice`` integrates a combination from its static equilibrium at t = 0 through a full
stimulation (σ = 1 on [t_on, t_off)), piecewise so that no step crosses a switching time, and
returns every output at the requested sample times. Every combination — built-in or
third-party sub-models — runs in its composed kernel (:mod:`musclebench.kernel`): compiled by
default, or the same source uncompiled with ``backend="python"``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from .errors import IllPosedStateError, LawRaisedError, ProtocolError, SimulationError
from .kernel import contract, guard
from .kernel import status as st
from .kernel.compose import kernel_for
from .kernel.laws import laws_of
from .model.roles import ROLES
from .model.combination import Combination, ModelParameters
from .protocol import Protocol

#: Default integration tolerances (chosen with benchmarks/bench_simulate.py: ``max |ΔF|`` ≪ 1e-4 N).
RTOL = 2e-8
ATOL_L = 1e-10
ATOL_X = 1e-9
#: Step budget of one ICE (accepted steps of both methods). Damped built-ins need 100-300
#: steps; near the eccentric asymptote of an undamped model the stiff method takes over
#: (docs/model.md §5), so the same budget serves every combination and every caller.
MAX_STEPS = 5_000

#: Output rows of the kernel, in order; activation states beyond the first follow as
#: ``state2``, ``state3``, ...
COLUMNS = ("F_MTC", "l_CE", "v_CE", "q", "F_CE", "F_PEE", "F_SEE", "F_SDE", "state")


@dataclass(frozen=True)
class ICEResult:
    """Outputs of one simulated ICE, each an array over ``time``.

    Forces in N, lengths in m, velocities in m/s (v < 0 shortening), ``q`` dimensionless.
    ``n_steps`` counts the accepted integrator steps, ``n_stiff_steps`` those taken by the
    stiff method.

    Attributes
    ----------
    state
        The first activation state (γ for Hatze, q for Zajac), shape ``(n_times,)``.
    states
        Every activation state, shape ``(len(state_names), n_times)``: row ``i`` is the state
        named ``state_names[i]`` of the combination's activation model (so ``states[0]`` is
        ``state``). Set by :func:`simulate_ice`; ``None`` only for a result built by hand.
        :meth:`columns` names the rows beyond the first ``state2``, ``state3``, ...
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
    n_stiff_steps: int = 0
    states: Optional[np.ndarray] = None

    def columns(self) -> dict[str, np.ndarray]:
        """Every output by column name: ``time``, then :data:`COLUMNS`, then ``state2``, ...
        for the activation states beyond the first."""
        cols = {"time": self.time, **{c: getattr(self, c) for c in COLUMNS}}
        if self.states is not None:
            for i in range(1, self.states.shape[0]):
                cols[f"state{i + 1}"] = self.states[i]
        return cols


def _check_times(times: np.ndarray, protocol: Protocol) -> np.ndarray:
    times = np.array(times, dtype=float)  # a writable copy: the kernel's signature needs one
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
        ``"auto"`` or ``"compiled"`` (the compiled kernel; a law numba cannot compile falls
        back to the uncompiled path with a warning), or ``"python"`` (the same kernel source,
        uncompiled: for debugging and as a cross-check).
    max_steps
        Step budget of the integrator; exceeding it raises :class:`SimulationError`.

    Raises
    ------
    IllPosedStateError
        No finite CE velocity balances the forces (undamped beyond the eccentric asymptote).
    LawRaisedError
        A law raised an exception (compiled or not: the message names the sub-model, its law
        and the exception, as the uncompiled path reports it).
    SimulationError
        Any other failure, including a law that returned NaN, an infinite or a negative force
        (the message names the sub-model, its law and the value).
    ProtocolError
        Impossible protocol or sample times.
    """
    if not (isinstance(l_mtc, (int, float, np.floating)) and math.isfinite(l_mtc) and l_mtc > 0):
        raise ProtocolError(f"l_MTC = {l_mtc!r} must be a positive length in metres")
    if backend not in ("auto", "compiled", "python"):
        raise ValueError(f"unknown backend {backend!r}")
    t = _check_times(protocol.times(dt) if times is None else times, protocol)
    kernel = kernel_for(combination, compiled=backend != "python")
    p = np.array(params.vector)  # writable: the kernel's signature is for writable arrays
    slack = float(call_law(combination, kernel, "see_slack_length", params.series))
    if l_mtc <= slack:
        raise ProtocolError(
            f"l_MTC = {l_mtc} m is not longer than the SEE slack length {slack} m: "
            "no isometric equilibrium"
        )
    out = np.empty((len(COLUMNS) - 1 + kernel.n_state, t.size))
    info = np.zeros(st.INFO_SIZE)
    status = run_kernel(kernel, combination, p, float(l_mtc), protocol, t, rtol,
                        int(max_steps), out, info)
    if status != st.OK:
        raise status_error(combination, kernel, status, info, float(l_mtc), max_steps, p)
    rows = {name: out[i] for i, name in enumerate(COLUMNS)}
    return ICEResult(time=t, l_MTC=float(l_mtc), n_steps=int(info[st.INFO_STEPS]),
                     n_stiff_steps=int(info[st.INFO_STIFF_STEPS]),
                     states=out[len(COLUMNS) - 1:], **rows)


def run_kernel(kernel, combination: Combination, p: np.ndarray, l_mtc: float,
               protocol: Protocol, times: np.ndarray, rtol: float, max_steps: int,
               out: np.ndarray, info: np.ndarray, dirs: Optional[np.ndarray] = None,
               dF: Optional[np.ndarray] = None) -> int:
    """One call into a composed kernel; its status (:mod:`musclebench.kernel.status`). With
    ``dirs``, ``dF``: also the derivatives of F_MTC along them (see
    :meth:`musclebench.kernel.compose.CombinationKernel.simulate`).

    Raises
    ------
    LawRaisedError
        Law code raised. Uncompiled, the exception reaches us directly; compiled, numba cannot
        propagate it (the callback returns LAW_RAISED and :mod:`~musclebench.kernel.guard`
        records it), so the same ICE is run again uncompiled, and its outcome (this exception
        with Python's message, or the status error the uncompiled laws give) is what is
        reported: both backends give the same message. A stop signal (Ctrl-C) is re-raised.
    """
    seen = guard.signals_seen()
    if kernel.python:
        try:
            return int(kernel.simulate(p, l_mtc, protocol.t_on, protocol.t_off, protocol.t_end,
                                       times, rtol, ATOL_L, ATOL_X, max_steps, out, info, dirs,
                                       dF))
        except BaseException as exc:  # noqa: BLE001 - law code (SystemExit included)
            if guard.is_stop(exc, seen):
                raise
            raise law_raised_error(combination, kernel, exc) from None
    escaped = guard.enter()
    try:
        status = int(kernel.simulate(p, l_mtc, protocol.t_on, protocol.t_off, protocol.t_end,
                                     times, rtol, ATOL_L, ATOL_X, max_steps, out, info, dirs,
                                     dF))
    except Exception as exc:  # noqa: BLE001 - compiled core or template code raised
        escaped.append(exc)
        status = st.LAW_RAISED
    finally:
        guard.leave()
    if status == st.LAW_RAISED or escaped:
        raise _raised_compiled(combination, p, l_mtc, protocol, times, rtol, max_steps, out,
                               info, escaped)
    return status


def _raised_compiled(combination, p, l_mtc, protocol, times, rtol, max_steps, out, info,
                     escaped) -> SimulationError:
    """The error of an ICE whose compiled kernel reported an exception: the outcome of the
    same ICE uncompiled (rerun once for each such failure; a fit stops at the first)."""
    py = kernel_for(combination, compiled=False)
    rinfo = np.zeros_like(info)
    try:
        status = run_kernel(py, combination, p, l_mtc, protocol, times, rtol, max_steps,
                            np.empty_like(out), rinfo)
    except SimulationError as exc:
        return exc
    if status != st.OK:
        info[:] = rinfo
        return status_error(combination, py, status, rinfo, l_mtc, max_steps, p)
    what = (f"{type(escaped[0]).__name__}: {escaped[0]}" if escaped else "an exception")
    return LawRaisedError(
        f"{combination.name}: sub-model law code raised {what} in the compiled kernel, which "
        f"the uncompiled laws do not raise at the same parameter values and l_MTC = {l_mtc} m "
        "(numba's arithmetic differs from Python's there); run it with backend='python' to "
        "debug")


def law_raised_error(comb: Combination, kernel, exc: BaseException) -> LawRaisedError:
    """The error for an exception ``exc`` raised by law code (uncompiled), naming the
    sub-model and the law it came from (the innermost law in its traceback)."""
    what = type(exc).__name__ + (f": {exc}" if str(exc) else "")
    if isinstance(exc, SystemExit):
        what = f"SystemExit (sys.exit({exc.code!r}))"
    codes = {id(getattr(f, "__code__", None)): k for k, f in kernel.laws.items()}
    law = None
    tb = exc.__traceback__
    while tb is not None:
        law = codes.get(id(tb.tb_frame.f_code), law)
        tb = tb.tb_next
    msg = f"{comb.name}: sub-model law code raised {what}"
    if law is not None:
        f = kernel.laws[law]
        role = _ROLE_OF_LAW.get(law, "core")
        if role in ROLES:
            msg += (f" in {role} sub-model {comb.submodel(role).name!r}: its law "
                    f"{f.__qualname__} (module {f.__module__})")
        else:
            msg += f" in the core law {f.__module__}.{f.__qualname__}"
    return LawRaisedError(msg)


def call_law(comb: Combination, kernel, law: str, *args):
    """A law of ``kernel`` called directly in Python; its exceptions as for
    :func:`run_kernel`."""
    seen = guard.signals_seen()
    try:
        return kernel.laws[law](*args)
    except BaseException as exc:  # noqa: BLE001 - law code (SystemExit included)
        if guard.is_stop(exc, seen):
            raise
        raise law_raised_error(comb, kernel, exc) from None


#: status → (kernel law name, what the value it returned is, what it is when finite and invalid)
_BAD_LAW = {
    st.BAD_ACTIVITY: ("act_activity", "activity q", "not positive"),
    st.BAD_DERIVATIVE: ("act_derivative", "state derivative", None),
    st.BAD_INITIAL: ("act_initial_state", "initial state", None),
    st.BAD_SEE: ("see_force", "SEE force [N]", "negative"),
    st.BAD_SDE: ("ser_sde_force", "SDE force [N]", None),
    st.BAD_DAMPING: ("ser_damping", "damping d_max [N s/m]", "negative"),
}


def status_error(comb: Combination, kernel, status: int, info: np.ndarray, l_mtc: float,
                 max_steps: int, p: Optional[np.ndarray] = None) -> SimulationError:
    """The typed error for a kernel status, naming where it happened and which law failed.

    ``p``, the parameter vector of the ICE, lets the message of a broken role contract name the
    state and the values (:func:`musclebench.kernel.contract.diagnose`).
    """
    t, l, q, value = (float(info[st.INFO_T]), float(info[st.INFO_L]), float(info[st.INFO_Q]),
                      float(info[st.INFO_VALUE]))
    where = f"at t = {t:.6g} s (l_CE = {l:.6g} m, q = {q:.4g})"
    if status == st.ILL_POSED:
        return IllPosedStateError(
            f"{comb.name}: no finite CE velocity balances the forces {where}, l_MTC = "
            f"{l_mtc} m: the model is ill-posed here (an undamped series element beyond the "
            "eccentric asymptote, or a law without a force equilibrium)", time=t, l_ce=l, q=q)
    if status in (st.NO_EQUILIBRIUM, st.STEP_BUDGET, st.STEP_FAILURE):
        if status == st.NO_EQUILIBRIUM:
            msg = f"{comb.name}: no static equilibrium at l_MTC = {l_mtc} m"
        elif status == st.STEP_BUDGET:
            msg = (f"{comb.name}: more than {max_steps} integrator steps by t = {t:.6g} s "
                   f"(l_CE = {l:.6g} m, q = {q:.4g}) at l_MTC = {l_mtc} m")
            if info[st.INFO_STIFF_STEPS] > 0.5 * max_steps:
                msg += (f"; {int(info[st.INFO_STIFF_STEPS])} of them by the implicit method, "
                        "as when an undamped model is pinned at its eccentric asymptote closer "
                        "than double precision resolves (docs/model.md, section 5)")
        else:
            msg = f"{comb.name}: integrator step size underflow {where} at l_MTC = {l_mtc} m"
        err = SimulationError(msg)
        err.infeasible = True
        return err
    if status == st.BAD_ECCENTRIC:
        if laws_of(comb.eccentric)["hyperbola"] is not None:
            if math.isfinite(value):  # finite constants whose hyperbola gives a negative force
                return SimulationError(_bad_law(
                    comb, kernel, "eccentric", "ecc_hyperbola", None, value, where,
                    text=f"returned hyperbola constants that give a negative eccentric CE force "
                         f"F_CE/F_max = {value:.6g}"))
            return SimulationError(_bad_law(comb, kernel, "eccentric", "ecc_hyperbola",
                                            "constant of its eccentric hyperbola (A_rel_e or "
                                            "B_rel_e)", value, where))
        return SimulationError(_bad_law(comb, kernel, "eccentric", "ecc_force",
                                        "eccentric CE force F_CE/F_max", value, where,
                                        invalid="negative"))
    if status in contract.CONTRACT_ROLES or status == st.NOT_BALANCED:
        return SimulationError(_contract_message(comb, kernel, status, value, t, l, q, where, p))
    if status == st.BAD_CORE:
        return SimulationError(
            f"{comb.name}: a core element law (F_isom, F_PEE or the Hill constants) returned "
            f"{value!r} {where}: check the ce.* parameters")
    if status in _BAD_LAW:
        law, what, invalid = _BAD_LAW[status]
        return SimulationError(_bad_law(comb, kernel, _ROLE_OF[law], law, what, value, where,
                                        invalid=invalid))
    return SimulationError(f"{comb.name}: kernel status {status} {where}")


_ROLE_OF = {"act_activity": "activation", "act_derivative": "activation",
            "act_initial_state": "activation", "see_force": "series",
            "ser_sde_force": "series", "ser_damping": "series"}
#: kernel law name → role (the core laws have none)
_ROLE_OF_LAW = {**_ROLE_OF, "ecc_force": "eccentric", "ecc_hyperbola": "eccentric",
                "see_slack_length": "series"}


def _bad_law(comb, kernel, role, law, what, value, where, invalid=None, text=None) -> str:
    """"<role> sub-model <name>: its law <Class.law> returned <value> as the <what>[, which is
    <invalid>] <where> (module ...)": NaN, an infinite value, or a finite one that is
    ``invalid`` (negative, not positive); ``text`` replaces everything after the law's name."""
    f = kernel.laws[law]
    sub = comb.submodel(role)
    if text is None:
        if value != value:
            text = f"returned NaN as the {what}"
        elif math.isinf(value):
            text = f"returned an infinite value ({value}) as the {what}"
        else:
            text = f"returned {value:.6g} as the {what}"
            if invalid:
                text += f", which is {invalid},"
    return (f"{role} sub-model {sub.name!r}: its law {f.__qualname__} {text} {where} (module "
            f"{f.__module__})")


def _contract_message(comb, kernel, status, value, t, l, q, where, p) -> str:
    """A broken role contract: where an ICE found it (no root of the force balance), or in the
    check at its start (diagnosed uncompiled)."""
    if status == st.NOT_BALANCED:  # found during the ICE, at its state
        return contract.unbalanced(comb, p, l, q, value, where)
    role = contract.CONTRACT_ROLES[status]
    found = contract.diagnose(comb, p, status)
    if found is not None:
        return found
    return (f"{role} sub-model {comb.submodel(role).name!r}: its laws break the role contract "
            f"(kernel status {status}, value {value:.6g}) at the parameter values of this ICE "
            "(docs/plugins.md, 'The three role contracts')")


def initial_length(comb: Combination, params: ModelParameters, l_mtc: float) -> float:
    """ℓ_CE of the static equilibrium at rest (docs/model.md §6), by the kernel's own static
    equilibrium run uncompiled (quick: no compilation needed).

    Raises
    ------
    SimulationError
        If there is none, or a law returns an invalid value there (:class:`LawRaisedError`
        if it raises).
    """
    kernel = kernel_for(comb, compiled=False)
    p = np.array(params.vector)
    y = np.empty(1 + kernel.n_state)
    res = np.zeros(2)
    seen = guard.signals_seen()
    try:
        status = kernel.initial(float(l_mtc), p, y, res)
    except BaseException as exc:  # noqa: BLE001 - law code (SystemExit included)
        if guard.is_stop(exc, seen):
            raise
        raise law_raised_error(comb, kernel, exc) from None
    if status != st.OK:
        info = np.zeros(st.INFO_SIZE)
        info[st.INFO_VALUE] = res[1]
        info[st.INFO_Q] = math.nan
        raise status_error(comb, kernel, status, info, float(l_mtc), MAX_STEPS, p)
    return float(y[0])
