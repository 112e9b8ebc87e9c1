"""The compiled laws and the composed kernel checked directly against the written equations.

Every expected value here is computed in the test from the equations of docs/model.md (§2–§6)
with the piglet numbers of docs/model.md §7 written out as literals, using ``**`` and ``math``
only: no musclebench function computes an expectation. Two levels are checked:

1. each law of each built-in sub-model, compiled by numba as the kernel compiler compiles it
   (``compiled_law``), at a grid of states (at least one law per role, all of them here);
2. the composed compiled kernel of every built-in combination, its ``rhs`` and ``outputs``
   C callbacks called at a grid of states (not through an ICE or a second backend): activity,
   activation derivative, element forces at the velocity it reports, F_MTC, and that velocity
   against an independent root of the force balance g(v) (scipy's brentq on the hand-written
   forces); states without a force balance must be reported ILL_POSED.
"""
from __future__ import annotations

import ctypes
import itertools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

import musclebench as mb
from musclebench.kernel import kernel_for
from musclebench.kernel import status as st
from musclebench.kernel.laws import laws_of

from conftest import as_tuple, compiled_law, make

# -- docs/model.md §7, piglet --------------------------------------------------------------------
F_MAX, L_OPT = 30.0, 0.015
DW_DES, NU_DES, DW_ASC, NU_ASC = 0.14, 3.0, 0.57, 4.0
A_REL0, B_REL0, S_E, F_E = 0.1, 1.0, 2.0, 1.8
L_PEE0, NU_PEE, F_PEE = 0.9, 2.5, 1.0
L_SEE0, DU_NLL, DU_L, DF_SEE0 = 0.045, 0.1825, 0.073, 60.0
D_SE, R_SE = 0.3, 0.01
ZAJAC = dict(q0=1e-4, tau=0.025, beta=0.5)
HATZE = dict(m=11.3, c=1.373e-4, eta=5.27e4, k=2.9, nu=3.0, q0=0.005)

# derived (§2, §4): K_PEE = F_PEE F_max / (ℓ_opt (ΔW_des + 1 − L_PEE0))^ν_PEE, etc.
K_PEE = F_PEE * F_MAX / (L_OPT * (DW_DES + 1 - L_PEE0)) ** NU_PEE
L_NLL = (1 + DU_NLL) * L_SEE0
NU_SEE = DU_NLL / DU_L
K_NL = DF_SEE0 / (DU_NLL * L_SEE0) ** NU_SEE
K_L = DF_SEE0 / (DU_L * L_SEE0)
D_MAX = D_SE * F_MAX * A_REL0 / (L_OPT * B_REL0)


def test_derived_constants_match_docs():
    """The derived values docs/model.md §7 prints, from the formulas above."""
    assert K_PEE == pytest.approx(3.858e7, rel=1e-4)
    assert L_NLL == pytest.approx(0.0532125, rel=1e-12) and NU_SEE == pytest.approx(2.5)
    assert K_NL == pytest.approx(9.8166e6, rel=1e-4) and K_L == pytest.approx(1.8265e4, rel=1e-4)
    assert D_MAX == pytest.approx(60.0, rel=1e-12)
    assert L_OPT * B_REL0 / A_REL0 == pytest.approx(0.15)  # v_max


# -- the equations, by hand ------------------------------------------------------------------
def f_isom(l):
    x = l / L_OPT - 1
    if x >= 0:
        return math.exp(-abs(x / DW_DES) ** NU_DES)
    return math.exp(-abs(x / DW_ASC) ** NU_ASC)


def f_pee(l):
    return K_PEE * (l - L_PEE0 * L_OPT) ** NU_PEE if l >= L_PEE0 * L_OPT else 0.0


def f_see(l_see):
    if l_see <= L_SEE0:
        return 0.0
    if l_see < L_NLL:
        return K_NL * (l_see - L_SEE0) ** NU_SEE
    return DF_SEE0 + K_L * (l_see - L_NLL)


def hill(l, q):
    la = 1.0 if l < L_OPT else f_isom(l)
    return la * A_REL0 * (1 + 3 * q) / 4, B_REL0 * (3 + 4 * q) / 7


def hatze_q(gamma, l):
    rel = l / L_OPT
    h = HATZE
    rho = h["c"] * h["eta"] * (h["k"] - 1) / (h["k"] - rel) * rel
    g = (rho * max(gamma, 0.0)) ** h["nu"]
    return (h["q0"] + g) / (1 + g)


def hatze_dgamma(gamma, sigma):
    return HATZE["m"] * (sigma - gamma)


def zajac_dq(q, sigma):
    z = ZAJAC
    return (sigma - sigma * (1 - z["beta"]) * (q - z["q0"]) - z["beta"] * (q - z["q0"])) / z["tau"]


