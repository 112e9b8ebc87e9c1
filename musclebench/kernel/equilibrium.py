"""CE velocity from the force equilibrium, and the static equilibrium at rest (docs/model.md §5–6).

Template source of every combination kernel (see :mod:`musclebench.kernel.compose`): the
functions here call the laws of the combination by the names the compiler binds —
``f_isom``, ``f_pee``, ``hill_constants`` (core), ``act_initial_state``, ``act_activity``,
``ecc_force``, ``ecc_hyperbola``, ``see_force``, ``see_slack_length``, ``ser_damping``,
``ser_sde_force`` and the flags ``HAS_HYPERBOLA``, ``HAS_DAMPING`` — and name no sub-model.

g(v) = F_SEE + F_SDE(v) − F_CE(v) − F_PEE is strictly decreasing in v, so its root is unique and
lies on the eccentric side iff g(0) > 0. With a hyperbolic branch and linear (``damping``) SDE
the root has a closed form (Haeufle et al. 2014); otherwise a bracketed secant iteration finds
it. Without damping the root may not exist (the eccentric asymptote): that is reported, never
clamped; nor is a jump of g across zero (a law discontinuous in v) taken for a root.

The role contracts those properties rest on (docs/plugins.md, "What musclebench checks") are
checked by ``plugin_contract`` at the start of every ICE for its parameter values, at a grid of
states; :mod:`musclebench.kernel.contract` runs the same functions uncompiled when a plugin
registers and to word the message of a violation.
"""
import math

# Velocities beyond this many optimal lengths per second count as "no finite root".
V_LIMIT = 1.0e6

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
#: continuity at v = 0: |F(0⁺)/F_max − q F_isom| <= RTOL q F_isom + ATOL (q F_isom + A_rel)
CONTINUITY_RTOL = 1e-6
CONTINUITY_ATOL = 1e-9
#: a force lower than an earlier one by more than this share of it is a decrease (round-off
#: at an asymptote is not)
MONOTONE_RTOL = 1e-9
#: SEE force [× F_max] that counts as zero at and below the slack length
SLACK_FORCE = 1e-9
#: d(state)/dt at rest allowed, × the largest |d(state)/dt| with σ = 1 at the same state
REST_RTOL = 1e-9
#: grid states with q F_isom below this are skipped (a branch scaled by q F_isom degenerates)
CONTRACT_MIN_QF = 1e-4
#: a root solve that settles with a residual above this share of F_SEE + F_PEE + F_max found a
#: jump of g across zero, not a root
BALANCE_RTOL = 1e-6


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


def ce_force_at(v, q, fi, A, B, ce, pe):
    """F_CE [N] at velocity v: the core concentric hyperbola for v <= 0, the eccentric branch
    (its law, or its declared hyperbola) for v > 0. Returns (force, status); with BAD_ECCENTRIC
    the value the law returned (F_CE/F_max, or the invalid hyperbola constant) instead."""
    qf = q * fi
    if v <= 0.0:
        return ce.F_max * ((qf + A) / (1.0 - v / (ce.l_opt * B)) - A), OK
    if HAS_HYPERBOLA:
        Ae, Be = ecc_hyperbola(q, fi, A, B, ce, pe)
        if not (Ae > -math.inf and Ae < math.inf):
            return Ae, BAD_ECCENTRIC
        if not (Be > -math.inf and Be < math.inf):
            return Be, BAD_ECCENTRIC
        f = (qf + Ae) / (1.0 - v / (ce.l_opt * Be)) - Ae
    else:
        f = ecc_force(v, q, fi, A, B, ce, pe)
    if not (f >= 0.0 and f < math.inf):
        return f, BAD_ECCENTRIC  # what the law returned (F_CE/F_max), not F_max times it
    return ce.F_max * f, OK


def sde_at(dv, fcp, dmax, R, ce, ps):
    """F_SDE [N] at SEE elongation rate dv and F_CE + F_PEE = fcp. Returns (force, status)."""
    if HAS_DAMPING:
        return dmax * ((1.0 - R) * fcp / ce.F_max + R) * dv, OK
    f = ser_sde_force(dv, fcp, ce, ps)
    if not (f > -math.inf and f < math.inf):
        return f, BAD_SDE
    return f, OK


