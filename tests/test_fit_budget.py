"""A budget that follows the evidence (docs/fitting.md): fits far behind after the first round
stop there, shown as ``behind``; ``--exhaustive`` refines them; warm starts from neighbouring
combinations; the exact Jacobian reaches the optimum the forward-difference one reaches."""
from __future__ import annotations

import json

import pytest

import musclebench as mb
from musclebench.comparison import CompareSettings, behind_by, compare, warm_values
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.fit.defaults import BEHIND_DELTA, WARM_STARTS
from musclebench.fit.optimise import FitResult

TRUTH = "hatze/haeufle2014/haeufle2014"
FOUR = (TRUTH, "hatze/haeufle2014/constant-damping", "zajac/haeufle2014/haeufle2014",
        "zajac/haeufle2014/constant-damping")
KW = dict(starts=2, max_starts=2, switching="fixed", fit=["ce.A_rel0", "eccentric.S_e",
                                                          "activation.tau"], max_nfev=30)


@pytest.fixture(scope="module")
def data():
    meta = dict(name="budget", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0664}, meta, preset="piglet",
                             dt=5e-3, noise_sd=0.05, seed=8)


def _combos():
    return [mb.combination(*c.split("/")) for c in FOUR]


@pytest.fixture(scope="module")
def runs(data):
    return (compare(data, combos=_combos(), jobs=1, **KW),
            compare(data, combos=_combos(), jobs=1, exhaustive=True, **KW))


def test_a_fit_far_behind_that_the_verdict_does_not_rest_on_stops_as_behind(runs):
    default, _ = runs
    rows = {r["combination"]: r for r in default.rows}
    behind = [n for n, r in rows.items() if r["budget"] == "behind"]
    # the worse of the two Zajac fits: far behind the Hatze data's truth, and neither the best
    # Zajac fit nor the best of its series element
    assert len(behind) == 1, {n: (r["budget"], r["delta_aic_eff"]) for n, r in rows.items()}
    name = behind[0]
    assert name.startswith("zajac/")
    res = default.results[name]
    assert res.budget == "behind" and res.behind > BEHIND_DELTA
    assert set(res.start_stops) <= {"behind", "failed"} and "behind" in res.start_stops
    assert f"{res.n_starts} starts; --exhaustive refines it" in res.message
    v = default.verdict()
    assert v.behind == [name] and name in " ".join(v.sentences())
    assert v.to_dict()["behind"] == [name]
    blob = json.loads(default.to_json())
    assert blob["fits"][name]["budget"] == "behind"
    # the others were refined to convergence
    for n, r in default.results.items():
        if n != name:
            assert "open" not in r.start_stops and r.budget != "behind", n


def test_exhaustive_refines_it_and_confirms_the_bound_and_the_verdict(runs):
    default, full = runs
    name = next(r["combination"] for r in default.rows if r["budget"] == "behind")
    assert all(r["budget"] != "behind" for r in full.rows)
    assert "open" not in full.results[name].start_stops
    # `behind` is a lower bound on the refined fit's corrected ΔAIC
    refined = next(r for r in full.rows if r["combination"] == name)
    assert refined["delta_aic_eff"] >= default.results[name].behind
    # refining it changes nothing the verdict says, and no leader's optimum
    assert [r["combination"] for r in default.rows][:3] == \
        [r["combination"] for r in full.rows][:3]
    for n in FOUR:
        if n != name:
            assert default.results[n].sse == pytest.approx(full.results[n].sse, rel=1e-6), n
    for a, b in zip(default.verdict().roles, full.verdict().roles):
        assert (a.role, a.favoured, a.decided) == (b.role, b.favoured, b.decided)


def test_the_same_on_two_workers(data, runs):
    default, _ = runs
    two = compare(data, combos=_combos(), jobs=2, **KW)
    assert [r["combination"] for r in two.rows] == [r["combination"] for r in default.rows]
    for n in FOUR:
        assert two.results[n].start_sse == default.results[n].start_sse, n
        assert two.results[n].values == default.results[n].values, n


def test_warm_starts_are_the_neighbours_optima_by_qualified_name():
    def res(name, sse, values):
        return FitResult(name, tuple(name.split("/")), "ok", values=values, sse=sse,
                         n_points=100, k=len(values))

    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    others = {
        "zajac/haeufle2014/haeufle2014": res("zajac/haeufle2014/haeufle2014", 2.0,
                                             {"ce.A_rel0": 0.2, "activation.tau": 0.03}),
        "hatze/exponential/haeufle2014": res("hatze/exponential/haeufle2014", 1.0,
                                             {"ce.A_rel0": 0.3, "activation.nu": 3.0}),
        "zajac/exponential/undamped": res("zajac/exponential/undamped", 0.5,
                                          {"ce.A_rel0": 0.4}),  # shares one sub-model only
        "hatze/haeufle2014/undamped": res("hatze/haeufle2014/undamped", 3.0,
                                          {"ce.A_rel0": 0.5}),
    }
    rows = [{"combination": n} for n in sorted(others, key=lambda n: others[n].sse)]
    warm = warm_values(comb, others, rows)
    assert len(warm) == WARM_STARTS == 2
    # the best-ranked neighbours first; the one sharing a single sub-model is no neighbour
    assert warm == [{"ce.A_rel0": 0.3, "activation.nu": 3.0},
                    {"ce.A_rel0": 0.2, "activation.tau": 0.03}]


def test_behind_by_is_what_halving_the_sse_could_not_win_back():
    # N_eff ln(SSE/2/N) + 2k - best, by hand: 50 ln(0.5 * 2/100) + 2*3 - (-400)
    row = {"n": 100, "n_eff": 50.0, "sse": 2.0, "k": 3}
    import math
    assert behind_by(row, -400.0) == pytest.approx(50 * math.log(0.01) + 6 + 400, rel=1e-12)


def test_the_exact_jacobian_reaches_the_forward_difference_optimum(data):
    comb = [mb.combination(*TRUTH.split("/"))]
    kw = dict(KW, fit=["ce.A_rel0", "eccentric.S_e", "activation.nu"])
    exact = compare(data, combos=comb, jobs=1, **kw)
    fd = compare(data, combos=comb, jobs=1, jacobian="fd", **kw)
    assert exact.results[TRUTH].sse == pytest.approx(fd.results[TRUTH].sse, rel=1e-6)
    assert CompareSettings().jacobian == "exact" and exact.settings.jacobian == "exact"
    with pytest.raises(mb.MusclebenchError, match="--jacobian"):
        compare(data, combos=comb, jacobian="symbolic", **kw)