def f_ce(v, l, q, branch):
    """§2 concentric hyperbola for v ≤ 0, §3 eccentric branch for v > 0 [N]."""
    fi = f_isom(l)
    a, b = hill(l, q)
    qf = q * fi
    if v <= 0:
        return F_MAX * ((qf + a) / (1 - v / (L_OPT * b)) - a)
    if branch == "haeufle2014":
        b_e = qf * (1 - F_E) / (qf + a) * b / S_E
        a_e = -F_E * qf
        return F_MAX * ((qf + a_e) / (1 - v / (L_OPT * b_e)) - a_e)
    v_e = qf * (F_E - 1) * L_OPT * b / (S_E * (qf + a))
    return F_MAX * qf * (F_E - (F_E - 1) * math.exp(-v / v_e))


def f_sde(v, f_ce_pee, series):
    """§4 with v_MTC = 0."""
    if series == "haeufle2014":
        return D_MAX * ((1 - R_SE) * f_ce_pee / F_MAX + R_SE) * (0.0 - v)
    if series == "constant-damping":
        return D_MAX * (0.0 - v)
    return 0.0


# -- 1. each compiled law ----------------------------------------------------------------------
L_GRID = (0.0105, 0.0135, 0.015, 0.0160, 0.0175)
X_GRID = (0.0, 1e-4, 0.05, 0.2, 0.6, 1.0)


def _compiled(comb, role, law):
    return compiled_law(laws_of(comb.submodel(role))[law])


def test_hatze_laws_compiled():
    comb, p = make("hatze", "haeufle2014", "haeufle2014")
    ce, pa = as_tuple(p.ce), as_tuple(p.activation)
    deriv, act = _compiled(comb, "activation", "derivative"), _compiled(comb, "activation", "activity")
    assert _compiled(comb, "activation", "initial_state")(pa) == (0.0,)  # γ(0) = 0
    for gamma, sigma in itertools.product(X_GRID, (0.0, 1.0)):
        assert deriv((gamma,), sigma, 0.015, ce, pa)[0] == pytest.approx(
            hatze_dgamma(gamma, sigma), rel=1e-13, abs=1e-15)
    for gamma, l in itertools.product(X_GRID, L_GRID):
        assert act((gamma,), l, ce, pa) == pytest.approx(hatze_q(gamma, l), rel=1e-13)
    # hand numbers: at ℓ_opt, ρ = c η = 7.23571; γ = 1 gives (ργ)^3 = 378.829,
    # q = (0.005 + 378.829)/379.829 = 0.997380; at rest q = q0; dγ/dt(0, σ = 1) = m = 11.3 /s
    assert act((1.0,), 0.015, ce, pa) == pytest.approx(0.9973804, rel=1e-6)
    assert act((0.0,), 0.015, ce, pa) == pytest.approx(0.005, rel=1e-14)
    assert deriv((0.0,), 1.0, 0.015, ce, pa)[0] == pytest.approx(11.3, rel=1e-14)
    # length dependence (§6): at 0.9 ℓ_opt, ρ = 7.23571 · 1.9/2.0 · 0.9 = 6.18653, γ = 0.2:
    # (ργ)^3 = 1.894226, q = 1.899226/2.894226 = 0.656212
    assert act((0.2,), 0.0135, ce, pa) == pytest.approx(0.6562121, rel=1e-6)


def test_zajac_laws_compiled():
    comb, p = make("zajac", "haeufle2014", "haeufle2014")
    ce, pa = as_tuple(p.ce), as_tuple(p.activation)
    deriv, act = _compiled(comb, "activation", "derivative"), _compiled(comb, "activation", "activity")
    assert _compiled(comb, "activation", "initial_state")(pa) == (1e-4,)  # q(0) = q0
    for q, sigma, l in itertools.product(X_GRID, (0.0, 1.0), L_GRID):
        assert deriv((q,), sigma, l, ce, pa)[0] == pytest.approx(zajac_dq(q, sigma), rel=1e-13,
                                                                abs=1e-13)
        assert act((q,), l, ce, pa) == q  # no length dependence
    # hand numbers: dq/dt(q0, σ = 1) = 1/τ = 40 /s; dq/dt(0.5, σ = 0) = −β (0.5 − q0)/τ = −9.998 /s;
    # at σ = 1 the rate constant is 1/τ, at σ = 0 it is β/τ (deactivation time constant τ/β)
    assert deriv((1e-4,), 1.0, 0.015, ce, pa)[0] == pytest.approx(40.0, rel=1e-13)
    assert deriv((0.5,), 0.0, 0.015, ce, pa)[0] == pytest.approx(-9.998, rel=1e-13)
    # at q = 1, σ = 1: [1 − 0.5 · 0.9999 − 0.5 · 0.9999]/0.025 = q0/τ = 0.004 /s (the q0 shift)
    assert deriv((1.0,), 1.0, 0.015, ce, pa)[0] == pytest.approx(0.004, rel=1e-9)


