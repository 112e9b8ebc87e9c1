"""The ICE right-hand side of every combination: CE velocity from the force equilibrium, the
static equilibrium at rest, and the outputs (docs/model.md §5–6).

Compiled once for all combinations (numba, cached on disk). A combination enters through its
address table ``T`` (the compiled laws of its three sub-models, :mod:`musclebench.kernel.abi`)
and its layout vector ``L``; the core laws (:mod:`musclebench.model.elements`) are compiled into
this module. Nothing here names a sub-model. The same source runs uncompiled
(:func:`python_module`), with ``T`` a list of the laws' Python wrappers.

g(v) = F_SEE + F_SDE(v) − F_CE(v) − F_PEE is strictly decreasing in v, so its root is unique and
lies on the eccentric side iff g(0) > 0. With a hyperbolic branch and linear (``damping``) SDE
the root has a closed form (Haeufle et al. 2014); otherwise a bracketed secant iteration finds
it. Without damping the root may not exist (the eccentric asymptote): that is reported, never
clamped.

Every function returns a status of :mod:`musclebench.kernel.status`; ``res`` receives (v_CE,
offending value) and ``scr`` is scratch space for the laws' outputs (at least max(4, n_state)).
Arrays are passed as data pointers (``T``, ``L``, ``y``, ``p``, ``dy``, ``res``, ``scr``):
array arguments cost reference counting at every call, which took about three quarters of the
time of a right-hand side.
"""
import math
from collections import namedtuple

from ..model import elements
from .abi import (
    CE_FIELDS, L_HAS_DAMP, L_HAS_HYP, L_LAW_TMP, L_NPAR, L_NSTATE, L_OFF_A, L_OFF_E, L_OFF_S, LAW_ABI, SLOTS,
    TANGENT_ABI,
)
from .laws import jittable
from .status import (
    BAD_ACTIVITY, BAD_CORE, BAD_DAMPING, BAD_DERIVATIVE, BAD_ECCENTRIC, BAD_INITIAL, BAD_SDE,
    BAD_SEE, BAD_TANGENT, ECC_DECREASING, ECC_DISCONTINUOUS, ILL_POSED, LAW_RAISED,
    NO_EQUILIBRIUM, NOT_AT_REST, NOT_BALANCED, OK, SDE_DECREASING, SEE_DECREASING,
)
from .jit import address_caller, array_ptr, njit, offset  # compiled (compose._python_modules)

# Velocities beyond this many optimal lengths per second count as "no finite root".
V_LIMIT = 1.0e6
#: a root solve that settles with a residual above this share of F_SEE + F_PEE + F_max found a
#: jump of g across zero, not a root
BALANCE_RTOL = 1e-6

# -- the plugin contract (docs/plugins.md, "What musclebench checks") --------------------------
#: activities and CE lengths (× ℓ_opt) of the states the role contracts are checked at
CONTRACT_Q = (0.001, 0.01, 0.1, 0.5, 1.0)
CONTRACT_L = (0.7, 0.85, 1.0, 1.1, 1.2)
#: lengthening speeds of the eccentric check, × ℓ_opt B_rel; the first stands for v → 0⁺
CONTRACT_V = (1e-12, 1e-3, 1e-2, 0.1, 0.3, 1.0, 3.0, 10.0)
#: SEE lengths of the SEE check, × its slack length
CONTRACT_SEE = (0.5, 1.0, 1.001, 1.01, 1.03, 1.1, 1.2, 1.5, 2.0)
#: SEE elongation rates of the SDE check, × ℓ_opt B_rel0
CONTRACT_DV = (-1.0, -0.1, -0.01, 0.0, 0.01, 0.1, 1.0)
#: continuity at v = 0: abs(F(0⁺)/F_max − q F_isom) <= RTOL q F_isom + ATOL (q F_isom + A_rel)
CONTINUITY_RTOL = 1e-6
CONTINUITY_ATOL = 1e-9
#: a force lower than an earlier one by more than this share of it is a decrease (round-off
#: at an asymptote is not)
MONOTONE_RTOL = 1e-9
#: SEE force [× F_max] that counts as zero at and below the slack length
SLACK_FORCE = 1e-9
#: d(state)/dt at rest allowed, × the largest abs(d(state)/dt) with σ = 1 at the same state
REST_RTOL = 1e-9
#: grid states with q F_isom below this are skipped (a branch scaled by q F_isom degenerates)
CONTRACT_MIN_QF = 1e-4

CE = namedtuple("CE", CE_FIELDS)
if CE_FIELDS != ("F_max", "l_opt", "dW_des", "nu_des", "dW_asc", "nu_asc", "A_rel0", "B_rel0",
                 "L_PEE0", "nu_PEE", "F_PEE"):
    raise RuntimeError("musclebench.kernel.template.core_record must list the CE fields")

_inline = njit(inline="always")
f_isom = jittable(elements.f_isom, _inline)
f_pee = jittable(elements.f_pee, _inline)
hill_constants = jittable(elements.hill_constants, _inline)

_INITIAL = SLOTS["act_initial_state"]
_DERIVATIVE = SLOTS["act_derivative"]
_ACTIVITY = SLOTS["act_activity"]
_FORCE = SLOTS["ecc_force"]
_HYPERBOLA = SLOTS["ecc_hyperbola"]
_SEE = SLOTS["see_force"]
_SLACK = SLOTS["see_slack_length"]
_DAMPING = SLOTS["ser_damping"]
_SDE = SLOTS["ser_sde_force"]
call_initial = address_caller(LAW_ABI["act_initial_state"][2])
call_derivative = address_caller(LAW_ABI["act_derivative"][2])
call_activity = address_caller(LAW_ABI["act_activity"][2])
call_force = address_caller(LAW_ABI["ecc_force"][2])
call_hyperbola = address_caller(LAW_ABI["ecc_hyperbola"][2])
call_see = address_caller(LAW_ABI["see_force"][2])
call_slack = address_caller(LAW_ABI["see_slack_length"][2])
call_damping = address_caller(LAW_ABI["ser_damping"][2])
call_sde = address_caller(LAW_ABI["ser_sde_force"][2])


