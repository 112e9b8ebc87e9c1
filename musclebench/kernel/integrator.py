"""Integration of one ICE: explicit Dormand–Prince 5(4) with automatic switch to a stiff
Radau method, dense output at the sample times, and the output assembly.

Compiled once for every combination (numba, cached on disk): a combination enters only through
its address table ``T`` and layout ``L`` (:mod:`musclebench.kernel.abi`), which the template
functions (:mod:`musclebench.kernel.template`) it calls — ``rhs`` (dy/dt and the CE velocity),
``outputs`` (every output at a state), ``initial`` (the static equilibrium at rest) and
``activity`` — pass on to the sub-models' compiled laws, over the state y = (ℓ_CE, activation
states...). Nothing here names a sub-model.

- **Explicit method**: Dormand & Prince (1980) 5(4) with step-size control and its quartic
  dense output (Shampine 1986), integrated piecewise between the switching times so that no step
  crosses a discontinuity of the stimulation. A trial stage without force equilibrium (beyond
  the eccentric asymptote of an undamped model) rejects the step.
- **Stiffness switch**: the test of Hairer & Wanner (DOPRI5: h·‖Δf‖/‖Δy‖ > 3.25 on 15 accepted
  steps out of a run) detects steps limited by stability rather than accuracy — undamped series
  elements near the eccentric asymptote (docs/model.md §5). The rest of that segment is then
  integrated by the L-stable 3-stage Radau IIA method of order 5 (Hairer & Wanner 1996) with
  simplified Newton iterations, a finite-difference Jacobian at every step, the embedded
  error estimate and the collocation polynomial as dense output. (Linearly implicit Rosenbrock
  methods were tried: the velocity is so nonlinear in ℓ_CE there that they needed 10⁴–10⁵
  steps, against 10²–10³ for Radau.)
"""
import math

import numpy as np
from numba import types as nt

from .jit import array_ptr, njit, offset
from .template import (
    activity, initial, outputs, rhs, sensitivity_force, sensitivity_initial, sensitivity_rhs,
    tangent_seeds, workspace_rows,
)
from .status import (
    ILL_POSED, INFO_L, INFO_Q, INFO_RHS, INFO_SIZE, INFO_STEPS, INFO_STIFF_STEPS, INFO_T,
    INFO_VALUE, LAW_RAISED, OK, SENS_STIFF, STEP_BUDGET, STEP_FAILURE,
)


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

# Radau IIA, 3 stages, order 5 (Hairer & Wanner 1996, Solving ODEs II, §IV.8): the
# collocation tableau, the order-3 embedded error estimate and the cubic collocation
# polynomial of the dense output (the constants of scipy.integrate.Radau).
_S6 = math.sqrt(6.0)
_RC = np.array([(4.0 - _S6) / 10.0, (4.0 + _S6) / 10.0, 1.0])
_RA = np.array([
    [(88.0 - 7.0 * _S6) / 360.0, (296.0 - 169.0 * _S6) / 1800.0, (-2.0 + 3.0 * _S6) / 225.0],
    [(296.0 + 169.0 * _S6) / 1800.0, (88.0 + 7.0 * _S6) / 360.0, (-2.0 - 3.0 * _S6) / 225.0],
    [(16.0 - _S6) / 36.0, (16.0 + _S6) / 36.0, 1.0 / 9.0],
])
_RE = np.array([-13.0 - 7.0 * _S6, -13.0 + 7.0 * _S6, -1.0]) / 3.0
_RMU = 3.0 + 3.0 ** (2.0 / 3.0) - 3.0 ** (1.0 / 3.0)
_RP = np.array([
    [13.0 / 3.0 + 7.0 * _S6 / 3.0, -23.0 / 3.0 - 22.0 * _S6 / 3.0, 10.0 / 3.0 + 5.0 * _S6],
    [13.0 / 3.0 - 7.0 * _S6 / 3.0, -23.0 / 3.0 + 22.0 * _S6 / 3.0, 10.0 / 3.0 - 5.0 * _S6],
    [1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0],
])
_NEWTON_MAXITER = 6

