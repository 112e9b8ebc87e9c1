"""Tests of the example plugin (run with the package installed)."""
import numpy as np
import pytest

import musclebench as mb
from musclebench.simulate import simulate_ice
from musclebench_asymmetric_activation import AsymmetricActivation


def test_registered_through_entry_point():
    reg = mb.get_registry()
    assert "asymmetric" in reg.names("activation")
    assert reg.providers[("activation", "asymmetric")].package == \
        "musclebench-asymmetric-activation"
    assert not any(p.plugin == "asymmetric" for p in reg.problems)


def test_time_constants():
    act = AsymmetricActivation()
    p = act.Parameters(tau_act=0.02, tau_deact=0.05)
    assert act.derivative(np.array([0.0001]), 1.0, 0.015, None, p)[0] == \
        pytest.approx((1.0 - 0.0001) / 0.02)
    assert act.derivative(np.array([0.5]), 0.0, 0.015, None, p)[0] == \
        pytest.approx((0.0001 - 0.5) / 0.05)
    assert act.derivative(act.initial_state(p), 0.0, 0.015, None, p)[0] == 0.0


def test_simulates_on_python_path():
    comb = mb.combination("asymmetric", "haeufle2014", "haeufle2014")
    assert not comb.compiled
    p = comb.parameters("piglet")
    r = simulate_ice(comb, p, 0.0615, dt=0.01)
    assert r.F_MTC[20] > 5 * r.F_MTC[5] and r.F_MTC[-1] < 0.2 * r.F_MTC[109]