@_inline
def core_record(p):
    """The core parameters (CE and PEE) of the parameter vector as the record the core laws
    read (as Python floats uncompiled, so that the laws compute as compiled: ``x / 0.0``
    raises rather than warning and returning inf as numpy's floats do; compiled a no-op)."""
    return CE(float(p[0]), float(p[1]), float(p[2]), float(p[3]), float(p[4]),
              float(p[5]), float(p[6]), float(p[7]), float(p[8]), float(p[9]),
              float(p[10]))


@_inline
def pointers(L, p, scr):
    """Pointers to the core, activation, eccentric and series parameters and to ``scr``."""
    return (p, offset(p, L[L_OFF_A]), offset(p, L[L_OFF_E]), offset(p, L[L_OFF_S]), scr)


@_inline
def hyperbola_root(A, B, sign, qf, fsee, fpee, fmax, lopt, dmax, R):
    """CE velocity on the Hill hyperbola (A, B) balancing SEE + linear SDE (docs/model.md §5);
    ``sign`` −1 concentric, +1 eccentric. Returns (v, ok)."""
    if dmax == 0.0:
        denom = (fsee - fpee) / fmax + A
        # concentric (A > 0) needs denom > 0; eccentric (A = -F_e q F_isom) needs denom < 0
        if sign * denom >= 0.0:
            return 0.0, False
        return lopt * B * (1.0 - (qf + A) / denom), True
    fp = fpee / fmax
    d0 = lopt * B * dmax * (R + (1.0 - R) * (qf + fp))
    c2 = dmax * (R - (A - fp) * (1.0 - R))
    c1 = -d0 - fsee + fpee - fmax * A
    c0 = lopt * B * (fsee - fpee - fmax * qf)
    disc = c1 * c1 - 4.0 * c2 * c0
    if disc < 0.0:
        return 0.0, False
    sq = math.sqrt(disc)
    if sign * c1 > 0.0:  # avoid cancellation: use the product of the roots
        den = -c1 - sign * sq
        if den == 0.0:
            return 0.0, False
        return 2.0 * c0 / den, True
    if c2 == 0.0:
        return 0.0, False
    return (-c1 + sign * sq) / (2.0 * c2), True


@_inline
def hyperbola_force(v, qf, A, B, fmax, lopt):
    """F_CE [N] at velocity v on the Hill hyperbola (A, B) through (0, q F_isom)."""
    return fmax * ((qf + A) / (1.0 - v / (lopt * B)) - A)


@_inline
def ce_force_at(T, L, v, q, fi, A, B, ce, cp, pp):
    """F_CE [N] at velocity v: the core concentric hyperbola for v <= 0, the eccentric branch
    (its law, or its declared hyperbola) for v > 0. Returns (force, status, value the law
    returned)."""
    qf = q * fi
    if v <= 0.0:
        return hyperbola_force(v, qf, A, B, ce.F_max, ce.l_opt), OK, 0.0
    o = pp[4]
    if L[L_HAS_HYP]:
        if call_hyperbola(T[_HYPERBOLA], q, fi, A, B, cp, pp[2], o) != OK:
            return 0.0, LAW_RAISED, 0.0
        Ae = o[0]
        Be = o[1]
        if not (Ae > -math.inf and Ae < math.inf and Be > -math.inf and Be < math.inf):
            return 0.0, BAD_ECCENTRIC, Ae if not (Ae > -math.inf and Ae < math.inf) else Be
        f = hyperbola_force(v, qf, Ae, Be, ce.F_max, ce.l_opt)
        if not (f >= 0.0 and f < math.inf):
            return f, BAD_ECCENTRIC, f / ce.F_max
        return f, OK, 0.0
    if call_force(T[_FORCE], v, q, fi, A, B, cp, pp[2], o) != OK:
        return 0.0, LAW_RAISED, 0.0
    rel = o[0]
    f = ce.F_max * rel
    if not (f >= 0.0 and f < math.inf):
        return f, BAD_ECCENTRIC, rel
    return f, OK, 0.0


@_inline
def sde_at(T, L, dv, fcp, dmax, R, ce, cp, pp):
    """F_SDE [N] at SEE elongation rate dv and F_CE + F_PEE = fcp. Returns (force, status)."""
    if L[L_HAS_DAMP]:
        return dmax * ((1.0 - R) * fcp / ce.F_max + R) * dv, OK
    o = pp[4]
    if call_sde(T[_SDE], dv, fcp, cp, pp[3], o) != OK:
        return 0.0, LAW_RAISED
    f = o[0]
    if not (f > -math.inf and f < math.inf):
        return f, BAD_SDE
    return f, OK


@_inline
def _h(T, L, u, d, q, fi, A, B, fsee, fpee, dmax, R, ce, cp, pp):
    """d·g(d·u): positive at u = 0 and decreasing in u >= 0 on the side d of the root.
    Returns (value, F_CE, F_SDE, status, offending value)."""
    v = d * u
    fce, st, bad = ce_force_at(T, L, v, q, fi, A, B, ce, cp, pp)
    if st != OK:
        return 0.0, fce, 0.0, st, bad
    fsde, st = sde_at(T, L, -v, fce + fpee, dmax, R, ce, cp, pp)
    if st != OK:
        return 0.0, fce, fsde, st, fsde
    return d * (fsee + fsde - fce - fpee), fce, fsde, OK, 0.0