V_GRID = (1e-5, 1e-3, 0.005, 0.01, 0.05, 0.5)
QL_GRID = ((1.0, 0.015), (0.6, 0.012), (0.3, 0.0165), (0.05, 0.0105))


def _ecc_force(comb, p, v, q, l):
    """F_CE [N] at v > 0 from the branch's compiled law: its force, or its hyperbola's
    constants put into the hyperbola of §3."""
    laws = laws_of(comb.eccentric)
    ce, pe = as_tuple(p.ce), as_tuple(p.eccentric)
    fi = f_isom(l)
    a, b = hill(l, q)
    if laws["hyperbola"] is not None:
        a_e, b_e = compiled_law(laws["hyperbola"])(q, fi, a, b, ce, pe)
        return F_MAX * ((q * fi + a_e) / (1 - v / (L_OPT * b_e)) - a_e)
    return F_MAX * compiled_law(laws["force"])(v, q, fi, a, b, ce, pe)


@pytest.mark.parametrize("branch", ["haeufle2014", "exponential"])
def test_eccentric_laws_compiled(branch):
    comb, p = make("hatze", branch, "haeufle2014")
    for v, (q, l) in itertools.product(V_GRID, QL_GRID):
        assert _ecc_force(comb, p, v, q, l) == pytest.approx(f_ce(v, l, q, branch), rel=1e-12)
    # hand numbers at q = 1, ℓ_opt (F_isom 1, A_rel 0.1, B_rel 1), v = 0.01 m/s:
    # haeufle2014: B_rel,e = 1 · (−0.8)/1.1 · 1/2 = −0.363636, A_rel,e = −1.8,
    #   F = 30 [(1 − 1.8)/(1 + 0.01/(0.015 · 0.363636)) + 1.8] = 30 (−0.8/2.833333 + 1.8) = 45.529 N
    # exponential: v_e = 0.8 · 0.015/(2 · 1.1) = 0.00545454 m/s (= −ℓ_opt B_rel,e),
    #   F = 30 [1.8 − 0.8 exp(−1.833333)] = 30 (1.8 − 0.8 · 0.159880) = 50.1629 N
    hand = {"haeufle2014": 30 * (-0.8 / (1 + 0.01 / (0.015 * 0.8 / 2.2)) + 1.8),
            "exponential": 30 * (1.8 - 0.8 * math.exp(-0.01 / (0.8 * 0.015 / 2.2)))}
    assert hand["haeufle2014"] == pytest.approx(45.529, abs=1e-3)
    assert hand["exponential"] == pytest.approx(50.1629, abs=1e-4)
    assert _ecc_force(comb, p, 0.01, 1.0, 0.015) == pytest.approx(hand[branch], rel=1e-12)


L_SEE_GRID = (0.040, 0.045, 0.0455, 0.047, 0.050, 0.053, 0.0532125, 0.0535, 0.056)


@pytest.mark.parametrize("series, damping", [("haeufle2014", (60.0, 0.01)),
                                             ("constant-damping", (60.0, 1.0)),
                                             ("undamped", (0.0, 1.0))])
def test_series_laws_compiled(series, damping):
    comb, p = make("hatze", "haeufle2014", series)
    ps = as_tuple(p.series)
    see = _compiled(comb, "series", "see_force")
    for l_see in L_SEE_GRID:
        assert see(l_see, ps) == pytest.approx(f_see(l_see), rel=1e-12, abs=1e-12), l_see
    # hand numbers: half-way through the toe region 60 · 0.5^2.5 = 10.6066 N; 1 mm beyond ℓ_nll
    # 60 + 18.2648 = 78.2648 N
    assert see(0.045 + 0.5 * 0.0082125, ps) == pytest.approx(10.606602, rel=1e-6)
    assert see(0.0542125, ps) == pytest.approx(78.264840, rel=1e-7)
    assert _compiled(comb, "series", "slack_length")(ps) == 0.045
    got = _compiled(comb, "series", "damping")(as_tuple(p.ce), ps)
    assert got == pytest.approx(damping, rel=1e-12)


# -- 2. the composed compiled kernel, called directly ----------------------------------------
COMBINATIONS = [(a, e, s) for a in ("hatze", "zajac") for e in ("haeufle2014", "exponential")
                for s in ("haeufle2014", "constant-damping", "undamped")]
#: (ℓ_MTC, ℓ_CE): SEE slack (0.0615 − 0.0170 = 0.0445 m), toe region, linear region (0.0677 −
#: 0.0140 = 0.0537 m > ℓ_nll); ℓ_CE on both limbs, with and without PEE force. (0.0645, 0.0125):
#: F_SEE ≈ 40 N between F_max q F_isom ≈ 30 N and F_e F_max q F_isom ≈ 54 N at q ≈ 1, an
#: eccentric state with a finite velocity even without damping.
STATES_L = ((0.0615, 0.0170), (0.0615, 0.0150), (0.0615, 0.0125), (0.0664, 0.0160),
            (0.0677, 0.0140), (0.0645, 0.0125))
