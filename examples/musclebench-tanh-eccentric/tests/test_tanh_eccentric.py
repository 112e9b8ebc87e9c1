"""Tests of the example plugin (run with the package installed)."""
import math

import pytest

import musclebench as mb
from musclebench_tanh_eccentric import TanhEccentric


class CE:
    l_opt = 0.015


def test_continuity_slope_and_asymptote():
    p = TanhEccentric.Parameters(S_e=2.5, F_e=1.6)
    q, fi, a, b = 0.8, 0.9, 0.07, 0.8
    f = TanhEccentric.force
    assert f(0.0, q, fi, a, b, CE, p) == pytest.approx(q * fi)
    h = 1e-9
    slope = (f(h, q, fi, a, b, CE, p) - f(0.0, q, fi, a, b, CE, p)) / h
    concentric = (q * fi + a) / (CE.l_opt * b)
    assert slope / concentric == pytest.approx(2.5, rel=1e-6)
    assert f(10.0, q, fi, a, b, CE, p) == pytest.approx(1.6 * q * fi, rel=1e-12)


def test_registered_and_simulates():
    reg = mb.get_registry()
    assert "tanh" in reg.names("eccentric")
    comb = mb.combination("hatze", "tanh", "haeufle2014")
    r = mb.simulate_ice(comb, comb.parameters("piglet"), 0.0615, dt=0.01)
    assert max(r.v_CE) > 0 and math.isfinite(float(r.F_MTC[-1]))
