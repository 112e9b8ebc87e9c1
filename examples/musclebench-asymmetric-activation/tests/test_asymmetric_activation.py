"""Tests of the example plugin (run with the package installed)."""
import pytest

import musclebench as mb
from musclebench.kernel import kernel_for
from musclebench.simulate import simulate_ice
from musclebench_asymmetric_activation import AsymmetricActivation


def test_registered_through_entry_point():
    reg = mb.get_registry()
    assert "asymmetric" in reg.names("activation")
    assert reg.providers[("activation", "asymmetric")].package == \
        "musclebench-asymmetric-activation"
    assert not any(p.plugin == "asymmetric" for p in reg.problems)


def test_time_constants():
    p = AsymmetricActivation.Parameters(tau_act=0.02, tau_deact=0.05)
    d = AsymmetricActivation.derivative
    assert d((0.0001,), 1.0, 0.015, None, p)[0] == pytest.approx((1.0 - 0.0001) / 0.02)
    assert d((0.5,), 0.0, 0.015, None, p)[0] == pytest.approx((0.0001 - 0.5) / 0.05)
    assert d(AsymmetricActivation.initial_state(p), 0.0, 0.015, None, p)[0] == 0.0


def test_simulates_compiled():
    comb = mb.combination("asymmetric", "haeufle2014", "haeufle2014")
    assert kernel_for(comb).compiled
    p = comb.parameters("piglet")
    r = simulate_ice(comb, p, 0.0615, dt=0.01)
    assert r.F_MTC[20] > 5 * r.F_MTC[5] and r.F_MTC[-1] < 0.2 * r.F_MTC[109]
