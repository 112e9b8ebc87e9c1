"""Tests of the example plugin (run with the package installed)."""
import math

import pytest

import musclebench as mb
from musclebench_eyring_series import EyringSeries


class CE:
    F_max = 30.0
    l_opt = 0.015
    A_rel0 = 0.1
    B_rel0 = 1.0


def test_linear_for_slow_rates_and_logarithmic_for_fast():
    p = EyringSeries.Parameters(D_SE=0.3, R_SE=0.2, v_E=0.05)
    f = EyringSeries.sde_force
    d_max = 0.3 * 30.0 * 0.1 / (0.015 * 1.0)           # 60 N s/m, by hand
    fcp = 12.0
    scale = 0.8 * fcp / 30.0 + 0.2                       # 0.52, by hand
    assert f(0.0, fcp, CE, p) == 0.0
    h = 1e-8
    assert f(h, fcp, CE, p) / h == pytest.approx(d_max * scale, rel=1e-9)
    # far beyond v_E: v_E asinh(dv/v_E) ≈ v_E ln(2 dv/v_E)
    dv = 5.0
    assert f(dv, fcp, CE, p) == pytest.approx(d_max * scale * 0.05 * math.log(2 * dv / 0.05),
                                              rel=1e-4)
    assert f(-dv, fcp, CE, p) == pytest.approx(-f(dv, fcp, CE, p), rel=1e-15)


def test_large_v_e_is_the_builtin_damping():
    p = EyringSeries.Parameters(D_SE=0.3, R_SE=0.01, v_E=10.0)
    builtin = mb.get_registry().get("series", "haeufle2014")
    d, r = builtin.damping(CE, builtin.Parameters(D_SE=0.3, R_SE=0.01))
    for dv in (-0.02, -0.001, 0.003):
        linear = d * ((1 - r) * 20.0 / 30.0 + r) * dv
        assert EyringSeries.sde_force(dv, 20.0, CE, p) == pytest.approx(linear, rel=1e-5)


def test_registered_and_simulates():
    reg = mb.get_registry()
    assert "eyring" in reg.names("series")
    comb = mb.combination("hatze", "haeufle2014", "eyring")
    r = mb.simulate_ice(comb, comb.parameters("piglet"), 0.0615, dt=0.01)
    assert math.isfinite(float(r.F_MTC[-1]))
    balance = r.F_SEE + r.F_SDE - r.F_CE - r.F_PEE
    assert abs(balance).max() < 1e-6 * max(r.F_MTC)