# Stiffness detection (Hairer & Wanner, DOPRI5)
_STIFF_HLAMB = 3.25
_STIFF_COUNT = 15
_NONSTIFF_RESET = 6


@njit(cache=True)
def _fail(info, status, t, y, value, T, L, p, scr):
    """Record where the run stopped: ``t`` and ``y`` are the time and the state at which the
    failing evaluation was made (a trial stage, not the start of its step)."""
    info[INFO_T] = t
    info[INFO_L] = y[0]
    q = math.nan
    if y[0] > 0.0:
        q = activity(T, L, array_ptr(y), p, scr)
    info[INFO_Q] = q
    info[INFO_VALUE] = value
    return status


@njit(cache=True)
def _norm(err, y0, y1, rtol, atol):
    s = 0.0
    for i in range(err.shape[0]):
        sc = atol[i] + rtol * max(abs(y0[i]), abs(y1[i]))
        s += (err[i] / sc) ** 2
    return math.sqrt(s / err.shape[0])


@njit(cache=True)
def _lu(M, piv):
    """In-place LU factorisation with partial pivoting of a small dense matrix; False if
    singular."""
    n = M.shape[0]
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        piv[k] = p
        if M[p, k] == 0.0:
            return False
        if p != k:
            for j in range(n):
                tmp = M[k, j]
                M[k, j] = M[p, j]
                M[p, j] = tmp
        for i in range(k + 1, n):
            M[i, k] /= M[k, k]
            for j in range(k + 1, n):
                M[i, j] -= M[i, k] * M[k, j]
    return True


@njit(cache=True)
def _lu_solve(M, piv, b):
    n = M.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        for j in range(i):
            b[i] -= M[i, j] * b[j]
    for i in range(n - 1, -1, -1):
        for j in range(i + 1, n):
            b[i] -= M[i, j] * b[j]
        b[i] /= M[i, i]


@njit(cache=True)
def _jacobian(y, f0, sigma, lmtc, T, L, p, res, scr, atol, v, J, yt, ft, info):
    """Forward-difference Jacobian of the right-hand side at y (f0 = f(y)); a perturbation
    without force equilibrium is taken backwards. Returns the status."""
    ny = y.shape[0]
    for k in range(ny):
        dk = 1.49e-8 * max(abs(y[k]), 1e3 * atol[k])
        for i in range(ny):
            yt[i] = y[i]
        yt[k] = y[k] + dk
        st = rhs(T, L, array_ptr(yt), sigma, lmtc, p, v, array_ptr(ft), array_ptr(res), scr)
        info[INFO_RHS] += 1
        if st == ILL_POSED:
            dk = -dk
            yt[k] = y[k] + dk
            st = rhs(T, L, array_ptr(yt), sigma, lmtc, p, v, array_ptr(ft), array_ptr(res), scr)
            info[INFO_RHS] += 1
        if st != OK:
            return st
        for i in range(ny):
            J[i, k] = (ft[i] - f0[i]) / dk
    return OK


