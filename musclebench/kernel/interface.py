"""The four functions by which a combination enters the integrator.

Template source of every combination kernel (see :mod:`musclebench.kernel.compose`): compiled
per combination with the fixed signatures of :mod:`musclebench.kernel.integrator` and passed to
the integrator as first-class functions. They take raw pointers (``carray`` views them as
arrays): the state y, the parameter vector p (unpacked into the named tuples the laws read by
``unpack`` from the glue), and ``res``, which receives (v_CE, offending value). Each returns a
status of :mod:`musclebench.kernel.status`. Values read from the arrays are passed on as
``float(...)`` (and ``unpack`` and ``get_state`` of the glue do the same): a no-op compiled, and
uncompiled it gives the laws Python floats rather than numpy's, so that they compute as
compiled (``x / 0.0`` raises ZeroDivisionError instead of warning and returning inf).

No ``try``/``except`` here: numba's exception handling does not catch every exception of an
inlined law (not one raised before a branch of its caller), so the compiled functions rely on
what a C callback does with an exception instead: it returns 0, which is
:data:`~musclebench.kernel.status.LAW_RAISED` (``activity``: 0.0, an activity no valid state
has), and :mod:`musclebench.kernel.guard` recovers the exception. Uncompiled, it reaches the
caller directly.
"""
import math


def _state_forces(y, lmtc, ce, pa, pe, ps, guess, res):
    """Activity, CE velocity and element forces at state y (the part ``rhs`` and ``outputs``
    share). Writes (v_CE, offending value) to ``res``; returns (status, activation state, q,
    v_CE, F_CE, F_PEE, F_SEE, F_SDE)."""
    l = float(y[0])
    x = get_state(y)
    if not l > 0.0:
        res[1] = l
        return ILL_POSED, x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    q = act_activity(x, l, ce, pa)
    if not (q > 0.0 and q < math.inf):
        res[1] = q
        return BAD_ACTIVITY, x, q, 0.0, 0.0, 0.0, 0.0, 0.0
    v, fce, fpee, fsee, fsde, st, bad = ce_velocity(l, q, lmtc, ce, pe, ps, float(guess))
    res[0] = v
    res[1] = bad
    return st, x, q, v, fce, fpee, fsee, fsde


def rhs(y_ptr, sigma, lmtc, p_ptr, guess, dy_ptr, res_ptr):
    """dy/dt at y. ILL_POSED for a state without force equilibrium (a trial stage there is
    rejected), BAD_* for a law's invalid value."""
    y = carray(y_ptr, N_STATE + 1)
    dy = carray(dy_ptr, N_STATE + 1)
    res = carray(res_ptr, 2)
    ce, pa, pe, ps = unpack(carray(p_ptr, N_PARAMETERS))
    st, x, q, v, fce, fpee, fsee, fsde = _state_forces(y, lmtc, ce, pa, pe, ps, guess, res)
    if st != OK:
        return st
    dy[0] = v
    put_state(act_derivative(x, sigma, float(y[0]), ce, pa), dy)
    for i in range(1, N_STATE + 1):
        if not (dy[i] > -math.inf and dy[i] < math.inf):
            res[1] = dy[i]
            return BAD_DERIVATIVE
    return OK


def outputs(y_ptr, lmtc, p_ptr, guess, col_ptr, res_ptr):
    """Every output at state y into ``col``: F_MTC, l_CE, v_CE, q, F_CE, F_PEE, F_SEE, F_SDE,
    then the activation states."""
    y = carray(y_ptr, N_STATE + 1)
    col = carray(col_ptr, 8 + N_STATE)
    res = carray(res_ptr, 2)
    ce, pa, pe, ps = unpack(carray(p_ptr, N_PARAMETERS))
    st, x, q, v, fce, fpee, fsee, fsde = _state_forces(y, lmtc, ce, pa, pe, ps, guess, res)
    if st != OK:
        return st
    col[0] = fsee + fsde
    col[1] = y[0]
    col[2] = v
    col[3] = q
    col[4] = fce
    col[5] = fpee
    col[6] = fsee
    col[7] = fsde
    for i in range(1, N_STATE + 1):
        col[7 + i] = y[i]
    return OK


def initial(lmtc, p_ptr, y_ptr, res_ptr):
    """The state at rest into y: the activation's initial state and ℓ_CE of the static
    equilibrium, once the role contracts hold at these parameter values."""
    y = carray(y_ptr, N_STATE + 1)
    res = carray(res_ptr, 2)
    ce, pa, pe, ps = unpack(carray(p_ptr, N_PARAMETERS))
    x0 = act_initial_state(pa)
    put_state(x0, y)
    for i in range(1, N_STATE + 1):
        if not (y[i] > -math.inf and y[i] < math.inf):
            res[1] = y[i]
            return BAD_INITIAL
    # the role contracts at these parameter values (docs/plugins.md, "What musclebench checks")
    st, bad = plugin_contract(ce, pa, pe, ps)
    if st != OK:
        res[1] = bad
        return st
    # the laws the static equilibrium rests on, checked where the SEE is stretched most
    lo = 1e-9 * ce.l_opt
    fsee = see_force(lmtc - lo, ps)
    if not (fsee >= 0.0 and fsee < math.inf):
        res[1] = fsee
        return BAD_SEE
    q0 = act_activity(x0, lo, ce, pa)
    if not (q0 > 0.0 and q0 < math.inf):
        res[1] = q0
        return BAD_ACTIVITY
    l0 = initial_length(lmtc, x0, ce, pa, ps)
    if l0 < 0.0:
        return NO_EQUILIBRIUM
    y[0] = l0
    return OK


def activity(y_ptr, p_ptr):
    """Activity q at state y."""
    y = carray(y_ptr, N_STATE + 1)
    ce, pa, pe, ps = unpack(carray(p_ptr, N_PARAMETERS))
    return act_activity(get_state(y), float(y[0]), ce, pa)
