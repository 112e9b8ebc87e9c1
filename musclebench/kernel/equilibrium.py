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
clamped.
"""
import math

# Velocities beyond this many optimal lengths per second count as "no finite root".
V_LIMIT = 1.0e6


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
    (its law, or its declared hyperbola) for v > 0. Returns (force, status)."""
    qf = q * fi
    if v <= 0.0:
        return ce.F_max * ((qf + A) / (1.0 - v / (ce.l_opt * B)) - A), OK
    if HAS_HYPERBOLA:
        Ae, Be = ecc_hyperbola(q, fi, A, B, ce, pe)
        f = ce.F_max * ((qf + Ae) / (1.0 - v / (ce.l_opt * Be)) - Ae)
    else:
        f = ce.F_max * ecc_force(v, q, fi, A, B, ce, pe)
    if not (f >= 0.0 and f < math.inf):
        return f, BAD_ECCENTRIC
    return f, OK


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
            return d * u, fce, fsde, OK, 0.0
        u_prev = u
        h_prev = hu
        u = un
    return d * u, fce, fsde, OK, 0.0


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
        if not (Ae > -math.inf and Ae < math.inf and Be > -math.inf and Be < math.inf):
            return 0.0, Ae, fpee, fsee, 0.0, BAD_ECCENTRIC, Ae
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