@njit(cache=True)
def radau_segment(t, t1, y, f0, sigma, lmtc, T, L, p, scr, rtol, atol, max_steps, times,
                  ys, vs, j, info, h, S, Ss, W, ldw, R, nd):
    """Integrate from t to t1 (same stimulation) with the 3-stage Radau IIA method; ``f0`` =
    f(y). Simplified Newton iterations on the collocation system (3·ny unknowns, Jacobian
    recomputed every step) handle the strong nonlinearity near the eccentric asymptote, where
    linearly implicit (Rosenbrock) methods need tiny steps. Updates y in place. Returns
    (status, j).

    With nd > 0 directions, the sensitivities S (ny × nd, row-major; updated in place, dense
    output to Ss) are integrated by the same Radau IIA method (staggered direct method): after
    each accepted step, the collocation system of the linear sensitivity equations
    S' = f_y S + f_θ at the step's final stage states is solved exactly (one LU of
    I − h (A_ab f_y(Y_b)) for all directions), f_y and f_θ from the tangents of the laws
    (:func:`~musclebench.kernel.template.sensitivity_rhs` along unit vectors: no
    differences). The step size follows the state's error alone. SENS_STIFF if a stage cannot
    be evaluated or that matrix is singular (the caller falls back to differences of ICEs)."""
    res = np.empty(2)
    ny = y.shape[0]
    m = 3 * ny
    n = times.shape[0]
    nm = ny * nd
    Ya = np.empty((3, ny))
    va = np.empty(3)
    ZS = np.zeros((3, max(nm, 1)))
    GS = np.empty((3, max(nm, 1)))
    G0 = np.empty(max(nm, 1))
    Xs = np.empty(max(nm, 1))
    QS = np.empty((max(nm, 1), 3))
    Jb = np.empty((3, ny, ny))
    Ms = np.empty((m, m))
    pivs = np.empty(m, dtype=np.int64)
    dS = np.empty(m)
    Wp = array_ptr(W)
    Rp = array_ptr(R)
    J = np.empty((ny, ny))
    M = np.empty((m, m))
    piv = np.empty(m, dtype=np.int64)
    Me = np.empty((ny, ny))
    pive = np.empty(ny, dtype=np.int64)
    Z = np.zeros((3, ny))
    F = np.empty((3, ny))
    dZ = np.empty(m)
    yt = np.empty(ny)
    ft = np.empty(ny)
    fn = np.empty(ny)
    yn = np.empty(ny)
    err = np.empty(ny)
    scale = np.empty(ny)
    newton_tol = max(10.0 * 2.220446049250313e-16 / rtol, min(0.03, math.sqrt(rtol)))
    Q = np.empty((ny, 3))  # collocation polynomial of the last accepted step
    y_old = np.empty(ny)
    h_old = 0.0
    v = f0[0]
    have_jac = False
    rejected = False
    while t < t1:
        if t + h >= t1 or t1 - (t + h) < 1e-12:
            h = t1 - t
        if h < 1e-14:
            return _fail(info, STEP_FAILURE, t, y, 0.0, T, L, p, scr), j
        if not have_jac:
            st = _jacobian(y, f0, sigma, lmtc, T, L, p, res, scr, atol, v, J, yt, ft, info)
            if st != OK:  # at the perturbed state yt
                return _fail(info, st, t, yt, res[1], T, L, p, scr), j
            have_jac = True
        # Newton matrix I - h (A ⊗ J) and the error-estimate matrix MU/h I - J
        for a in range(3):
            for b in range(3):
                for i in range(ny):
                    for k in range(ny):
                        M[a * ny + i, b * ny + k] = -h * _RA[a, b] * J[i, k]
        for i in range(m):
            M[i, i] += 1.0
        for i in range(ny):
            for k in range(ny):
                Me[i, k] = -J[i, k]
            Me[i, i] += _RMU / h
            scale[i] = atol[i] + rtol * abs(y[i])
        if not (_lu(M, piv) and _lu(Me, pive)):
            h *= 0.5
            continue
        # start Newton from the previous step's collocation polynomial, extrapolated
        for a in range(3):
            x = 1.0 + _RC[a] * h / h_old if h_old > 0.0 else 0.0
            for i in range(ny):
                if h_old > 0.0:
                    Z[a, i] = (y_old[i] + Q[i, 0] * x + Q[i, 1] * x * x + Q[i, 2] * x * x * x
                               - y[i])
                else:
                    Z[a, i] = 0.0
        converged = False
        failed = False
        dz_old = -1.0
        for it in range(_NEWTON_MAXITER):
            for a in range(3):
                for i in range(ny):
                    yt[i] = y[i] + Z[a, i]
                st = rhs(T, L, array_ptr(yt), sigma, lmtc, p, v, array_ptr(ft), array_ptr(res), scr)
                info[INFO_RHS] += 1
                if st == ILL_POSED:
                    failed = True
                    break
                if st != OK:
                    return _fail(info, st, t + _RC[a] * h, yt, res[1], T, L, p, scr), j
                for i in range(ny):
                    F[a, i] = ft[i]
            if failed:
                break
            for a in range(3):
                for i in range(ny):
                    acc = 0.0
                    for b in range(3):
                        acc += _RA[a, b] * F[b, i]
                    dZ[a * ny + i] = -(Z[a, i] - h * acc)
            _lu_solve(M, piv, dZ)
            dz = 0.0
            for a in range(3):
                for i in range(ny):
                    Z[a, i] += dZ[a * ny + i]
                    dz += (dZ[a * ny + i] / scale[i]) ** 2
            dz = math.sqrt(dz / m)
            if dz_old > 0.0:
                rate = dz / dz_old
                if rate >= 1.0 or rate ** (_NEWTON_MAXITER - it) / (1.0 - rate) * dz > newton_tol:
                    break
                if rate / (1.0 - rate) * dz < newton_tol:
                    converged = True
                    break
            if dz == 0.0:
                converged = True
                break
            dz_old = dz
        if not converged:
            h *= 0.5
            rejected = True
            continue
        # embedded error estimate, filtered through (MU/h I - J)^-1
        for i in range(ny):
            acc = 0.0
            for a in range(3):
                acc += _RE[a] * Z[a, i]
            yn[i] = y[i] + Z[2, i]
            err[i] = f0[i] + acc / h
        _lu_solve(Me, pive, err)
        e = _norm(err, y, yn, rtol, atol)
        if e > 1.0 and rejected:
            for i in range(ny):
                yt[i] = y[i] + err[i]
            st = rhs(T, L, array_ptr(yt), sigma, lmtc, p, v, array_ptr(ft), array_ptr(res), scr)
            info[INFO_RHS] += 1
            if st == LAW_RAISED:
                return _fail(info, st, t + h, yt, res[1], T, L, p, scr), j
            if st == OK:
                for i in range(ny):
                    acc = 0.0
                    for a in range(3):
                        acc += _RE[a] * Z[a, i]
                    err[i] = ft[i] + acc / h
                _lu_solve(Me, pive, err)
                e = _norm(err, y, yn, rtol, atol)
        safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + it + 1)
        if not e <= 1.0:
            h *= max(0.2, safety * e ** -0.25) if e < math.inf else 0.2
            rejected = True
            continue
        st = rhs(T, L, array_ptr(yn), sigma, lmtc, p, v, array_ptr(fn), array_ptr(res), scr)
        info[INFO_RHS] += 1
        if st == ILL_POSED:
            h *= 0.5
            rejected = True
            continue
        if st != OK:
            return _fail(info, st, t + h, yn, res[1], T, L, p, scr), j
        if nd > 0:
            # the sensitivities' stages ZS_a = h Σ_b A_ab g_b(S + ZS_b), g_b(X) = f_y(Y_b) X +
            # f_θ(Y_b), linear in X: f_y(Y_b) from the tangents along unit vectors (exact, no
            # differences), then one LU of I − h (A_ab f_y(Y_b)) for every direction
            for a in range(3):
                for i in range(ny):
                    Ya[a, i] = y[i] + Z[a, i]
                st = rhs(T, L, array_ptr(Ya[a]), sigma, lmtc, p, F[a, 0], array_ptr(ft),
                         array_ptr(res), scr)
                info[INFO_RHS] += 1
                if st != OK:
                    return SENS_STIFF, j
                va[a] = res[0]
                for k in range(nm):
                    Xs[k] = 0.0
                st = sensitivity_rhs(T, L, array_ptr(Ya[a]), va[a], sigma, lmtc, p,
                                     array_ptr(Xs), nd, Wp, ldw, Rp, scr, array_ptr(G0))
                if st != OK:
                    return _fail(info, st, t + _RC[a] * h, Ya[a], 0.0, T, L, p, scr), j
                for i in range(ny):
                    for k in range(nm):
                        Xs[k] = 0.0
                    for c in range(nd):
                        Xs[i * nd + c] = 1.0
                    st = sensitivity_rhs(T, L, array_ptr(Ya[a]), va[a], sigma, lmtc, p,
                                         array_ptr(Xs), nd, Wp, ldw, Rp, scr, array_ptr(GS[a]))
                    if st != OK:
                        return _fail(info, st, t + _RC[a] * h, Ya[a], 0.0, T, L, p, scr), j
                    for r in range(ny):
                        Jb[a, r, i] = GS[a, r * nd] - G0[r * nd]
                for k in range(nm):
                    Xs[k] = S[k]
                st = sensitivity_rhs(T, L, array_ptr(Ya[a]), va[a], sigma, lmtc, p,
                                     array_ptr(Xs), nd, Wp, ldw, Rp, scr, array_ptr(GS[a]))
                if st != OK:
                    return _fail(info, st, t + _RC[a] * h, Ya[a], 0.0, T, L, p, scr), j
            for a in range(3):
                for b in range(3):
                    for i in range(ny):
                        for k in range(ny):
                            Ms[a * ny + i, b * ny + k] = -h * _RA[a, b] * Jb[b, i, k]
            for i in range(m):
                Ms[i, i] += 1.0
            if not _lu(Ms, pivs):
                return SENS_STIFF, j
            for c in range(nd):
                for a in range(3):
                    for i in range(ny):
                        acc = 0.0
                        for b in range(3):
                            acc += _RA[a, b] * GS[b, i * nd + c]
                        dS[a * ny + i] = h * acc
                _lu_solve(Ms, pivs, dS)
                for a in range(3):
                    for i in range(ny):
                        ZS[a, i * nd + c] = dS[a * ny + i]
        t_new = t + h if t + h < t1 else t1
        if nd > 0:
            for k in range(nm):
                for r in range(3):
                    acc = 0.0
                    for a in range(3):
                        acc += ZS[a, k] * _RP[a, r]
                    QS[k, r] = acc
        # dense output: the collocation polynomial y + Q [x, x^2, x^3], Q = Z^T P
        for i in range(ny):
            for k in range(3):
                acc = 0.0
                for a in range(3):
                    acc += Z[a, i] * _RP[a, k]
                Q[i, k] = acc
        while j < n and times[j] <= t_new:
            x = (times[j] - t) / h
            for i in range(ny):
                ys[j, i] = y[i] + Q[i, 0] * x + Q[i, 1] * x * x + Q[i, 2] * x * x * x
            vs[j] = (Q[0, 0] + 2.0 * Q[0, 1] * x + 3.0 * Q[0, 2] * x * x) / h
            for k in range(nm):
                Ss[j, k] = S[k] + QS[k, 0] * x + QS[k, 1] * x * x + QS[k, 2] * x * x * x
            j += 1
        for k in range(nm):
            S[k] += ZS[2, k]
        t = t_new
        h_old = h
        for i in range(ny):
            y_old[i] = y[i]
            y[i] = yn[i]
            f0[i] = fn[i]
        v = res[0]
        have_jac = False
        rejected = False
        info[INFO_STEPS] += 1
        info[INFO_STIFF_STEPS] += 1
        if info[INFO_STEPS] >= max_steps:
            return _fail(info, STEP_BUDGET, t, y, 0.0, T, L, p, scr), j
        h *= min(10.0, safety * e ** -0.25) if e > 0.0 else 10.0
    return OK, j