STATES_X = (0.0, 0.02, 0.3, 1.0)  # γ (Hatze) or q (Zajac; 0 → q0)


def _ptr(a):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def _balance_root(l, q, l_mtc, branch, series):
    """The CE velocity of §5, found independently: the root of
    g(v) = F_SEE + F_SDE(v) − F_CE(v) − F_PEE by bracketing and brentq. None if g keeps its
    sign out to 10⁴ m/s (no finite root)."""
    fsee, fpee = f_see(l_mtc - l), f_pee(l)

    def g(v):
        fce = f_ce(v, l, q, branch)
        return fsee + f_sde(v, fce + fpee, series) - fce - fpee

    lo, hi = -1e-3, 1e-3
    while g(lo) <= 0:
        lo *= 10
        if lo < -1e4:
            return None
    while g(hi) >= 0:
        hi *= 10
        if hi > 1e4:
            return None
    return brentq(g, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=500)


@pytest.mark.parametrize("names", COMBINATIONS, ids="/".join)
def test_composed_kernel_at_states(names):
    act, branch, series = names
    comb = mb.combination(*names)
    kernel = kernel_for(comb)
    assert kernel.compiled
    pv = np.array(comb.parameters("piglet").vector, dtype=float)
    signs = set()
    for (l_mtc, l), x in itertools.product(STATES_L, STATES_X):
        if act == "zajac":
            x = max(x, ZAJAC["q0"])
        q = hatze_q(x, l) if act == "hatze" else x
        y = np.array([l, x])
        dy, res, col = np.zeros(2), np.zeros(2), np.zeros(9)
        where = (l_mtc, l, x)
        assert kernel.activity(y, pv) == pytest.approx(q, rel=1e-13), where
        v_ref = _balance_root(l, q, l_mtc, branch, series)
        fsee, fpee = f_see(l_mtc - l), f_pee(l)
        st_out = kernel.outputs(y, l_mtc, pv, 0.0, col, res)
        if v_ref is None:
            # no finite velocity balances the forces, which without damping (§5) means
            # F_t = F_SEE − F_PEE at or beyond an asymptote of F_CE: the eccentric
            # F_e F_max q F_isom, or the concentric −A_rel F_max (F_t + A_rel F_max ≤ 0).
            # Reported ILL_POSED, never a number.
            ft = fsee - fpee
            beyond = (ft >= F_E * F_MAX * q * f_isom(l) * (1 - 1e-12)
                      or ft + hill(l, q)[0] * F_MAX <= 0)
            assert series == "undamped" and beyond, where
            assert st_out == st.ILL_POSED, where
            signs.add("ill-posed")
            continue
        assert st_out == st.OK, where
        v = col[2]
        signs.add("eccentric" if v > 0 else "concentric")
        assert v == pytest.approx(v_ref, rel=1e-8, abs=1e-12), where
        fce = f_ce(v, l, q, branch)
        assert col[1] == l and col[3] == pytest.approx(q, rel=1e-13), where
        assert col[4] == pytest.approx(fce, rel=1e-10, abs=1e-10), where      # F_CE at its v
        assert col[5] == pytest.approx(fpee, rel=1e-12, abs=1e-12), where     # F_PEE
        assert col[6] == pytest.approx(fsee, rel=1e-12, abs=1e-12), where     # F_SEE
        fsde = f_sde(v, fce + fpee, series)
        assert col[7] == pytest.approx(fsde, rel=1e-9, abs=1e-9), where       # F_SDE
        assert col[0] == pytest.approx(fsee + fsde, rel=1e-12, abs=1e-12), where  # F_MTC
        assert col[0] == pytest.approx(col[4] + col[5], rel=1e-8, abs=1e-8), where  # balance
        assert col[8] == x
        # rhs: dℓ_CE/dt = v and the activation derivative of §6, at σ = 0 and 1
        for sigma in (0.0, 1.0):
            assert kernel.rhs(y, sigma, l_mtc, pv, 0.0, dy, res) == st.OK
            assert dy[0] == pytest.approx(v, rel=1e-12, abs=1e-15), where
            want = hatze_dgamma(x, sigma) if act == "hatze" else zajac_dq(x, sigma)
            assert dy[1] == pytest.approx(want, rel=1e-13, abs=1e-13), (where, sigma)
    # the grid reaches both sides of v = 0 (and the asymptote without damping)
    assert {"concentric", "eccentric"} <= signs
    assert ("ill-posed" in signs) == (series == "undamped")
