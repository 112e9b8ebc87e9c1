"""Model recovery: on synthetic data the generating combination wins and its parameters return.

These fits are the heaviest in the suite (about 30-40 s of CPU in total); they use one start
from the preset (the multi-start design is exercised in test_compare_executors/resume).
"""
from __future__ import annotations


import pytest

import musclebench as mb
from musclebench.comparison import compare
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset

#: The dynamic parameters of MODEL.md §7 (CE concentric/eccentric and activation), which the
#: seed paper fitted; checked within 5 % (S_e: 2 standard errors or 5 %, whichever is wider).
DYNAMIC = ("ce.A_rel0", "ce.B_rel0", "activation.m", "activation.c", "activation.k",
           "activation.nu", "activation.q0", "eccentric.S_e", "eccentric.F_e")
#: Serial damping, fitted too but weakly identified (MODEL.md §8: sensitivities 0.12 and 0.05).
DAMPING = ("series.D_SE", "series.R_SE")


@pytest.fixture(scope="module")
def piglet():
    return mb.load_dataset(mb.data.default_dataset_path())


@pytest.fixture(scope="module")
def piglet_ranking(piglet):
    # all 12 built-in combinations, one start each (about 30 s of CPU)
    return compare(piglet, activation=["hatze", "zajac"],
                   eccentric=["haeufle2014", "exponential"],
                   series=["haeufle2014", "constant-damping", "undamped"], starts=1, jobs=2)


def test_true_combination_ranks_first(piglet, piglet_ranking):
    truth = piglet.truth
    rows = piglet_ranking.rows
    assert len(rows) == 12
    # the undamped exponential branch is too stiff near its asymptote at these lengths
    for r in rows:
        assert r["status"] == "ok" or r["message"], r
    assert sum(r["status"] == "ok" for r in rows) >= 10
    assert rows[0]["combination"] == truth.combination == "hatze/haeufle2014/haeufle2014"
    assert rows[1]["delta_aic"] > 10  # decisively, not by a hair
    # the residual is the noise: RMSE within 5 % of sd 0.05 N
    assert rows[0]["rmse_N"] == pytest.approx(truth.noise_sd, rel=0.05)


def test_recovered_parameters_and_switching_times(piglet, piglet_ranking):
    truth = piglet.truth
    best = piglet_ranking.best
    report = []
    for name in DYNAMIC:
        fitted, true, se = best.values[name], truth.parameters[name], best.stderr[name]
        tol = 0.05 * abs(true)
        if name == "eccentric.S_e":
            tol = max(tol, 2 * se)
        report.append(f"{name}: {fitted:.6g} vs {true:.6g} ({100 * (fitted / true - 1):+.2f} %, "
                      f"se {se:.3g})")
        assert abs(fitted - true) <= tol, report[-1]
    for name in DAMPING:
        fitted, true, se = best.values[name], truth.parameters[name], best.stderr[name]
        # On this noise realisation D_SE comes out 0.333 (+11 %, 2.9 se): the optimum itself,
        # not a convergence failure (every start of a 4-start fit agrees to 1e-8). Check the
        # weak parameters statistically: within 4 reported standard errors.
        assert se is not None and abs(fitted - true) <= 4 * se, (name, fitted, true, se)
    for tid, sw in truth.switching.items():
        assert abs(best.values[f"switch.{tid}.t_on"] - sw.t_on) < 2e-3, tid
        assert abs(best.values[f"switch.{tid}.t_off"] - sw.t_off) < 2e-3, tid
    # Akaike weight of the winner is essentially 1
    assert piglet_ranking.rows[0]["akaike_weight"] > 0.99
    print("\n".join(report))


def _meta(comb: str) -> dict:
    return dict(name="syn-" + comb.split("/")[0], description="synthetic test data",
                citation="none", provenance="tests/test_compare_recovery.py", species="pig",
                muscle="piglet MTC", fixed_parameters=fixed_parameters("piglet", comb))


@pytest.mark.parametrize("generator", ["zajac", "hatze"])
def test_generating_activation_model_wins(generator, tmp_path):
    comb = f"{generator}/haeufle2014/haeufle2014"
    ds = synthetic_dataset(comb, {"s": 0.0541, "m": 0.0615, "l": 0.0677}, _meta(comb),
                           preset="piglet", dt=4e-3, seed=11)
    mb.data.write_dataset(ds, tmp_path / "ds")
    ds = mb.load_dataset(tmp_path / "ds")
    ranking = compare(ds, activation=["hatze", "zajac"], eccentric=["haeufle2014"],
                      series=["haeufle2014"], starts=1, max_nfev=30)
    by_act = {ranking.results[r["combination"]].key[0]: r for r in ranking.rows}
    assert all(r["status"] == "ok" for r in ranking.rows), ranking.rows
    other = "hatze" if generator == "zajac" else "zajac"
    assert by_act[generator]["aic"] < by_act[other]["aic"]
    assert ranking.rows[0]["combination"] == comb
    assert ranking.rows[0]["rmse_N"] < 0.06  # at the noise level (sd 0.05 N)