@njit(cache=True)
def dp5_segment(t0, t1, y, sigma, lmtc, T, L, p, scr, rtol, atol, max_steps, times, ys,
                vs, j, info, S, Ss, W, ldw, R, M):
    """Integrate from t0 to t1 with constant stimulation σ, switching to the Radau method
    if the steps become stability-limited. Updates y in place. Returns (status, j).

    With M > 0 directions, the state's sensitivities S (ny × M, row-major; updated in place)
    are integrated with the same stages (forward sensitivity equations: their right-hand side
    is the tangent of the state's, :func:`musclebench.kernel.template.sensitivity_rhs`) and
    their dense output goes to Ss; the step size follows the state's error alone. A segment
    that turns stiff goes on with :func:`radau_segment`, sensitivities included."""
    res = np.empty(2)
    ny = y.shape[0]
    n = times.shape[0]
    nm = ny * M
    KS = np.empty((7, nm))
    Sst = np.empty(nm)
    Sn = np.empty(nm)
    Wp = array_ptr(W)
    Rp = array_ptr(R)
    K = np.empty((7, ny))
    ystage = np.empty(ny)
    y6 = np.empty(ny)
    yn = np.empty(ny)
    err = np.empty(ny)
    k0 = np.empty(ny)
    st = rhs(T, L, array_ptr(y), sigma, lmtc, p, 0.0, array_ptr(k0), array_ptr(res), scr)
    bad = res[1]
    info[INFO_RHS] += 1
    if st != OK:
        return _fail(info, st, t0, y, bad, T, L, p, scr), j
    for i in range(ny):
        K[0, i] = k0[i]
    if M > 0:
        st = sensitivity_rhs(T, L, array_ptr(y), res[0], sigma, lmtc, p, array_ptr(S), M, Wp,
                             ldw, Rp, scr, array_ptr(KS[0]))
        if st != OK:
            return _fail(info, st, t0, y, 0.0, T, L, p, scr), j
    t = t0
    h = min(1e-5, t1 - t0)
    stiff_count = 0
    nonstiff_count = 0
    while t < t1:
        if t + h >= t1 or t1 - (t + h) < 1e-12:
            h = t1 - t
        failed = False
        for s in range(1, 6):
            for i in range(ny):
                acc = 0.0
                for r in range(s):
                    acc += _A[s, r] * K[r, i]
                ystage[i] = y[i] + h * acc
            # the velocity solve starts from v extrapolated linearly through the stages so far
            guess = K[s - 1, 0]
            if s >= 2:
                guess = K[0, 0] + (K[s - 1, 0] - K[0, 0]) * (_C[s] / _C[s - 1])
            st = rhs(T, L, array_ptr(ystage), sigma, lmtc, p, guess, array_ptr(k0), array_ptr(res), scr)
            bad = res[1]
            info[INFO_RHS] += 1
            if st == ILL_POSED:
                failed = True
                break
            if st != OK:
                return _fail(info, st, t + _C[s] * h, ystage, bad, T, L, p, scr), j
            for i in range(ny):
                K[s, i] = k0[i]
            if s == 5:
                for i in range(ny):
                    y6[i] = ystage[i]
            if M > 0:
                for k in range(nm):
                    acc = 0.0
                    for r in range(s):
                        acc += _A[s, r] * KS[r, k]
                    Sst[k] = S[k] + h * acc
                st = sensitivity_rhs(T, L, array_ptr(ystage), res[0], sigma, lmtc, p,
                                     array_ptr(Sst), M, Wp, ldw, Rp, scr, array_ptr(KS[s]))
                if st != OK:
                    return _fail(info, st, t + _C[s] * h, ystage, 0.0, T, L, p, scr), j
        if not failed:
            for i in range(ny):
                acc = 0.0
                for r in range(6):
                    acc += _B[r] * K[r, i]
                yn[i] = y[i] + h * acc
            st = rhs(T, L, array_ptr(yn), sigma, lmtc, p, K[5, 0], array_ptr(k0), array_ptr(res), scr)
            bad = res[1]
            info[INFO_RHS] += 1
            if st == ILL_POSED:
                failed = True
            elif st != OK:
                return _fail(info, st, t + h, yn, bad, T, L, p, scr), j
            elif M > 0:
                for k in range(nm):
                    acc = 0.0
                    for r in range(6):
                        acc += _B[r] * KS[r, k]
                    Sn[k] = S[k] + h * acc
                st = sensitivity_rhs(T, L, array_ptr(yn), res[0], sigma, lmtc, p,
                                     array_ptr(Sn), M, Wp, ldw, Rp, scr, array_ptr(KS[6]))
                if st != OK:
                    return _fail(info, st, t + h, yn, 0.0, T, L, p, scr), j
        if failed:
            if h < 1e-12:
                return _fail(info, ILL_POSED, t, y, 0.0, T, L, p, scr), j
            h *= 0.25
            continue
        for i in range(ny):
            K[6, i] = k0[i]
            acc = 0.0
            for r in range(7):
                acc += _E[r] * K[r, i]
            err[i] = h * acc
        e = _norm(err, y, yn, rtol, atol)
        if e <= 1.0:
            t_new = t + h if t + h < t1 else t1
            while j < n and times[j] <= t_new:
                th = (times[j] - t) / h
                p2 = th * th
                p3 = p2 * th
                p4 = p3 * th
                for i in range(ny):
                    acc = 0.0
                    for r in range(7):
                        acc += K[r, i] * (_P[r, 0] * th + _P[r, 1] * p2 + _P[r, 2] * p3
                                          + _P[r, 3] * p4)
                    ys[j, i] = y[i] + h * acc
                acc = 0.0
                for r in range(7):
                    acc += K[r, 0] * (_P[r, 0] + 2.0 * _P[r, 1] * th + 3.0 * _P[r, 2] * p2
                                      + 4.0 * _P[r, 3] * p3)
                vs[j] = acc
                for k in range(nm):
                    acc = 0.0
                    for r in range(7):
                        acc += KS[r, k] * (_P[r, 0] * th + _P[r, 1] * p2 + _P[r, 2] * p3
                                           + _P[r, 3] * p4)
                    Ss[j, k] = S[k] + h * acc
                j += 1
            # stiffness test on the accepted step
            num = 0.0
            den = 0.0
            for i in range(ny):
                num += (K[6, i] - K[5, i]) ** 2
                den += (yn[i] - y6[i]) ** 2
            t = t_new
            for i in range(ny):
                y[i] = yn[i]
                K[0, i] = K[6, i]
            for k in range(nm):
                S[k] = Sn[k]
                KS[0, k] = KS[6, k]
            info[INFO_STEPS] += 1
            if info[INFO_STEPS] >= max_steps:
                return _fail(info, STEP_BUDGET, t, y, 0.0, T, L, p, scr), j
            if den > 0.0 and h * math.sqrt(num / den) > _STIFF_HLAMB:
                nonstiff_count = 0
                stiff_count += 1
                if stiff_count >= _STIFF_COUNT and t < t1:
                    for i in range(ny):
                        k0[i] = K[0, i]
                    return radau_segment(t, t1, y, k0, sigma, lmtc, T, L, p, scr, rtol, atol,
                                         max_steps, times, ys, vs, j, info, 20.0 * h, S, Ss, W,
                                         ldw, R, M)
            else:
                nonstiff_count += 1
                if nonstiff_count >= _NONSTIFF_RESET:
                    stiff_count = 0
            h *= 10.0 if e == 0.0 else min(10.0, 0.9 * e ** -0.2)
        else:
            h *= max(0.2, 0.9 * e ** -0.2) if e < math.inf else 0.2
        if h < 1e-14:
            return _fail(info, STEP_FAILURE, t, y, 0.0, T, L, p, scr), j
    return OK, j