def _h(u, d, q, fi, A, B, fsee, fpee, dmax, R, ce, pe, ps):
    """d·g(d·u): positive at u = 0 and decreasing in u >= 0 on the side d of the root."""
    v = d * u
    fce, st = ce_force_at(v, q, fi, A, B, ce, pe)
    if st != OK:
        return 0.0, fce, 0.0, st
    fsde, st = sde_at(-v, fce + fpee, dmax, R, ce, ps)
    if st != OK:
        return 0.0, fce, fsde, st
    return d * (fsee + fsde - fce - fpee), fce, fsde, OK


def root_on_side(d, h0, guess, scale, q, fi, A, B, fsee, fpee, dmax, R, ce, pe, ps):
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
        hu, fce, fsde, st = _h(u, d, q, fi, A, B, fsee, fpee, dmax, R, ce, pe, ps)
        if st != OK:
            return d * u, fce, fsde, st, fce if st == BAD_ECCENTRIC else fsde
        if abs(hu) <= tol:
            return d * u, fce, fsde, OK, 0.0
        if hu > 0.0:
            lo = u
        else:
            hi = u
        du = 1e-7 * u
        h2, fce2, fsde2, st = _h(u + du, d, q, fi, A, B, fsee, fpee, dmax, R, ce, pe, ps)
        if st != OK:
            return d * (u + du), fce2, fsde2, st, fce2 if st == BAD_ECCENTRIC else fsde2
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
        hu, fce, fsde, st = _h(u, d, q, fi, A, B, fsee, fpee, dmax, R, ce, pe, ps)
        if st != OK:
            return d * u, fce, fsde, st, fce if st == BAD_ECCENTRIC else fsde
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


def _settled(d, u, hu, fce, fsde, fsee, fpee, ce):
    """Where the iteration settled without meeting the tolerance: the root, or NOT_BALANCED
    (offending value the residual [N]) if the residual there is more than round-off, i.e. g
    jumps across zero instead of passing through it: a law is discontinuous in v (an eccentric
    branch that does not start at q F_isom, say) and no velocity balances the forces."""
    if abs(hu) <= BALANCE_RTOL * (fsee + fpee + ce.F_max):
        return d * u, fce, fsde, OK, 0.0
    return d * u, fce, fsde, NOT_BALANCED, hu