@njit(cache=True)
def root_on_side(T, L, d, h0, guess, scale, q, fi, A, B, fsee, fpee, dmax, R, ce, cp, pp):
    """Root of g on the side d (+1 lengthening, −1 shortening), given d·g(0) = h0 > 0.

    Safeguarded secant iteration in u = d·v >= 0: the bracket [lo, hi] with h(lo) > 0 > h(hi)
    is kept, expanded geometrically while hi is unknown, and any step leaving it bisects.
    ``guess`` (a nearby velocity, e.g. the previous stage's) starts a finite-difference Newton
    step. Returns (v, F_CE, F_SDE, status, offending value)."""
    tol = 1e-11 * (fsee + fpee + ce.F_max)
    u_max = V_LIMIT * scale
    lo = 0.0
    hi = math.inf
    u = d * guess
    if u > 0.0:
        # a Newton step from the guess with a finite-difference slope
        hu, fce, fsde, st, bad = _h(T, L, u, d, q, fi, A, B, fsee, fpee, dmax, R, ce, cp, pp)
        if st != OK:
            return d * u, fce, fsde, st, bad
        if abs(hu) <= tol:
            return d * u, fce, fsde, OK, 0.0
        if hu > 0.0:
            lo = u
        else:
            hi = u
        du = 1e-7 * u
        h2, fce2, fsde2, st, bad = _h(T, L, u + du, d, q, fi, A, B, fsee, fpee, dmax, R, ce,
                                      cp, pp)
        if st != OK:
            return d * (u + du), fce2, fsde2, st, bad
        if h2 > 0.0:
            lo = u + du
        elif u + du < hi:
            hi = u + du
        un = u - hu * du / (h2 - hu) if h2 != hu else math.nan
        u_prev, h_prev, u = u, hu, un
        if not (lo < u < hi):
            u = 0.5 * (lo + hi) if hi < math.inf else 2.0 * lo
    else:
        u_prev = 0.0
        h_prev = h0
        u = 1e-3 * scale
    for it in range(200):
        hu, fce, fsde, st, bad = _h(T, L, u, d, q, fi, A, B, fsee, fpee, dmax, R, ce, cp, pp)
        if st != OK:
            return d * u, fce, fsde, st, bad
        if abs(hu) <= tol:
            return d * u, fce, fsde, OK, 0.0
        if hu > 0.0:
            lo = u
        else:
            hi = u
        un = u - hu * (u - u_prev) / (hu - h_prev) if hu != h_prev else math.nan
        if hi == math.inf:
            if lo > u_max:
                return d * u, fce, fsde, ILL_POSED, 0.0
            if not (lo < un < 4.0 * lo + scale):
                un = 4.0 * lo + 1e-3 * scale
        elif not (lo < un < hi) or it % 8 == 7:
            un = 0.5 * (lo + hi)
        if abs(un - u) <= 1e-14 * u or (hi < math.inf and hi - lo <= 1e-15 * hi):
            return _settled(d, u, hu, fce, fsde, fsee, fpee, ce)
        u_prev = u
        h_prev = hu
        u = un
    return _settled(d, u, hu, fce, fsde, fsee, fpee, ce)


@_inline
def _settled(d, u, hu, fce, fsde, fsee, fpee, ce):
    """Where the iteration settled without meeting the tolerance: the root, or NOT_BALANCED
    (offending value the residual [N]) if the residual there is more than round-off, i.e. g
    jumps across zero instead of passing through it: a law is discontinuous in v (an eccentric
    branch that does not start at q F_isom, say) and no velocity balances the forces."""
    if abs(hu) <= BALANCE_RTOL * (fsee + fpee + ce.F_max):
        return d * u, fce, fsde, OK, 0.0
    return d * u, fce, fsde, NOT_BALANCED, hu