@njit(cache=True)
def simulate(T, L, ny, p, lmtc, t_on, t_off, t_end, times, rtol, atol_l, atol_x, max_steps, out,
             info, dirs, dF, scratch):  # noqa: D417 - SIGNATURE below lists the types
    """Integrate one ICE from its static equilibrium at t = 0 and fill ``out`` (one column per
    sample time; rows as :func:`musclebench.kernel.template.outputs` writes them). ``T`` and
    ``L`` are the combination's address table and layout, ``ny`` 1 + the number of activation
    states, ``p`` its parameter vector. Returns a status of :mod:`musclebench.kernel.status`;
    ``info`` says where and why a run stopped.

    With M = len(dirs) > 0, also the derivatives of F_MTC at every sample time along M
    directions into dF (M × samples): ``dirs[c] >= 0`` is the parameter vector's entry c,
    -1 the switching-on time, -2 the switching-off time (whose sensitivities start at their
    switch with the jump of the state's derivative); an ICE that turns stiff integrates them
    with the Radau stages. Returns SENS_STIFF (forces not filled) if that stage iteration
    does not converge. ``scratch`` (at least max(16, 4 ny + 4) floats) is the template's
    scratch space, owned by the caller: the template reads it through a pointer, and numba
    would free a local array after its last use by name while the pointer is still in use."""
    n = times.shape[0]
    M = dirs.shape[0]
    for k in range(INFO_SIZE):
        info[k] = 0.0
    res = np.empty(2)
    y = np.empty(ny)
    rows = np.zeros(16, dtype=np.int64)
    ldw = M + 1
    W = np.zeros(workspace_rows(L) * ldw if M > 0 else 1)
    S = np.zeros(ny * M)
    Ss = np.zeros((n if M > 0 else 0, ny * M))
    f0 = np.empty(ny)
    f1 = np.empty(ny)
    if M > 0:
        tangent_seeds(L, dirs, M, W, ldw)
    # pointers from here on: array arguments would be reference-counted at every call
    T, L, p, scr = array_ptr(T), array_ptr(L), array_ptr(p), array_ptr(scratch)
    st = initial(T, L, lmtc, p, array_ptr(y), array_ptr(res), scr)
    if st != OK:
        info[INFO_VALUE] = res[1]
        return st
    if M > 0:
        st = sensitivity_initial(T, L, array_ptr(y), lmtc, p, M, array_ptr(W), ldw,
                                 array_ptr(rows), scr, array_ptr(S))
        if st != OK:
            return _fail(info, st, 0.0, y, 0.0, T, L, p, scr)
        for c in range(M):  # switching times: no sensitivity before their switch
            if dirs[c] < 0:
                for i in range(ny):
                    S[i * M + c] = 0.0
    atol = np.empty(ny)
    atol[0] = atol_l
    for i in range(1, ny):
        atol[i] = atol_x
    ys = np.empty((n, ny))
    vs = np.zeros(n)  # dl_CE/dt of the dense output: the start of each output's velocity solve
    j = 0
    while j < n and times[j] <= 0.0:
        for i in range(ny):
            ys[j, i] = y[i]
        for k in range(ny * M):
            Ss[j, k] = S[k]
        j += 1
    bounds = (0.0, t_on, t_off, t_end)
    for seg in range(3):
        t0 = bounds[seg]
        t1 = bounds[seg + 1]
        sigma = 1.0 if seg == 1 else 0.0
        if M > 0 and seg > 0:
            # a switching time's sensitivity starts with the jump of dy/dt at its switch:
            # d y(t)/d t_switch = f(before) − f(after)
            st = rhs(T, L, array_ptr(y), 1.0 - sigma, lmtc, p, 0.0, array_ptr(f0),
                     array_ptr(res), scr)
            if st == OK:
                st = rhs(T, L, array_ptr(y), sigma, lmtc, p, 0.0, array_ptr(f1),
                         array_ptr(res), scr)
            if st != OK:
                return _fail(info, st, t0, y, res[1], T, L, p, scr)
            for c in range(M):
                if dirs[c] == -seg:
                    for i in range(ny):
                        S[i * M + c] = f0[i] - f1[i]
        if t1 <= t0:
            continue
        st, j = dp5_segment(t0, t1, y, sigma, lmtc, T, L, p, scr, rtol, atol, max_steps,
                            times, ys, vs, j, info, S, Ss, W, ldw, rows, M)
        if st != OK:
            return st
    while j < n:  # samples beyond t_end cannot happen (checked by the caller)
        for i in range(ny):
            ys[j, i] = y[i]
        for k in range(ny * M):
            Ss[j, k] = S[k]
        j += 1
    col = np.empty(out.shape[0])
    dFk = np.empty(max(M, 1))
    for k in range(n):
        for i in range(ny):
            y[i] = ys[k, i]
        st = outputs(T, L, array_ptr(y), lmtc, p, vs[k], array_ptr(col), array_ptr(res), scr)
        if st != OK:
            return _fail(info, st, times[k], y, res[1], T, L, p, scr)
        for r in range(out.shape[0]):
            out[r, k] = col[r]
        if M > 0:
            st = sensitivity_force(T, L, array_ptr(y), col[2], lmtc, p, array_ptr(Ss[k]), M,
                                   array_ptr(W), ldw, array_ptr(rows), scr, array_ptr(dFk))
            if st != OK:
                return _fail(info, st, times[k], y, 0.0, T, L, p, scr)
            for c in range(M):
                dF[c, k] = dFk[c]
    return OK


_I1 = nt.int64[::1]
_F1 = nt.float64[::1]
_F2 = nt.float64[:, ::1]
#: The argument types :func:`simulate` is compiled for (explicitly, so that a damaged cache is
#: found when the kernel is built, not in the middle of a fit).
SIGNATURE = (_I1, _I1, nt.int64, _F1, nt.float64, nt.float64, nt.float64, nt.float64, _F1,
             nt.float64, nt.float64, nt.float64, nt.int64, _F2, _F1, _I1, _F2, _F1)