def ce_velocity(l, q, lmtc, ce, pe, ps, guess):
    """The CE velocity and element forces at state (ℓ_CE, q) with v_MTC = 0.

    Returns (v, F_CE, F_PEE, F_SEE, F_SDE, status, offending value)."""
    fmax = ce.F_max
    lopt = ce.l_opt
    fi = f_isom(l, ce)
    fpee = f_pee(l, ce)
    A, B = hill_constants(l, q, ce)
    if not (fi >= 0.0 and fpee >= 0.0 and fpee < math.inf and A > -math.inf and A < math.inf
            and B > 0.0 and B < math.inf):
        return 0.0, 0.0, fpee, 0.0, 0.0, BAD_CORE, fi
    fsee = see_force(lmtc - l, ps)
    if not (fsee >= 0.0 and fsee < math.inf):
        return 0.0, 0.0, fpee, fsee, 0.0, BAD_SEE, fsee
    qf = q * fi
    dmax = 0.0
    R = 1.0
    if HAS_DAMPING:
        dmax, R = ser_damping(ce, ps)
        if not (dmax >= 0.0 and dmax < math.inf and R > -math.inf and R < math.inf):
            return 0.0, 0.0, fpee, fsee, 0.0, BAD_DAMPING, dmax
    g0 = fsee - fpee - fmax * qf
    if g0 <= 0.0:
        if HAS_DAMPING:
            v, ok = hyperbola_root(A, B, -1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
            if not ok:
                return v, 0.0, fpee, fsee, 0.0, ILL_POSED, 0.0
            fce = fmax * ((qf + A) / (1.0 - v / (lopt * B)) - A)
            fsde = -dmax * ((1.0 - R) * (fce + fpee) / fmax + R) * v
            return v, fce, fpee, fsee, fsde, OK, 0.0
        if g0 == 0.0:
            return 0.0, fmax * qf, fpee, fsee, 0.0, OK, 0.0
        v, fce, fsde, st, bad = root_on_side(-1.0, -g0, min(guess, 0.0), lopt * B, q, fi, A, B,
                                             fsee, fpee, dmax, R, ce, pe, ps)
        return v, fce, fpee, fsee, fsde, st, bad
    if HAS_HYPERBOLA and HAS_DAMPING:
        Ae, Be = ecc_hyperbola(q, fi, A, B, ce, pe)
        if not (Ae > -math.inf and Ae < math.inf):
            return 0.0, Ae, fpee, fsee, 0.0, BAD_ECCENTRIC, Ae
        if not (Be > -math.inf and Be < math.inf):
            return 0.0, Be, fpee, fsee, 0.0, BAD_ECCENTRIC, Be
        v, ok = hyperbola_root(Ae, Be, 1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
        if not ok:
            return v, 0.0, fpee, fsee, 0.0, ILL_POSED, 0.0
        fce = fmax * ((qf + Ae) / (1.0 - v / (lopt * Be)) - Ae)
        fsde = -dmax * ((1.0 - R) * (fce + fpee) / fmax + R) * v
        return v, fce, fpee, fsee, fsde, OK, 0.0
    v, fce, fsde, st, bad = root_on_side(1.0, g0, max(guess, 0.0), lopt * B, q, fi, A, B,
                                         fsee, fpee, dmax, R, ce, pe, ps)
    return v, fce, fpee, fsee, fsde, st, bad


def initial_length(lmtc, x0, ce, pa, ps):
    """ℓ_CE of the static equilibrium F_SEE(ℓ_MTC − ℓ_CE) = F_max q(0) F_isom + F_PEE by
    bisection on (0, ℓ_MTC − slack]; −1 if there is none."""
    hi = lmtc - see_slack_length(ps)
    lo = 1e-9 * ce.l_opt
    if not hi > lo:
        return -1.0
    q = act_activity(x0, lo, ce, pa)
    h_lo = see_force(lmtc - lo, ps) - ce.F_max * q * f_isom(lo, ce) - f_pee(lo, ce)
    if not h_lo > 0.0:
        return -1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid == lo or mid == hi:
            break
        q = act_activity(x0, mid, ce, pa)
        h = see_force(lmtc - mid, ps) - ce.F_max * q * f_isom(mid, ce) - f_pee(mid, ce)
        if h > 0.0:
            lo = mid
        elif h <= 0.0:
            hi = mid
        else:
            return -1.0  # NaN from a law
    return 0.5 * (lo + hi)


def ecc_normalised(v, q, fi, A, B, ce, pe):
    """F_CE/F_max of the eccentric branch at v > 0: its force law, or its hyperbola."""
    if HAS_HYPERBOLA:
        Ae, Be = ecc_hyperbola(q, fi, A, B, ce, pe)
        return (q * fi + Ae) / (1.0 - v / (ce.l_opt * Be)) - Ae
    return ecc_force(v, q, fi, A, B, ce, pe)


def eccentric_contract(ce, pe):
    """The eccentric branch at the grid CONTRACT_Q × CONTRACT_L × CONTRACT_V. Returns
    (status, value, q, ℓ_CE, v): OK, or at the first violation ECC_DISCONTINUOUS (F/F_max at
    v → 0⁺ is not q F_isom) or ECC_DECREASING (F/F_max lower than at a slower speed; for a
    hyperbola also B_rel_e >= 0, with v = 0), value the law's F/F_max (or B_rel_e). Values that
    are invalid anyway (NaN, infinite, negative) are skipped: an ICE reaching them reports them.
    """
    for q in CONTRACT_Q:
        for rel in CONTRACT_L:
            l = rel * ce.l_opt
            fi = f_isom(l, ce)
            qf = q * fi
            if not qf >= CONTRACT_MIN_QF:
                continue
            A, B = hill_constants(l, q, ce)
            if HAS_HYPERBOLA:
                Ae, Be = ecc_hyperbola(q, fi, A, B, ce, pe)
                if not (Ae > -math.inf and Ae < math.inf and Be > -math.inf and Be < math.inf):
                    continue
                if Be >= 0.0:
                    return ECC_DECREASING, Be, q, l, 0.0
            prev = -1.0
            for k in range(len(CONTRACT_V)):
                v = CONTRACT_V[k] * ce.l_opt * B
                f = ecc_normalised(v, q, fi, A, B, ce, pe)
                if not (f >= 0.0 and f < math.inf):
                    continue
                if k == 0 and not abs(f - qf) <= CONTINUITY_RTOL * qf + CONTINUITY_ATOL * (qf + A):
                    return ECC_DISCONTINUOUS, f, q, l, v
                if f < prev - MONOTONE_RTOL * prev:
                    return ECC_DECREASING, f, q, l, v
                prev = f
    return OK, 0.0, 0.0, 0.0, 0.0


def series_contract(ce, ps):
    """The series element at the grid CONTRACT_SEE (× its slack length) and CONTRACT_DV.
    Returns (status, value, a, b, 0.0): OK, or SEE_DECREASING (value the SEE force [N] at
    ℓ_SEE = a, b the slack length: not zero at or below it, or lower than at a shorter length),
    or SDE_DECREASING (value the SDE force [N] at dv = a with F_CE + F_PEE = b, lower than at a
    smaller dv; linear damping: value R_SE outside [0, 1]). Invalid values are skipped."""
    slack = see_slack_length(ps)
    if slack > 0.0 and slack < math.inf:
        prev = 0.0
        for r in CONTRACT_SEE:
            l_see = r * slack
            f = see_force(l_see, ps)
            if not (f >= 0.0 and f < math.inf):
                continue
            if r <= 1.0:
                if f > SLACK_FORCE * ce.F_max:
                    return SEE_DECREASING, f, l_see, slack, 0.0
            elif f < prev - MONOTONE_RTOL * prev:
                return SEE_DECREASING, f, l_see, slack, 0.0
            prev = f
    if HAS_DAMPING:
        dmax, R = ser_damping(ce, ps)
        if R > -math.inf and R < math.inf and not (R >= 0.0 and R <= 1.0):
            return SDE_DECREASING, R, 0.0, 0.0, 0.0
        return OK, 0.0, 0.0, 0.0, 0.0
    scale = ce.l_opt * ce.B_rel0
    for fcp in (0.0, ce.F_max):
        prev = -math.inf
        for r in CONTRACT_DV:
            dv = r * scale
            f = ser_sde_force(dv, fcp, ce, ps)
            if not (f > -math.inf and f < math.inf):
                continue
            if f < prev - MONOTONE_RTOL * abs(prev):
                return SDE_DECREASING, f, dv, fcp, 0.0
            prev = f
    return OK, 0.0, 0.0, 0.0, 0.0


def activation_contract(ce, pa):
    """The activation at rest: d(state)/dt at the initial state with σ = 0 is zero (within
    REST_RTOL of the rates with σ = 1). Returns (status, value, index, rate, 0.0): OK, or
    NOT_AT_REST with the derivative of state ``index`` and the largest rate with σ = 1."""
    x0 = act_initial_state(pa)
    d0 = act_derivative(x0, 0.0, ce.l_opt, ce, pa)
    d1 = act_derivative(x0, 1.0, ce.l_opt, ce, pa)
    scale = 0.0
    for i in range(len(d1)):
        if abs(d1[i]) > scale:
            scale = abs(d1[i])
    for i in range(len(d0)):
        if d0[i] > -math.inf and d0[i] < math.inf and abs(d0[i]) > REST_RTOL * scale:
            return NOT_AT_REST, d0[i], float(i), scale, 0.0
    return OK, 0.0, 0.0, 0.0, 0.0


def plugin_contract(ce, pa, pe, ps):
    """The three role contracts at the parameter values of an ICE (its start): (status, value)
    of the first violation, or (OK, 0.0)."""
    st, bad, a, b, c = activation_contract(ce, pa)
    if st != OK:
        return st, bad
    st, bad, a, b, c = eccentric_contract(ce, pe)
    if st != OK:
        return st, bad
    st, bad, a, b, c = series_contract(ce, ps)
    return st, bad