@_inline
def ce_velocity(T, L, l, q, lmtc, ce, pp, guess):
    """The CE velocity and element forces at state (ℓ_CE, q) with v_MTC = 0.

    Returns (v, F_CE, F_PEE, F_SEE, F_SDE, status, offending value)."""
    cp = pp[0]
    o = pp[4]
    fmax = ce.F_max
    lopt = ce.l_opt
    fi = f_isom(l, ce)
    fpee = f_pee(l, ce)
    A, B = hill_constants(l, q, ce)
    if not (fi >= 0.0 and fpee >= 0.0 and fpee < math.inf and A > -math.inf and A < math.inf
            and B > 0.0 and B < math.inf):
        return 0.0, 0.0, fpee, 0.0, 0.0, BAD_CORE, fi
    if call_see(T[_SEE], lmtc - l, pp[3], o) != OK:
        return 0.0, 0.0, fpee, 0.0, 0.0, LAW_RAISED, 0.0
    fsee = o[0]
    if not (fsee >= 0.0 and fsee < math.inf):
        return 0.0, 0.0, fpee, fsee, 0.0, BAD_SEE, fsee
    qf = q * fi
    dmax = 0.0
    R = 1.0
    if L[L_HAS_DAMP]:
        if call_damping(T[_DAMPING], cp, pp[3], o) != OK:
            return 0.0, 0.0, fpee, fsee, 0.0, LAW_RAISED, 0.0
        dmax = o[0]
        R = o[1]
        if not (dmax >= 0.0 and dmax < math.inf and R > -math.inf and R < math.inf):
            return 0.0, 0.0, fpee, fsee, 0.0, BAD_DAMPING, dmax
    g0 = fsee - fpee - fmax * qf
    if g0 <= 0.0:
        if L[L_HAS_DAMP]:
            v, ok = hyperbola_root(A, B, -1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
            if not ok:
                return v, 0.0, fpee, fsee, 0.0, ILL_POSED, 0.0
            fce = hyperbola_force(v, qf, A, B, fmax, lopt)
            fsde = -dmax * ((1.0 - R) * (fce + fpee) / fmax + R) * v
            return v, fce, fpee, fsee, fsde, OK, 0.0
        if g0 == 0.0:
            return 0.0, fmax * qf, fpee, fsee, 0.0, OK, 0.0
        v, fce, fsde, st, bad = root_on_side(T, L, -1.0, -g0, min(guess, 0.0), lopt * B, q, fi,
                                             A, B, fsee, fpee, dmax, R, ce, cp, pp)
        return v, fce, fpee, fsee, fsde, st, bad
    if L[L_HAS_HYP] and L[L_HAS_DAMP]:
        if call_hyperbola(T[_HYPERBOLA], q, fi, A, B, cp, pp[2], o) != OK:
            return 0.0, 0.0, fpee, fsee, 0.0, LAW_RAISED, 0.0
        Ae = o[0]
        Be = o[1]
        if not (Ae > -math.inf and Ae < math.inf):
            return 0.0, Ae, fpee, fsee, 0.0, BAD_ECCENTRIC, Ae
        if not (Be > -math.inf and Be < math.inf):
            return 0.0, Be, fpee, fsee, 0.0, BAD_ECCENTRIC, Be
        v, ok = hyperbola_root(Ae, Be, 1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
        if not ok:
            return v, 0.0, fpee, fsee, 0.0, ILL_POSED, 0.0
        fce = hyperbola_force(v, qf, Ae, Be, fmax, lopt)
        fsde = -dmax * ((1.0 - R) * (fce + fpee) / fmax + R) * v
        return v, fce, fpee, fsee, fsde, OK, 0.0
    v, fce, fsde, st, bad = root_on_side(T, L, 1.0, g0, max(guess, 0.0), lopt * B, q, fi, A, B,
                                         fsee, fpee, dmax, R, ce, cp, pp)
    return v, fce, fpee, fsee, fsde, st, bad


@_inline
def state_forces(T, L, y, lmtc, p, guess, res, scr):
    """Activity, CE velocity and element forces at state y (the part :func:`rhs` and
    :func:`outputs` share). Writes (v_CE, offending value) to ``res``; returns (status, q, v_CE,
    F_CE, F_PEE, F_SEE, F_SDE)."""
    l = float(y[0])
    if not l > 0.0:
        res[1] = l
        return ILL_POSED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    ce = core_record(p)
    pp = pointers(L, p, scr)
    o = pp[4]
    if call_activity(T[_ACTIVITY], offset(y, 1), l, pp[0], pp[1], o) != OK:
        return LAW_RAISED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    q = o[0]
    if not (q > 0.0 and q < math.inf):
        res[1] = q
        return BAD_ACTIVITY, q, 0.0, 0.0, 0.0, 0.0, 0.0
    v, fce, fpee, fsee, fsde, st, bad = ce_velocity(T, L, l, q, lmtc, ce, pp, guess)
    res[0] = v
    res[1] = bad
    return st, q, v, fce, fpee, fsee, fsde


@njit(cache=True)
def rhs(T, L, y, sigma, lmtc, p, guess, dy, res, scr):
    """dy/dt at y into ``dy``. ILL_POSED for a state without force equilibrium (a trial stage
    there is rejected), BAD_* for a law's invalid value, LAW_RAISED if a law raised."""
    st, q, v, fce, fpee, fsee, fsde = state_forces(T, L, y, lmtc, p, guess, res, scr)
    if st != OK:
        return st
    dy[0] = v
    pp = pointers(L, p, scr)
    n = L[L_NSTATE]
    if call_derivative(T[_DERIVATIVE], offset(y, 1), sigma, y[0], pp[0], pp[1],
                       offset(dy, 1)) != OK:
        return LAW_RAISED
    for i in range(1, n + 1):
        if not (dy[i] > -math.inf and dy[i] < math.inf):
            res[1] = dy[i]
            return BAD_DERIVATIVE
    return OK


@njit(cache=True)
def outputs(T, L, y, lmtc, p, guess, col, res, scr):
    """Every output at state y into ``col``: F_MTC, l_CE, v_CE, q, F_CE, F_PEE, F_SEE, F_SDE,
    then the activation states."""
    st, q, v, fce, fpee, fsee, fsde = state_forces(T, L, y, lmtc, p, guess, res, scr)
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
    for i in range(1, L[L_NSTATE] + 1):
        col[7 + i] = y[i]
    return OK


@njit(cache=True)
def ecc_normalised(T, L, v, q, fi, A, B, ce, pp):
    """F_CE/F_max of the eccentric branch at v > 0 (its force law, or its hyperbola); returns
    (value, status)."""
    o = pp[4]
    if L[L_HAS_HYP]:
        if call_hyperbola(T[_HYPERBOLA], q, fi, A, B, pp[0], pp[2], o) != OK:
            return 0.0, LAW_RAISED
        return (q * fi + o[0]) / (1.0 - v / (ce.l_opt * o[1])) - o[0], OK
    if call_force(T[_FORCE], v, q, fi, A, B, pp[0], pp[2], o) != OK:
        return 0.0, LAW_RAISED
    return o[0], OK


@njit(cache=True)
def eccentric_contract(T, L, ce, pp):
    """The eccentric branch at the grid CONTRACT_Q × CONTRACT_L × CONTRACT_V. Returns
    (status, value, q, ℓ_CE, v): OK, or at the first violation ECC_DISCONTINUOUS (F/F_max at
    v → 0⁺ is not q F_isom) or ECC_DECREASING (F/F_max lower than at a slower speed; for a
    hyperbola also B_rel_e >= 0, with v = 0), value the law's F/F_max (or B_rel_e). Values that
    are invalid anyway (NaN, infinite, negative) are skipped: an ICE reaching them reports them.
    """
    o = pp[4]
    for q in CONTRACT_Q:
        for rel in CONTRACT_L:
            l = rel * ce.l_opt
            fi = f_isom(l, ce)
            qf = q * fi
            if not qf >= CONTRACT_MIN_QF:
                continue
            A, B = hill_constants(l, q, ce)
            if L[L_HAS_HYP]:
                if call_hyperbola(T[_HYPERBOLA], q, fi, A, B, pp[0], pp[2], o) != OK:
                    return LAW_RAISED, 0.0, q, l, 0.0
                Ae = o[0]
                Be = o[1]
                if not (Ae > -math.inf and Ae < math.inf and Be > -math.inf and Be < math.inf):
                    continue
                if Be >= 0.0:
                    return ECC_DECREASING, Be, q, l, 0.0
            prev = -1.0
            for k in range(len(CONTRACT_V)):
                v = CONTRACT_V[k] * ce.l_opt * B
                f, st = ecc_normalised(T, L, v, q, fi, A, B, ce, pp)
                if st != OK:
                    return st, 0.0, q, l, v
                if not (f >= 0.0 and f < math.inf):
                    continue
                if k == 0 and not abs(f - qf) <= CONTINUITY_RTOL * qf + CONTINUITY_ATOL * (qf + A):
                    return ECC_DISCONTINUOUS, f, q, l, v
                if f < prev - MONOTONE_RTOL * prev:
                    return ECC_DECREASING, f, q, l, v
                prev = f
    return OK, 0.0, 0.0, 0.0, 0.0


@njit(cache=True)
def series_contract(T, L, ce, pp):
    """The series element at the grid CONTRACT_SEE (× its slack length) and CONTRACT_DV.
    Returns (status, value, a, b, 0.0): OK, or SEE_DECREASING (value the SEE force [N] at
    ℓ_SEE = a, b the slack length: not zero at or below it, or lower than at a shorter length),
    or SDE_DECREASING (value the SDE force [N] at dv = a with F_CE + F_PEE = b, lower than at a
    smaller dv; linear damping: value R_SE outside [0, 1]). Invalid values are skipped."""
    o = pp[4]
    if call_slack(T[_SLACK], pp[3], o) != OK:
        return LAW_RAISED, 0.0, 0.0, 0.0, 0.0
    slack = o[0]
    if slack > 0.0 and slack < math.inf:
        prev = 0.0
        for r in CONTRACT_SEE:
            l_see = r * slack
            if call_see(T[_SEE], l_see, pp[3], o) != OK:
                return LAW_RAISED, 0.0, l_see, slack, 0.0
            f = o[0]
            if not (f >= 0.0 and f < math.inf):
                continue
            if r <= 1.0:
                if f > SLACK_FORCE * ce.F_max:
                    return SEE_DECREASING, f, l_see, slack, 0.0
            elif f < prev - MONOTONE_RTOL * prev:
                return SEE_DECREASING, f, l_see, slack, 0.0
            prev = f
    if L[L_HAS_DAMP]:
        if call_damping(T[_DAMPING], pp[0], pp[3], o) != OK:
            return LAW_RAISED, 0.0, 0.0, 0.0, 0.0
        R = o[1]
        if R > -math.inf and R < math.inf and not (R >= 0.0 and R <= 1.0):
            return SDE_DECREASING, R, 0.0, 0.0, 0.0
        return OK, 0.0, 0.0, 0.0, 0.0
    scale = ce.l_opt * ce.B_rel0
    for fcp in (0.0, ce.F_max):
        prev = -math.inf
        for r in CONTRACT_DV:
            dv = r * scale
            if call_sde(T[_SDE], dv, fcp, pp[0], pp[3], o) != OK:
                return LAW_RAISED, 0.0, dv, fcp, 0.0
            f = o[0]
            if not (f > -math.inf and f < math.inf):
                continue
            if f < prev - MONOTONE_RTOL * abs(prev):
                return SDE_DECREASING, f, dv, fcp, 0.0
            prev = f
    return OK, 0.0, 0.0, 0.0, 0.0


@njit(cache=True)
def activation_contract(T, L, ce, pp):
    """The activation at rest: d(state)/dt at the initial state with σ = 0 is zero (within
    REST_RTOL of the rates with σ = 1). Returns (status, value, index, rate, 0.0): OK, or
    NOT_AT_REST with the derivative of state ``index`` and the largest rate with σ = 1."""
    n = L[L_NSTATE]
    o = pp[4]
    x0 = offset(o, 0)
    d0 = offset(o, n)
    d1 = offset(o, 2 * n)
    if call_initial(T[_INITIAL], pp[1], x0) != OK:
        return LAW_RAISED, 0.0, 0.0, 0.0, 0.0
    if call_derivative(T[_DERIVATIVE], x0, 0.0, ce.l_opt, pp[0], pp[1], d0) != OK:
        return LAW_RAISED, 0.0, 0.0, 0.0, 0.0
    if call_derivative(T[_DERIVATIVE], x0, 1.0, ce.l_opt, pp[0], pp[1], d1) != OK:
        return LAW_RAISED, 0.0, 0.0, 0.0, 0.0
    scale = 0.0
    for i in range(n):
        if abs(d1[i]) > scale:
            scale = abs(d1[i])
    for i in range(n):
        if d0[i] > -math.inf and d0[i] < math.inf and abs(d0[i]) > REST_RTOL * scale:
            return NOT_AT_REST, d0[i], float(i), scale, 0.0
    return OK, 0.0, 0.0, 0.0, 0.0


@njit(cache=True)
def plugin_contract(T, L, ce, pp):
    """The three role contracts at the parameter values of an ICE (its start): (status, value)
    of the first violation, or (OK, 0.0)."""
    st, bad, a, b, c = activation_contract(T, L, ce, pp)
    if st != OK:
        return st, bad
    st, bad, a, b, c = eccentric_contract(T, L, ce, pp)
    if st != OK:
        return st, bad
    st, bad, a, b, c = series_contract(T, L, ce, pp)
    return st, bad


@njit(cache=True)
def static_residual(T, L, lmtc, l, xp, ce, pp):
    """F_SEE(ℓ_MTC − ℓ) − F_max q(x0, ℓ) F_isom(ℓ) − F_PEE(ℓ) for the state at rest;
    returns (value, status, offending value)."""
    o = pp[4]
    if call_see(T[_SEE], lmtc - l, pp[3], o) != OK:
        return 0.0, LAW_RAISED, 0.0
    fsee = o[0]
    if not (fsee >= 0.0 and fsee < math.inf):
        return 0.0, BAD_SEE, fsee
    if call_activity(T[_ACTIVITY], xp, l, pp[0], pp[1], o) != OK:
        return 0.0, LAW_RAISED, 0.0
    q = o[0]
    if not (q > 0.0 and q < math.inf):
        return 0.0, BAD_ACTIVITY, q
    return fsee - ce.F_max * q * f_isom(l, ce) - f_pee(l, ce), OK, 0.0


@njit(cache=True)
def initial(T, L, lmtc, p, y, res, scr):
    """The state at rest into y: the activation's initial state and ℓ_CE of the static
    equilibrium F_SEE(ℓ_MTC − ℓ_CE) = F_max q(0) F_isom + F_PEE, by bisection on
    (0, ℓ_MTC − slack]."""
    ce = core_record(p)
    pp = pointers(L, p, scr)
    o = pp[4]
    n = L[L_NSTATE]
    xp = offset(y, 1)
    if call_initial(T[_INITIAL], pp[1], xp) != OK:
        return LAW_RAISED
    for i in range(1, n + 1):
        if not (y[i] > -math.inf and y[i] < math.inf):
            res[1] = y[i]
            return BAD_INITIAL
    # the role contracts at these parameter values (docs/plugins.md, "What musclebench checks")
    st, bad = plugin_contract(T, L, ce, pp)
    if st != OK:
        res[1] = bad
        return st
    if call_slack(T[_SLACK], pp[3], o) != OK:
        return LAW_RAISED
    hi = lmtc - o[0]
    lo = 1e-9 * ce.l_opt
    # the laws the static equilibrium rests on, checked where the SEE is stretched most
    h_lo, st, bad = static_residual(T, L, lmtc, lo, xp, ce, pp)
    if st != OK:
        res[1] = bad
        return st
    if not hi > lo or not h_lo > 0.0:
        return NO_EQUILIBRIUM
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid == lo or mid == hi:
            break
        h, st, bad = static_residual(T, L, lmtc, mid, xp, ce, pp)
        if st != OK:
            res[1] = bad
            return st
        if h > 0.0:
            lo = mid
        elif h <= 0.0:
            hi = mid
        else:
            return NO_EQUILIBRIUM  # NaN from a law
    y[0] = 0.5 * (lo + hi)
    return OK


@njit(cache=True)
def activity(T, L, y, p, scr):
    """Activity q at state y (for messages; NaN if the law fails)."""
    pp = pointers(L, p, scr)
    if call_activity(T[_ACTIVITY], offset(y, 1), y[0], pp[0], pp[1], pp[4]) != OK:
        return math.nan
    return scr[0]


# -- entry points for arrays (called from Python: tests, diagnostics, the initial state) -------
@njit(cache=True)
def rhs_at(T, L, y, sigma, lmtc, p, guess, dy, res, scr):
    """:func:`rhs` for arrays."""
    return rhs(array_ptr(T), array_ptr(L), array_ptr(y), sigma, lmtc, array_ptr(p), guess,
               array_ptr(dy), array_ptr(res), array_ptr(scr))


@njit(cache=True)
def outputs_at(T, L, y, lmtc, p, guess, col, res, scr):
    """:func:`outputs` for arrays."""
    return outputs(array_ptr(T), array_ptr(L), array_ptr(y), lmtc, array_ptr(p), guess,
                   array_ptr(col), array_ptr(res), array_ptr(scr))


@njit(cache=True)
def initial_at(T, L, lmtc, p, y, res, scr):
    """:func:`initial` for arrays."""
    return initial(array_ptr(T), array_ptr(L), lmtc, array_ptr(p), array_ptr(y),
                   array_ptr(res), array_ptr(scr))


@njit(cache=True)
def activity_at(T, L, y, p, scr):
    """:func:`activity` for arrays."""
    return activity(array_ptr(T), array_ptr(L), array_ptr(y), array_ptr(p), array_ptr(scr))


# -- tangents: forward sensitivities of the right-hand side and of F_MTC ------------------------
# Rows of the tangent workspace W (row r, lane c at W[r * ldw + c]): row 0 is zero; then the
# parameter vector's seeds (1 where lane c is that parameter's direction), the state's
# tangents, the CE velocity's seed, the template's intermediate values (offsets _T_*), the
# activation derivative's (or the initial state's) rows, and the rows the laws use themselves.
# Lanes 0..nl-2 are the directions; the last lane is the CE velocity's own (its seed is 1 there
# and 0 elsewhere), so one pass gives every partial derivative with respect to v as well, and
# the implicit function theorem turns g(v) = 0 into v's tangent: dv = -dg / (dg/dv).
_T_Q, _T_FI, _T_FPEE, _T_A, _T_B, _T_LSEE, _T_FSEE, _T_AE, _T_BE, _T_REL = range(10)
_T_FCE, _T_DMAX, _T_R, _T_DV, _T_FCP, _T_FSDE, _T_G, _T_F, _T_QF, _T_DEN = range(10, 20)
_T_U, _T_S, _T_H = range(20, 23)
N_TEMPLATE_ROWS = 23

_ACTIVITY_VT = SLOTS["act_activity_vt"]
_DERIVATIVE_VT = SLOTS["act_derivative_vt"]
_INITIAL_VT = SLOTS["act_initial_state_vt"]
_FORCE_VT = SLOTS["ecc_force_vt"]
_HYPERBOLA_VT = SLOTS["ecc_hyperbola_vt"]
_SEE_VT = SLOTS["see_force_vt"]
_DAMPING_VT = SLOTS["ser_damping_vt"]
_SDE_VT = SLOTS["ser_sde_force_vt"]
_FISOM_VT = SLOTS["core_f_isom_vt"]
_FPEE_VT = SLOTS["core_f_pee_vt"]
_HILL_VT = SLOTS["core_hill_constants_vt"]
call_activity_vt = address_caller(TANGENT_ABI["act_activity_vt"])
call_derivative_vt = address_caller(TANGENT_ABI["act_derivative_vt"])
call_initial_vt = address_caller(TANGENT_ABI["act_initial_state_vt"])
call_force_vt = address_caller(TANGENT_ABI["ecc_force_vt"])
call_hyperbola_vt = address_caller(TANGENT_ABI["ecc_hyperbola_vt"])
call_see_vt = address_caller(TANGENT_ABI["see_force_vt"])
call_damping_vt = address_caller(TANGENT_ABI["ser_damping_vt"])
call_sde_vt = address_caller(TANGENT_ABI["ser_sde_force_vt"])
call_fisom_vt = address_caller(TANGENT_ABI["core_f_isom_vt"])
call_fpee_vt = address_caller(TANGENT_ABI["core_f_pee_vt"])
call_hill_vt = address_caller(TANGENT_ABI["core_hill_constants_vt"])


@_inline
def tangent_rows(L):
    """First rows of the parameters, the state, v, the template's values, the derivative (or
    initial state) and the laws' own: (RP, RY, RV, RT, RD, RLAW)."""
    rp = 1
    ry = rp + L[L_NPAR]
    rv = ry + L[L_NSTATE] + 1
    rt = rv + 1
    rd = rt + N_TEMPLATE_ROWS
    return rp, ry, rv, rt, rd, rd + L[L_NSTATE]


@_inline
def _rows(R, a, b, c, d, e, f, g, h, i):
    R[0] = a
    R[1] = b
    R[2] = c
    R[3] = d
    R[4] = e
    R[5] = f
    R[6] = g
    R[7] = h
    R[8] = i


@_inline
def _lin2(W, ldw, nl, rz, a, ra, b, rb):
    """Row rz = a·row ra + b·row rb."""
    for c in range(nl):
        W[rz * ldw + c] = a * W[ra * ldw + c] + b * W[rb * ldw + c]


@_inline
def _hyperbola_vt(W, ldw, nl, v, rv, qf, rqf, A, ra, B, rb, fmax, rfm, lopt, rlo, rt, rout):
    """Tangent of F = F_max((qf + A)/(1 − v/(ℓ_opt B)) − A) into row ``rout`` (rows rt, rt + 1
    used for the denominator and the quotient)."""
    lb = lopt * B
    den = 1.0 - v / lb
    u = (qf + A) / den
    for c in range(nl):
        dlb = W[rlo * ldw + c] * B + lopt * W[rb * ldw + c]
        dden = -W[rv * ldw + c] / lb + v * dlb / (lb * lb)
        du = (W[rqf * ldw + c] + W[ra * ldw + c] - u * dden) / den
        W[rout * ldw + c] = W[rfm * ldw + c] * (u - A) + fmax * (du - W[ra * ldw + c])
    return fmax * (u - A)


@njit(cache=True)
def tangent_chain(T, L, y, v, sigma, lmtc, p, W, ldw, nl, R, scr, with_dx):
    """Tangents, along the ``nl`` lanes of W, of the force balance g (row RT + _T_G), of F_MTC
    (RT + _T_F) and, with ``with_dx``, of the activation derivative (rows RD...), at state y
    and CE velocity v: the laws of the force equilibrium and of the activation evaluated as in
    :func:`ce_velocity` at that v, each through its tangent wrapper. The state's, the
    parameters' and v's rows must hold their tangents. Returns a status."""
    ce = core_record(p)
    pp = pointers(L, p, scr)
    o = pp[4]
    rp, ry, rv, rt, rd, rlaw = tangent_rows(L)
    rpa = rp + L[L_OFF_A]
    rpe = rp + L[L_OFF_E]
    rps = rp + L[L_OFF_S]
    l = float(y[0])
    xp = offset(y, 1)
    fmax = ce.F_max
    lopt = ce.l_opt
    _rows(R, ry + 1, ry, rp, rpa, rt + _T_Q, rlaw, 0, 0, 0)
    if call_activity_vt(T[_ACTIVITY_VT], xp, l, pp[0], pp[1], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    q = o[0]
    _rows(R, ry, rp, rt + _T_FI, rlaw, 0, 0, 0, 0, 0)
    if call_fisom_vt(T[_FISOM_VT], l, pp[0], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    fi = o[0]
    _rows(R, ry, rp, rt + _T_FPEE, rlaw, 0, 0, 0, 0, 0)
    if call_fpee_vt(T[_FPEE_VT], l, pp[0], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    fpee = o[0]
    _rows(R, ry, rt + _T_Q, rp, rt + _T_A, rlaw, 0, 0, 0, 0)
    if call_hill_vt(T[_HILL_VT], l, q, pp[0], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    A = o[0]
    B = o[1]
    rlsee = rt + _T_LSEE
    for c in range(nl):
        W[rlsee * ldw + c] = -W[ry * ldw + c]
    _rows(R, rlsee, rps, rt + _T_FSEE, rlaw, 0, 0, 0, 0, 0)
    if call_see_vt(T[_SEE_VT], lmtc - l, pp[3], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    fsee = o[0]
    qf = q * fi
    _lin2(W, ldw, nl, rt + _T_QF, fi, rt + _T_Q, q, rt + _T_FI)
    rfce = rt + _T_FCE
    if v <= 0.0:
        fce = _hyperbola_vt(W, ldw, nl, v, rv, qf, rt + _T_QF, A, rt + _T_A, B, rt + _T_B,
                            fmax, rp, lopt, rp + 1, rt + _T_DEN, rfce)
    elif L[L_HAS_HYP]:
        _rows(R, rt + _T_Q, rt + _T_FI, rt + _T_A, rt + _T_B, rp, rpe, rt + _T_AE, rlaw, 0)
        if call_hyperbola_vt(T[_HYPERBOLA_VT], q, fi, A, B, pp[0], pp[2], o, W, ldw, nl,
                             R) != OK:
            return LAW_RAISED
        fce = _hyperbola_vt(W, ldw, nl, v, rv, qf, rt + _T_QF, o[0], rt + _T_AE, o[1],
                            rt + _T_BE, fmax, rp, lopt, rp + 1, rt + _T_DEN, rfce)
    else:
        _rows(R, rv, rt + _T_Q, rt + _T_FI, rt + _T_A, rt + _T_B, rp, rpe, rt + _T_REL, rlaw)
        if call_force_vt(T[_FORCE_VT], v, q, fi, A, B, pp[0], pp[2], o, W, ldw, nl, R) != OK:
            return LAW_RAISED
        rel = o[0]
        fce = fmax * rel
        _lin2(W, ldw, nl, rfce, rel, rp, fmax, rt + _T_REL)
    fcp = fce + fpee
    rfcp = rt + _T_FCP
    _lin2(W, ldw, nl, rfcp, 1.0, rfce, 1.0, rt + _T_FPEE)
    rdv = rt + _T_DV
    for c in range(nl):
        W[rdv * ldw + c] = -W[rv * ldw + c]
    rfsde = rt + _T_FSDE
    if L[L_HAS_DAMP]:
        _rows(R, rp, rps, rt + _T_DMAX, rlaw, 0, 0, 0, 0, 0)
        if call_damping_vt(T[_DAMPING_VT], pp[0], pp[3], o, W, ldw, nl, R) != OK:
            return LAW_RAISED
        dmax = o[0]
        rr = o[1]
        sc = (1.0 - rr) * fcp / fmax + rr
        fsde = dmax * sc * (-v)
        for c in range(nl):
            dr = W[(rt + _T_R) * ldw + c]
            dsc = (-dr * fcp / fmax + (1.0 - rr) * (W[rfcp * ldw + c] / fmax
                   - fcp * W[rp * ldw + c] / (fmax * fmax)) + dr)
            W[rfsde * ldw + c] = (W[(rt + _T_DMAX) * ldw + c] * sc * (-v) + dmax * dsc * (-v)
                                  + dmax * sc * W[rdv * ldw + c])
    else:
        _rows(R, rdv, rfcp, rp, rps, rfsde, rlaw, 0, 0, 0)
        if call_sde_vt(T[_SDE_VT], -v, fcp, pp[0], pp[3], o, W, ldw, nl, R) != OK:
            return LAW_RAISED
        fsde = o[0]
    for c in range(nl):
        fs = W[(rt + _T_FSEE) * ldw + c] + W[rfsde * ldw + c]
        W[(rt + _T_F) * ldw + c] = fs
        W[(rt + _T_G) * ldw + c] = fs - W[rfce * ldw + c] - W[(rt + _T_FPEE) * ldw + c]
    if with_dx:
        _rows(R, ry + 1, 0, ry, rp, rpa, rd, rlaw, 0, 0)
        if call_derivative_vt(T[_DERIVATIVE_VT], xp, sigma, l, pp[0], pp[1], offset(scr, 2),
                              W, ldw, nl, R) != OK:
            return LAW_RAISED
    return OK


@_inline
def _load_state(W, ldw, M, ry, ny, rv, S):
    """The state's tangents S (ny × M, row-major) into its rows, lane M zero; v's seed."""
    for i in range(ny):
        for c in range(M):
            W[(ry + i) * ldw + c] = S[i * M + c]
        W[(ry + i) * ldw + M] = 0.0
    for c in range(M):
        W[rv * ldw + c] = 0.0
    W[rv * ldw + M] = 1.0


@njit(cache=True)
def sensitivity_rhs(T, L, y, v, sigma, lmtc, p, S, M, W, ldw, R, scr, dS):
    """d/dt of the state's sensitivities S (ny × M) at state y with CE velocity v into dS:
    the tangent of the right-hand side along each direction (its parameter seed in W and its
    column of S). Returns a status."""
    ny = L[L_NSTATE] + 1
    rp, ry, rv, rt, rd, rlaw = tangent_rows(L)
    _load_state(W, ldw, M, ry, ny, rv, S)
    st = tangent_chain(T, L, y, v, sigma, lmtc, p, W, ldw, M + 1, R, scr, True)
    if st != OK:
        return st
    gv = W[(rt + _T_G) * ldw + M]
    if not gv < 0.0:
        return BAD_TANGENT
    for c in range(M):
        dv = -W[(rt + _T_G) * ldw + c] / gv
        dS[c] = dv
        for i in range(1, ny):
            r = (rd + i - 1) * ldw
            dS[i * M + c] = W[r + c] + W[r + M] * dv
        if not (dv > -math.inf and dv < math.inf):
            return BAD_TANGENT
    return OK


@njit(cache=True)
def sensitivity_force(T, L, y, v, lmtc, p, S, M, W, ldw, R, scr, dF):
    """dF_MTC along each direction (M values into dF) at state y, CE velocity v and state
    sensitivities S. Returns a status."""
    ny = L[L_NSTATE] + 1
    rp, ry, rv, rt, rd, rlaw = tangent_rows(L)
    _load_state(W, ldw, M, ry, ny, rv, S)
    st = tangent_chain(T, L, y, v, 0.0, lmtc, p, W, ldw, M + 1, R, scr, False)
    if st != OK:
        return st
    gv = W[(rt + _T_G) * ldw + M]
    if not gv < 0.0:
        return BAD_TANGENT
    rf = (rt + _T_F) * ldw
    for c in range(M):
        dF[c] = W[rf + c] + W[rf + M] * (-W[(rt + _T_G) * ldw + c] / gv)
    return OK


@njit(cache=True)
def sensitivity_initial(T, L, y, lmtc, p, M, W, ldw, R, scr, S):
    """Sensitivities S (ny × M) of the state at rest y (from :func:`initial`): the initial
    activation state's tangents, and ℓ_CE's from the static equilibrium h(ℓ) = 0 by the
    implicit function theorem (the last lane seeds ℓ). Returns a status."""
    n = L[L_NSTATE]
    ce = core_record(p)
    pp = pointers(L, p, scr)
    o = pp[4]
    rp, ry, rv, rt, rd, rlaw = tangent_rows(L)
    rpa = rp + L[L_OFF_A]
    rps = rp + L[L_OFF_S]
    nl = M + 1
    _rows(R, rpa, rd, rlaw, 0, 0, 0, 0, 0, 0)
    if call_initial_vt(T[_INITIAL_VT], pp[1], offset(scr, 2), W, ldw, nl, R) != OK:
        return LAW_RAISED
    for i in range(n):
        for c in range(M):
            W[(ry + 1 + i) * ldw + c] = W[(rd + i) * ldw + c]
        W[(ry + 1 + i) * ldw + M] = 0.0
    for c in range(M):
        W[ry * ldw + c] = 0.0
    W[ry * ldw + M] = 1.0
    l = float(y[0])
    _rows(R, ry + 1, ry, rp, rpa, rt + _T_Q, rlaw, 0, 0, 0)
    if call_activity_vt(T[_ACTIVITY_VT], offset(y, 1), l, pp[0], pp[1], o, W, ldw, nl,
                        R) != OK:
        return LAW_RAISED
    q = o[0]
    _rows(R, ry, rp, rt + _T_FI, rlaw, 0, 0, 0, 0, 0)
    if call_fisom_vt(T[_FISOM_VT], l, pp[0], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    fi = o[0]
    _rows(R, ry, rp, rt + _T_FPEE, rlaw, 0, 0, 0, 0, 0)
    if call_fpee_vt(T[_FPEE_VT], l, pp[0], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    rlsee = rt + _T_LSEE
    for c in range(nl):
        W[rlsee * ldw + c] = -W[ry * ldw + c]
    _rows(R, rlsee, rps, rt + _T_FSEE, rlaw, 0, 0, 0, 0, 0)
    if call_see_vt(T[_SEE_VT], lmtc - l, pp[3], o, W, ldw, nl, R) != OK:
        return LAW_RAISED
    fmax = ce.F_max
    rh = (rt + _T_H) * ldw
    for c in range(nl):
        W[rh + c] = (W[(rt + _T_FSEE) * ldw + c]
                     - W[rp * ldw + c] * q * fi - fmax * W[(rt + _T_Q) * ldw + c] * fi
                     - fmax * q * W[(rt + _T_FI) * ldw + c] - W[(rt + _T_FPEE) * ldw + c])
    hl = W[rh + M]
    if not (hl < 0.0 or hl > 0.0):
        return BAD_TANGENT
    for c in range(M):
        dl = -W[rh + c] / hl
        if not (dl > -math.inf and dl < math.inf):
            return BAD_TANGENT
        S[c] = dl
        for i in range(n):
            S[(1 + i) * M + c] = W[(ry + 1 + i) * ldw + c]
    return OK


@njit(cache=True)
def tangent_seeds(L, dirs, M, W, ldw):
    """Zero the workspace and seed the parameter rows: lane c is the direction of parameter
    ``dirs[c]`` (a switching time, ``dirs[c] < 0``, seeds none)."""
    rp, ry, rv, rt, rd, rlaw = tangent_rows(L)
    for k in range(W.shape[0]):
        W[k] = 0.0
    for c in range(M):
        if dirs[c] >= 0:
            W[(rp + dirs[c]) * ldw + c] = 1.0


@njit(cache=True)
def workspace_rows(L):
    """Rows of the tangent workspace a combination with layout L needs."""
    rp, ry, rv, rt, rd, rlaw = tangent_rows(L)
    return rlaw + L[L_LAW_TMP] + 1
