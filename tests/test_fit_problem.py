"""The fit problem: weights, switching-time windows, the structured Jacobian, robustness."""
from __future__ import annotations

import numpy as np
import pytest

import musclebench as mb
from musclebench.forward import FD_REL_STEP, FD_SWITCH_STEP
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.errors import FitError
from musclebench.fit.problem import FitProblem


@pytest.fixture(scope="module")
def piglet():
    return mb.load_dataset(mb.data.default_dataset_path())


def test_free_parameters_windows_and_weights(piglet):
    ds = piglet.subset(["h085", "h110"])
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    p = FitProblem(ds, comb, window=(0.01, 0.03))
    assert p.names[: p.n_model] == comb.fitted_by_default()
    assert "activation.eta" not in p.names  # exclusive with c, c is the default
    sw = p.free[p.n_model:]
    assert [q.name for q in sw] == ["switch.h085.t_on", "switch.h085.t_off",
                                    "switch.h110.t_on", "switch.h110.t_off"]
    assert sw[0].lower == pytest.approx(0.09) and sw[0].upper == pytest.approx(0.13)
    assert sw[1].lower == pytest.approx(1.09) and sw[1].upper == pytest.approx(1.13)
    assert p.sqrt_w == [1.0, 1.0]  # equal trial sizes
    assert len(FitProblem(ds, comb, switching="shared").names) == p.n_model + 2
    assert len(FitProblem(ds, comb, switching="fixed").names) == p.n_model
    with pytest.raises(FitError, match="product"):
        FitProblem(ds, comb, fit=["activation.c", "activation.eta"])


def test_trial_weighting_gives_every_trial_the_same_weight(tmp_path):
    comb = "hatze/haeufle2014/haeufle2014"
    ds = synthetic_dataset(comb, {"a": 0.0541, "b": 0.0615}, _meta(comb), preset="piglet",
                           dt=5e-3)
    # thin trial b to every 3rd point
    a, b = ds.trials
    b = mb.data.Trial(b.id, b.l_mtc, b.time[::3], b.force[::3])
    ds2 = mb.data.Dataset(None, ds.metadata, (a, b))
    p = FitProblem(ds2, mb.combination(*comb.split("/")))
    n_a, n_b = a.time.size, b.time.size
    w = np.array(p.sqrt_w) ** 2
    assert w * np.array([n_a, n_b]) == pytest.approx([(n_a + n_b) / 2] * 2)
    assert FitProblem(ds2, mb.combination(*comb.split("/")), weighting="point").sqrt_w == [1, 1]


def test_structured_jacobian_matches_plain_finite_differences(piglet):
    ds = piglet.subset(["h091", "h108"])
    comb = mb.combination("zajac", "haeufle2014", "haeufle2014")
    p = FitProblem(ds, comb)
    x = p.x0.copy()  # preset
    x[p.names.index("switch.h091.t_on")] += 0.003
    r0 = p.residuals(x)
    p.jacobian_method = "fd"  # the forward differences (the fallback of a stiff trial)
    J = p.jacobian(x, r0)
    # switching-time columns touch their own trial only
    n0 = ds.trials[0].time.size
    j = p.names.index("switch.h108.t_off")
    assert np.all(J[:n0, j] == 0.0) and np.any(J[n0:, j] != 0.0)
    # plain forward differences over the whole residual vector
    for name in ("ce.A_rel0", "activation.tau", "switch.h091.t_on"):
        j = p.names.index(name)
        # the forward model's own step (forward.py), so the columns must agree exactly
        h = FD_SWITCH_STEP if name.startswith("switch") else \
            FD_REL_STEP * max(abs(x[j]), 1e-3 * (p.upper[j] - p.lower[j]))
        xp = x.copy()
        xp[j] += h
        col = (p.residuals(xp) - r0) / h
        assert np.max(np.abs(J[:, j] - col)) <= 1e-6 * max(1.0, np.max(np.abs(col)))


def _meta(comb):
    return dict(name="syn", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", comb))


def test_kernel_rejects_stages_at_negative_ce_length():
    """Regression: a trial Runge-Kutta stage at l_CE < 0 (F_isom underflows to 0, so
    B_rel,e = 0) raised ZeroDivisionError out of the compiled kernel and failed the whole
    combination ("ZeroDivisionError raised in sub-model code"). It must be a rejected step."""
    comb = "hatze/haeufle2014/haeufle2014"
    ds = synthetic_dataset(comb, {"a": 0.0541, "b": 0.0615, "c": 0.0677}, _meta(comb),
                           preset="piglet", dt=4e-3, seed=7)
    p = FitProblem(ds, mb.combination("zajac", "haeufle2014", "haeufle2014"))
    vals = {"ce.A_rel0": 0.012448451840754651, "ce.B_rel0": 0.7971215625552442,
            "activation.q0": 0.0018014497971546352, "activation.tau": 0.028806005204352187,
            "activation.beta": 0.33227386904027756, "eccentric.S_e": 9.751664400628815,
            "eccentric.F_e": 2.97253573996948, "series.D_SE": 0.021683396823658142,
            "series.R_SE": 0.28061592511851846, "switch.a.t_on": 0.1427757766897326,
            "switch.a.t_off": 1.0800021136695448, "switch.b.t_on": 0.10124793683705358,
            "switch.b.t_off": 1.1194108334143547, "switch.c.t_on": 0.08684258522984804,
            "switch.c.t_off": 1.1496392272992926}
    x = np.array([vals[n] for n in p.names])
    compiled = p.simulate_trial(x, 2)
    from musclebench.simulate import simulate_ice

    python = simulate_ice(p.combination, p.model_parameters(x), p.trials[2].l_mtc,
                          p.protocols(x)[2], times=p.times[2], backend="python").F_MTC
    assert np.max(np.abs(compiled - python)) < 1e-3
