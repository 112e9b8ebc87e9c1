"""Element laws against hand-computed values (piglet parameters, MODEL.md §2–§4, §7).

Expected numbers were computed by hand from the published formulas, not with musclebench:
for example K_PEE = 30 N / (0.015 m · 0.24)^2.5 = 30 / 7.776e-7 = 3.858e7 N m^-2.5.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from musclebench.kernel.laws import laws_of
from musclebench.model import elements as el

from conftest import as_tuple, ce_force, compiled_law, make


@pytest.fixture(scope="module")
def piglet():
    return make("hatze", "haeufle2014", "haeufle2014")


@pytest.fixture(scope="module")
def ce(piglet):
    return piglet[1].ce


@pytest.fixture(scope="module")
def series(piglet):
    comb, p = piglet
    return comb.series, p.series


# -- force-length -----------------------------------------------------------------------------
@pytest.mark.parametrize("rel, expected", [
    (1.0, 1.0),
    (1.07, math.exp(-0.125)),       # descending: ((0.07/0.14))^3 = 0.125
    (1.14, math.exp(-1.0)),         # one width up the descending limb
    (1.21, math.exp(-3.375)),       # (1.5)^3
    (0.715, math.exp(-0.0625)),     # ascending: (0.285/0.57)^4 = 0.0625
    (0.43, math.exp(-1.0)),         # one width down the ascending limb
])
def test_f_isom_both_limbs(ce, rel, expected):
    l = rel * 0.015
    assert el.f_isom(l, ce) == pytest.approx(expected, rel=1e-12)
    assert compiled_law(el.f_isom)(l, as_tuple(ce)) == pytest.approx(expected, rel=1e-12)


def test_f_isom_hand_numbers(ce):
    assert el.f_isom(1.07 * 0.015, ce) == pytest.approx(0.8824969, abs=1e-7)
    assert el.f_isom(0.715 * 0.015, ce) == pytest.approx(0.9394131, abs=1e-7)
    # the limbs differ: same relative distance, different width and exponent
    assert el.f_isom(1.1 * 0.015, ce) < el.f_isom(0.9 * 0.015, ce)


# -- PEE --------------------------------------------------------------------------------------
def test_pee_stiffness_derived(ce):
    assert el.pee_stiffness(ce) == pytest.approx(3.858e7, rel=1e-4)
    assert el.pee_stiffness(ce) == pytest.approx(30.0 / 7.776e-7, rel=1e-12)


@pytest.mark.parametrize("l, expected", [
    (0.0100, 0.0),
    (0.0135, 0.0),                  # ℓ_PEE0 = 0.9 · 15 mm
    (0.0144, 0.9375),               # 30 N · (0.9/3.6)^2.5 = 30 · 0.03125
    (0.0171, 30.0),                 # F_PEE · F_max at (1 + ΔW_des) ℓ_opt
])
def test_f_pee(ce, l, expected):
    assert el.f_pee(l, ce) == pytest.approx(expected, rel=1e-10, abs=1e-12)
    assert compiled_law(el.f_pee)(l, as_tuple(ce)) == pytest.approx(expected, rel=1e-10,
                                                                     abs=1e-12)


# -- SEE --------------------------------------------------------------------------------------
def test_see_derived_constants():
    l0, nll, lin, df = 0.045, 0.1825, 0.073, 60.0
    assert (1 + nll) * l0 == pytest.approx(0.0532125, rel=1e-12)
    assert nll / lin == pytest.approx(2.5)
    assert df / (nll * l0) ** (nll / lin) == pytest.approx(9.8166e6, rel=1e-4)
    assert df / (lin * l0) == pytest.approx(1.8265e4, rel=1e-4)


@pytest.mark.parametrize("l_see, expected", [
    (0.0400, 0.0),                              # slack
    (0.0450, 0.0),                              # ℓ_SEE0
    (0.045 + 0.5 * 0.0082125, 60 * 0.5 ** 2.5),  # half-way through the toe region: 10.6066 N
    (0.0532125, 60.0),                          # ℓ_nll: ΔF_SEE0
    (0.0542125, 60.0 + 18264.840182648 * 0.001),  # linear region, K_l = 1.8265e4 N/m
])
def test_see_force(series, l_see, expected):
    sm, p = series
    assert sm.see_force(l_see, p) == pytest.approx(expected, rel=1e-9, abs=1e-12)
    law = laws_of(sm)["see_force"]
    assert compiled_law(law)(l_see, as_tuple(p)) == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_see_toe_uses_k_nl(series):
    sm, p = series
    k_nl = 9.8166e6
    l = 0.045 + 0.004
    assert sm.see_force(l, p) == pytest.approx(k_nl * 0.004 ** 2.5, rel=1e-4)


def test_see_slope_continuous_at_l_nll(series):
    sm, p = series
    h = 1e-9
    left = (sm.see_force(0.0532125, p) - sm.see_force(0.0532125 - h, p)) / h
    right = (sm.see_force(0.0532125 + h, p) - sm.see_force(0.0532125, p)) / h
    assert left == pytest.approx(1.8265e4, rel=1e-3)
    assert right == pytest.approx(1.8265e4, rel=1e-3)


def test_d_max_and_v_max(piglet):
    comb, p = piglet
    dmax, r_se = laws_of(comb.series)["damping"](p.ce, p.series)
    assert dmax == pytest.approx(60.0, rel=1e-12)      # 0.3 · 30 · 0.1 / (0.015 · 1.0)
    assert r_se == pytest.approx(0.01)
    assert el.v_max(p.ce) == pytest.approx(0.15, rel=1e-12)


def test_damping_laws():
    """The linear damping each built-in series element declares (d_max, R_SE), Python and
    compiled: F_SDE = d_max ((1 − R_SE)(F_CE + F_PEE)/F_max + R_SE) dv."""
    for series, expected in (("haeufle2014", (60.0, 0.01)), ("constant-damping", (60.0, 1.0)),
                             ("undamped", (0.0, 1.0))):
        comb, p = make("hatze", "haeufle2014", series)
        law = laws_of(comb.series)["damping"]
        assert law(p.ce, p.series) == pytest.approx(expected, rel=1e-12), series
        got = compiled_law(law)(as_tuple(p.ce), as_tuple(p.series))
        assert got == pytest.approx(expected, rel=1e-12), series


@pytest.mark.parametrize("branch", ["haeufle2014", "exponential"])
def test_eccentric_laws_compiled_equal_python(branch):
    comb, p = make("hatze", branch, "haeufle2014")
    laws = laws_of(comb.eccentric)
    for name, args in (("force", (0.01, 0.7, 0.9, 0.05, 0.8)), ("hyperbola", (0.7, 0.9, 0.05, 0.8))):
        f = laws[name]
        if f is None:
            continue
        py = f(*args, p.ce, p.eccentric)
        nb = compiled_law(f)(*args, as_tuple(p.ce), as_tuple(p.eccentric))
        assert nb == pytest.approx(py, rel=1e-14), name


# -- concentric CE ----------------------------------------------------------------------------
def test_hill_constants(ce):
    assert el.hill_constants(0.014, 1.0, ce) == pytest.approx((0.1, 1.0))
    assert el.hill_constants(0.014, 0.0, ce) == pytest.approx((0.025, 3.0 / 7.0))
    # beyond ℓ_opt, A_rel is scaled by F_isom
    l = 1.07 * 0.015
    a, b = el.hill_constants(l, 1.0, ce)
    assert a == pytest.approx(0.1 * math.exp(-0.125))
    assert b == pytest.approx(1.0)


def test_concentric_force_hand_values(piglet):
    comb, p = piglet
    # q = 1 at ℓ_opt: F(0) = F_max, F(-v_max) = 0, F(-v_max/2) = 30 (1.1/6 - 0.1) = 2.5 N
    assert ce_force(0.0, 0.015, 1.0, comb, p) == pytest.approx(30.0)
    assert ce_force(-0.15, 0.015, 1.0, comb, p) == pytest.approx(0.0, abs=1e-12)
    assert ce_force(-0.075, 0.015, 1.0, comb, p) == pytest.approx(30 * (1.1 / 6 - 0.1))
    # concentric slope at v = 0: F_max (q F_isom + A_rel)/(ℓ_opt B_rel) = 30 · 1.1 / 0.015
    h = 1e-8
    slope = (ce_force(0.0, 0.015, 1.0, comb, p) - ce_force(-h, 0.015, 1.0, comb, p)) / h
    assert slope == pytest.approx(2200.0, rel=1e-5)


# -- eccentric branches (numerical derivatives of the plugins' Python force laws) -------------
STATES = [(0.015, 1.0), (0.012, 0.6), (0.0165, 0.3), (0.0105, 0.05)]


@pytest.mark.parametrize("branch", ["haeufle2014", "exponential"])
@pytest.mark.parametrize("l_ce, q", STATES)
def test_eccentric_branch_properties(branch, l_ce, q):
    comb, p = make("hatze", branch, "haeufle2014")
    ce = p.ce
    fi = el.f_isom(l_ce, ce)
    iso = ce.F_max * q * fi

    def f(v):
        return ce_force(v, l_ce, q, comb, p)

    # continuity at v = 0
    assert f(1e-13) == pytest.approx(iso, rel=1e-8)
    assert f(-1e-13) == pytest.approx(iso, rel=1e-8)
    assert f(0.0) == pytest.approx(iso, rel=1e-14)
    # slopes by second-order one-sided differences
    h = 1e-7 * ce.l_opt
    s_ecc = (-3 * f(0.0) + 4 * f(h) - f(2 * h)) / (2 * h)
    s_con = (3 * f(0.0) - 4 * f(-h) + f(-2 * h)) / (2 * h)
    a_rel, b_rel = el.hill_constants(l_ce, q, ce)
    assert s_con == pytest.approx(ce.F_max * (q * fi + a_rel) / (ce.l_opt * b_rel), rel=1e-5)
    assert s_ecc / s_con == pytest.approx(p.eccentric.S_e, rel=1e-5)
    # asymptote F_e F_max q F_isom, approached from below, monotone increasing
    vs = np.geomspace(1e-6, 1e4, 60)
    fs = np.array([f(v) for v in vs])
    assert np.all(np.diff(fs) >= -1e-12 * iso)
    assert fs[-1] == pytest.approx(p.eccentric.F_e * iso, rel=1e-5)
    assert np.all(fs <= p.eccentric.F_e * iso * (1 + 1e-12))


def test_eccentric_asymptote_follows_F_e():
    comb, p = make("hatze", "haeufle2014", "haeufle2014", eccentric__F_e=1.5, eccentric__S_e=3.0)
    iso = 30.0 * 0.8 * el.f_isom(0.013, p.ce)
    assert ce_force(1e6, 0.013, 0.8, comb, p) == pytest.approx(1.5 * iso, rel=1e-6)
