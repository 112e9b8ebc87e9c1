"""Compiled (numba) ICE kernel for the built-in sub-models.

This is the fast path of :func:`musclebench.simulate.simulate_ice`. It implements exactly the
Python laws of the built-in plugins (the tests compare both paths on all twelve combinations);
a combination containing any plugin without a ``kernel`` id runs on the plain-Python path instead.

Integration: Dormand–Prince 5(4) with step-size control and its quartic dense output
(Dormand & Prince 1980; Shampine 1986), piecewise between switching times so that no step
crosses a discontinuity of the stimulation. The CE velocity at every stage comes from the force
equilibrium (MODEL.md §5): closed forms for hyperbolic branches, a bracketed Newton iteration for
the exponential branch with damping.

Compiled code is cached on disk by numba (``cache=True``), so only the first call in a fresh
environment pays for compilation (about 10 s). The element laws and the velocity solve are
inlined into the right-hand side (``inline="always"``): numba's call overhead otherwise
dominated, and inlining halves the time per ICE (benchmarks/README.md).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# Variant ids: plugins name one of these as their ``kernel``.
ACT_HATZE = 0
ACT_ZAJAC = 1
ECC_HYPERBOLA = 0
ECC_EXPONENTIAL = 1
SER_FORCE_DAMPED = 0
SER_CONSTANT_DAMPED = 1
SER_UNDAMPED = 2

# Status codes returned by the kernel.
OK = 0
ILL_POSED = 1
NO_EQUILIBRIUM = 2
STEP_FAILURE = 3
STEP_BUDGET = 4

# Core parameter layout (field order of musclebench.model.elements.CEParameters).
_FMAX, _LOPT, _DWD, _NUD, _DWA, _NUA, _A0, _B0, _LP0, _NUP, _FP = range(11)

# Output rows.
ROWS = ("F_MTC", "l_CE", "v_CE", "q", "F_CE", "F_PEE", "F_SEE", "F_SDE", "state")

# Dormand–Prince 5(4) tableau and dense-output matrix.
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1 / 5, 0.0, 0.0, 0.0, 0.0],
    [3 / 40, 9 / 40, 0.0, 0.0, 0.0],
    [44 / 45, -56 / 15, 32 / 9, 0.0, 0.0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0.0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
])
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])


@njit(cache=True, inline="always")
def _pw(x, n):
    """x**n for x >= 0, with the common exponents of the presets done without ``pow``."""
    if n == 2.0:
        return x * x
    if n == 3.0:
        return x * x * x
    if n == 4.0:
        y = x * x
        return y * y
    if n == 2.5:
        return x * x * math.sqrt(x)
    if n == 1.5:
        return x * math.sqrt(x)
    return x ** n


@njit(cache=True, inline="always")
def _fisom(l, c):
    x = l / c[_LOPT] - 1.0
    if x >= 0.0:
        return math.exp(-_pw(abs(x / c[_DWD]), c[_NUD]))
    return math.exp(-_pw(abs(x / c[_DWA]), c[_NUA]))


@njit(cache=True, inline="always")
def _fpee(l, c):
    l0 = c[_LP0] * c[_LOPT]
    if l <= l0:
        return 0.0
    k = c[_FP] * c[_FMAX] / _pw(c[_LOPT] * (c[_DWD] + 1.0 - c[_LP0]), c[_NUP])
    return k * _pw(l - l0, c[_NUP])


@njit(cache=True, inline="always")
def _fsee(lsee, s):
    l0 = s[0]
    if lsee <= l0:
        return 0.0
    lnll = (1.0 + s[1]) * l0
    if lsee < lnll:
        nu = s[1] / s[2]
        return s[3] * _pw((lsee - l0) / (s[1] * l0), nu)
    return s[3] + s[3] / (s[2] * l0) * (lsee - lnll)


@njit(cache=True, inline="always")
def _activity(ak, x, l, c, a):
    if ak == ACT_HATZE:
        rel = l / c[_LOPT]
        rho = a[1] * a[2] * (a[3] - 1.0) / (a[3] - rel) * rel
        g = _pw(rho * max(x, 0.0), a[4])
        return (a[5] + g) / (1.0 + g)
    return x


@njit(cache=True, inline="always")
def _act_deriv(ak, x, sigma, a):
    if ak == ACT_HATZE:
        return a[0] * (sigma - x)
    dq = x - a[0]
    return (sigma - sigma * (1.0 - a[2]) * dq - a[2] * dq) / a[1]


@njit(cache=True, inline="always")
def _act_initial(ak, a):
    if ak == ACT_HATZE:
        return 0.0
    return a[0]


@njit(cache=True, inline="always")
def _damping(sk, s, c):
    if sk == SER_UNDAMPED:
        return 0.0, 1.0
    dmax = s[4] * c[_FMAX] * c[_A0] / (c[_LOPT] * c[_B0])
    if sk == SER_CONSTANT_DAMPED:
        return dmax, 1.0
    return dmax, s[5]


@njit(cache=True, inline="always")
def _hyperbola_root(A, B, sign, qf, fsee, fpee, fmax, lopt, dmax, R):
    """CE velocity on a Hill hyperbola (A, B) balancing SEE+SDE; sign -1 concentric, +1 eccentric.
    Returns (v, ok)."""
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


@njit(cache=True, inline="always")
def _exp_force(v, qf, fe, ve, fmax):
    ex = math.exp(-v / ve)
    return fmax * qf * (fe - (fe - 1.0) * ex), fmax * qf * (fe - 1.0) / ve * ex


@njit(cache=True, inline="always")
def _velocity(ek, sk, l, q, lmtc, c, e, s, guess):
    """Solve the force equilibrium for v_CE (v_MTC = 0); ``guess`` (a nearby velocity, or 0)
    starts the Newton iteration of the exponential branch.
    Returns v, F_CE, F_PEE, F_SEE, F_SDE, ok."""
    fmax = c[_FMAX]
    lopt = c[_LOPT]
    fi = _fisom(l, c)
    qf = q * fi
    fpee = _fpee(l, c)
    fsee = _fsee(lmtc - l, s)
    la = 1.0 if l < lopt else fi
    A = la * c[_A0] * (1.0 + 3.0 * q) / 4.0
    B = c[_B0] * (3.0 + 4.0 * q) / 7.0
    dmax, R = _damping(sk, s, c)
    ok = True
    if fsee - fpee <= fmax * qf:
        v, ok = _hyperbola_root(A, B, -1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
        fce = fmax * ((qf + A) / (1.0 - v / (lopt * B)) - A)
    elif ek == ECC_HYPERBOLA:
        Se = e[0]
        Fe = e[1]
        Ae = -Fe * qf
        Be = qf * (1.0 - Fe) / (qf + A) * B / Se
        v, ok = _hyperbola_root(Ae, Be, 1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
        fce = fmax * ((qf + Ae) / (1.0 - v / (lopt * Be)) - Ae)
    else:
        Se = e[0]
        Fe = e[1]
        ve = qf * (Fe - 1.0) * lopt * B / (Se * (qf + A))
        have_f = False
        if dmax == 0.0:
            ft = (fsee - fpee) / (fmax * qf)
            if ft >= Fe:
                ok = False
                v = 0.0
            else:
                v = -ve * math.log((Fe - ft) / (Fe - 1.0))
        else:
            # g(v) = fsee + fsde(v) - fce(v) - fpee is strictly decreasing, g(0) > 0: safeguarded
            # Newton from the hyperbolic branch with the same S_e and F_e (usually 2-4 steps).
            Ae = -Fe * qf
            Be = qf * (1.0 - Fe) / (qf + A) * B / Se
            if guess > 0.0:
                v = guess
            else:
                v, ok_guess = _hyperbola_root(Ae, Be, 1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
                if not ok_guess or not v > 0.0:
                    v = ve
            lo = 0.0
            hi = math.inf
            f = 0.0
            for _ in range(200):
                f, df = _exp_force(v, qf, Fe, ve, fmax)
                damp = dmax * ((1.0 - R) * (f + fpee) / fmax + R)
                g = fsee - damp * v - f - fpee
                if abs(g) <= 1e-13 * (fsee + fpee + fmax):
                    have_f = True
                    break
                if g > 0.0:
                    lo = v
                else:
                    hi = v
                dg = -damp - dmax * (1.0 - R) / fmax * df * v - df
                vn = v - g / dg
                if not (lo < vn < hi):
                    vn = 0.5 * (lo + hi) if hi < math.inf else 2.0 * lo + ve
                if abs(vn - v) <= 1e-12 * abs(v) + 1e-16:
                    v = vn
                    break
                v = vn
        if have_f:
            fce = f
        else:
            fce, _d = _exp_force(v, qf, Fe, ve, fmax)
    fsde = -dmax * ((1.0 - R) * (fce + fpee) / fmax + R) * v
    return v, fce, fpee, fsee, fsde, ok


@njit(cache=True)
def _rhs(ak, ek, sk, l, x, sigma, lmtc, c, a, e, s, guess):
    if not l > 0.0:
        # A trial stage at l_CE <= 0 is not physical (F_isom underflows to 0 there and the
        # eccentric hyperbola degenerates, B_rel,e = 0): reject the step, as for a stage
        # beyond the eccentric asymptote.
        return 0.0, 0.0, False
    q = _activity(ak, x, l, c, a)
    v, fce, fpee, fsee, fsde, ok = _velocity(ek, sk, l, q, lmtc, c, e, s, guess)
    return v, _act_deriv(ak, x, sigma, a), ok


@njit(cache=True)
def _initial_length(ak, lmtc, c, a, s):
    """Static equilibrium F_SEE(ℓ_MTC − ℓ_CE) = F_max q0 F_isom(ℓ_CE) + F_PEE(ℓ_CE) by bisection."""
    x0 = _act_initial(ak, a)
    hi = lmtc - s[0]
    lo = 1e-9 * c[_LOPT]
    if hi <= lo:
        return -1.0
    q_lo = _activity(ak, x0, lo, c, a)
    h_lo = _fsee(lmtc - lo, s) - c[_FMAX] * q_lo * _fisom(lo, c) - _fpee(lo, c)
    if h_lo <= 0.0:
        return -1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid == lo or mid == hi:
            break
        q = _activity(ak, x0, mid, c, a)
        h = _fsee(lmtc - mid, s) - c[_FMAX] * q * _fisom(mid, c) - _fpee(mid, c)
        if h > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@njit(cache=True)
def simulate_kernel(ak, ek, sk, c, a, e, s, lmtc, t_on, t_off, t_end, times,
                    rtol, atol_l, atol_x, max_steps, out):
    """Integrate one ICE and fill ``out`` (len(ROWS) × len(times)).

    Returns (status, t_fail, l_fail, q_fail, n_steps).
    """
    n = times.shape[0]
    ls = np.empty(n)
    xs = np.empty(n)
    l = _initial_length(ak, lmtc, c, a, s)
    x = _act_initial(ak, a)
    if l < 0.0:
        return NO_EQUILIBRIUM, 0.0, 0.0, 0.0, 0
    bounds = np.array([0.0, t_on, t_off, t_end])
    K = np.empty((7, 2))
    j = 0
    while j < n and times[j] <= 0.0:
        ls[j] = l
        xs[j] = x
        j += 1
    n_steps = 0
    for seg in range(3):
        t0 = bounds[seg]
        t1 = bounds[seg + 1]
        if t1 <= t0:
            continue
        sigma = 1.0 if seg == 1 else 0.0
        t = t0
        v0, dx0, ok = _rhs(ak, ek, sk, l, x, sigma, lmtc, c, a, e, s, 0.0)
        if not ok:
            return ILL_POSED, t, l, _activity(ak, x, l, c, a), n_steps
        K[0, 0] = v0
        K[0, 1] = dx0
        h = min(1e-5, t1 - t0)
        while t < t1:
            if t + h >= t1 or t1 - (t + h) < 1e-12:
                h = t1 - t
            # stages
            failed = False
            for st in range(1, 6):
                dl = 0.0
                dx = 0.0
                for r in range(st):
                    dl += _A[st, r] * K[r, 0]
                    dx += _A[st, r] * K[r, 1]
                kv, kx, ok = _rhs(ak, ek, sk, l + h * dl, x + h * dx, sigma, lmtc, c, a, e, s,
                                  K[st - 1, 0])
                if not ok:
                    failed = True
                    break
                K[st, 0] = kv
                K[st, 1] = kx
            if not failed:
                dl = 0.0
                dx = 0.0
                for r in range(6):
                    dl += _B[r] * K[r, 0]
                    dx += _B[r] * K[r, 1]
                ln = l + h * dl
                xn = x + h * dx
                kv, kx, ok = _rhs(ak, ek, sk, ln, xn, sigma, lmtc, c, a, e, s, K[5, 0])
                if not ok:
                    failed = True
            if failed:
                if h < 1e-12:
                    return ILL_POSED, t, l, _activity(ak, x, l, c, a), n_steps
                h *= 0.25
                continue
            K[6, 0] = kv
            K[6, 1] = kx
            el = 0.0
            ex = 0.0
            for r in range(7):
                el += _E[r] * K[r, 0]
                ex += _E[r] * K[r, 1]
            el *= h / (atol_l + rtol * max(abs(l), abs(ln)))
            ex *= h / (atol_x + rtol * max(abs(x), abs(xn)))
            err = math.sqrt(0.5 * (el * el + ex * ex))
            if err <= 1.0:
                t_new = t + h if t + h < t1 else t1
                # dense output for samples in (t, t_new]
                while j < n and times[j] <= t_new:
                    th = (times[j] - t) / h
                    p1 = th
                    p2 = th * th
                    p3 = p2 * th
                    p4 = p3 * th
                    ql = 0.0
                    qx = 0.0
                    for r in range(7):
                        w = _P[r, 0] * p1 + _P[r, 1] * p2 + _P[r, 2] * p3 + _P[r, 3] * p4
                        ql += K[r, 0] * w
                        qx += K[r, 1] * w
                    ls[j] = l + h * ql
                    xs[j] = x + h * qx
                    j += 1
                t = t_new
                l = ln
                x = xn
                K[0, 0] = K[6, 0]
                K[0, 1] = K[6, 1]
                n_steps += 1
                fac = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** -0.2)
                h *= fac
            else:
                h *= max(0.2, 0.9 * err ** -0.2)
            if h < 1e-14:
                return STEP_FAILURE, t, l, _activity(ak, x, l, c, a), n_steps
            if n_steps >= max_steps:
                return STEP_BUDGET, t, l, _activity(ak, x, l, c, a), n_steps
    while j < n:  # samples beyond t_end cannot happen (checked by the caller)
        ls[j] = l
        xs[j] = x
        j += 1
    v = 0.0
    for i in range(n):
        q = _activity(ak, xs[i], ls[i], c, a)
        v, fce, fpee, fsee, fsde, ok = _velocity(ek, sk, ls[i], q, lmtc, c, e, s, v)
        if not ok:
            return ILL_POSED, times[i], ls[i], q, n_steps
        out[0, i] = fsee + fsde
        out[1, i] = ls[i]
        out[2, i] = v
        out[3, i] = q
        out[4, i] = fce
        out[5, i] = fpee
        out[6, i] = fsee
        out[7, i] = fsde
        out[8, i] = xs[i]
    return OK, 0.0, 0.0, 0.0, n_steps
