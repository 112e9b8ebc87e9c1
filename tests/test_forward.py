"""The forward model: the one place that simulates "at x" for fits and analyses.

Expectations are independent of ForwardModel: forces by simulate_ice, derivatives by hand-made
differences of simulate_ice, parameters recovered from noise-free data simulated at known values.
"""
import numpy as np
import pytest

import musclebench as mb
from musclebench.analyses.sensitivity import force_jacobian
from musclebench.fit.optimise import fit_problem
from musclebench.fit.problem import FitProblem
from musclebench.forward import ForwardModel, TrialSetup, forces_at, model_free
from musclebench.simulate import Protocol, simulate_ice

COMB = ("hatze", "haeufle2014", "haeufle2014")


@pytest.fixture(scope="module")
def model():
    comb = mb.combination(*COMB)
    return comb, comb.parameters("piglet")


def _setups():
    # two trials with their own nominal protocols and sampling
    return [TrialSetup("short", 0.0541, np.arange(0, 1.2001, 2e-3), Protocol(0.1, 0.8, 1.2)),
            TrialSetup("long", 0.0664, np.arange(0, 1.5001, 4e-3), Protocol(0.2, 1.1, 1.5))]


def test_forces_at_are_simulate_ice_per_trial(model):
    comb, p = model
    got = forces_at(comb, p, _setups())
    for s, f in zip(_setups(), got):
        ref = simulate_ice(comb, p, s.l_mtc, s.protocol, times=s.times).F_MTC
        assert np.array_equal(f, ref)


def test_central_jacobian_is_the_hand_central_difference(model):
    comb, p = model
    names = ["ce.A_rel0", "eccentric.S_e"]
    s = _setups()[1]
    F, J, cols = force_jacobian(comb, p, s.l_mtc, s.protocol, s.times, names, rel_step=1e-3)
    assert cols == names
    flat = p.flat()
    for j, n in enumerate(names):
        v = flat[n]
        hi = simulate_ice(comb, p.replace({n: v * 1.001}), s.l_mtc, s.protocol, times=s.times)
        lo = simulate_ice(comb, p.replace({n: v * 0.999}), s.l_mtc, s.protocol, times=s.times)
        ref = (hi.F_MTC - lo.F_MTC) / (0.002 * v) * v
        # the same evaluations up to the rounding of p ± h (which shifts the steps)
        assert np.max(np.abs(J[:, j] - ref)) <= 1e-9 * np.max(np.abs(ref))
    # the fit's default (forward, step 1e-7 relative) agrees to the truncation error
    fm = ForwardModel(comb, p, [s], model_free(comb, p, names))
    Jf = fm.jacobian(fm.x0, [F]) * fm.x0
    assert np.max(np.abs(Jf - J)) <= 2e-3 * np.max(np.abs(J))


def test_one_sided_at_a_bound_and_zero_step(model):
    comb, p = model
    s = _setups()[0]
    spec = comb.specs()["eccentric.F_e"]
    at_upper = p.replace({"eccentric.F_e": spec.upper})
    fm = ForwardModel(comb, at_upper, [s], model_free(comb, at_upper, ["eccentric.F_e"]))
    x = fm.x0
    f0 = fm.forces(x)
    h = 1e-4 * x[0]
    J = fm.jacobian(x, f0, steps=[h], central=True)
    below = forces_at(comb, at_upper.replace({"eccentric.F_e": spec.upper - h}), [s])[0]
    # backward: the bound is not crossed (equal up to the rounding of x - h)
    assert np.allclose(J[:, 0], (f0[0] - below) / h, rtol=1e-9, atol=0.0)
    above = forces_at(comb, p.replace({"eccentric.F_e": spec.upper - 2 * h}), [s])[0]
    assert not np.allclose(J[:, 0], (below - above) / h, rtol=1e-6, atol=0.0)
    assert not fm.jacobian(x, f0, steps=[0.0]).any()


def test_fit_problem_from_trials_recovers_known_values(model):
    comb, p = model
    truth = p.replace({"ce.A_rel0": p.flat()["ce.A_rel0"] * 1.2})
    setups = _setups()
    data = forces_at(comb, truth, setups)
    problem = FitProblem.from_trials(comb, p, setups, data, ["ce.A_rel0"], weighting="point")
    # each trial's switching window is around its own nominal protocol
    assert problem.names == ["ce.A_rel0", "switch.short.t_on", "switch.short.t_off",
                             "switch.long.t_on", "switch.long.t_off"]
    assert problem.lower[3] == pytest.approx(0.15) and problem.upper[2] == pytest.approx(0.85)
    res = fit_problem(problem, starts=1, max_nfev=30)
    assert res.ok
    assert res.values["ce.A_rel0"] == pytest.approx(truth.flat()["ce.A_rel0"], rel=1e-5)
    assert res.values["switch.long.t_on"] == pytest.approx(0.2, abs=1e-6)
    assert res.sse < 1e-8
