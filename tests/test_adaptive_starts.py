"""Adaptive multi-start: further starts only where they could change the leading group, until
three converged starts agree on the best optimum or the budget is spent."""
import pytest

import musclebench as mb
from musclebench.comparison import compare
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.fit.optimise import extend_fit, fit_problem
from musclebench.fit.problem import FitProblem

TRUTH = "hatze/haeufle2014/haeufle2014"
OTHER = "zajac/haeufle2014/haeufle2014"


@pytest.fixture(scope="module")
def dataset():
    meta = dict(name="adaptive", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0664}, meta, preset="piglet",
                             dt=5e-3, noise_sd=0.05, seed=8)


def _combos():
    return [mb.combination(*TRUTH.split("/")), mb.combination(*OTHER.split("/"))]


def test_stops_early_on_an_easy_problem(dataset):
    r = compare(dataset, combos=_combos(), starts=4, max_starts=16, max_nfev=60,
                switching="fixed", fit=["ce.A_rel0", "eccentric.S_e"], jobs=1)
    truth = r.results[TRUTH]
    assert truth.n_best_converged >= 3
    # its 4 starts and one warm start (the optimum of OTHER, which shares two of its
    # sub-models): no further start was needed
    assert truth.n_starts == 4 + 1
    assert r.results[OTHER].n_starts == 4 + 1  # far behind: warm-started, never extended


def test_keeps_going_while_starts_do_not_converge(dataset):
    # a budget of 1 evaluation per run: no run takes a step, so no start converges, and the
    # leading fit gets further starts, round after round, up to the budget; so does the
    # far-behind one, the only (so the best) Zajac fit, on which the verdict's activation
    # weights rest (a far-behind fit the verdict does not rest on gets none:
    # tests/test_adversarial_evidence.py)
    r = compare(dataset, combos=_combos(), starts=2, max_starts=7, max_nfev=1,
                switching="fixed", fit=["ce.A_rel0", "eccentric.S_e"], jobs=2)
    truth = r.results[TRUTH]
    assert truth.n_starts == 7 and truth.n_converged == 0
    assert set(truth.start_stops) <= {"budget", "abandoned"} and len(truth.start_sse) == 7
    assert "budget" in truth.start_stops
    assert truth.sse == min(truth.start_sse)
    assert r.results[OTHER].n_starts == 7
    assert r.rows[0]["starts_at_best"].endswith("/7")
    # max_starts = starts turns it off
    off = compare(dataset, combos=_combos(), starts=2, max_starts=2, max_nfev=2,
                  switching="fixed", fit=["ce.A_rel0", "eccentric.S_e"], jobs=1)
    assert off.results[TRUTH].n_starts == 2 + 1  # and the warm start from OTHER's optimum
    # extend="all": the far-behind fit is extended as well
    every = compare(dataset, combos=_combos(), starts=2, max_starts=7, max_nfev=1,
                    switching="fixed", fit=["ce.A_rel0", "eccentric.S_e"], jobs=1,
                    extend="all")
    assert every.results[OTHER].n_starts == 7 and every.results[TRUTH].n_starts == 7


def test_extension_is_the_same_in_one_go_or_in_steps(dataset):
    comb = mb.combination(*TRUTH.split("/"))
    problem = FitProblem(dataset, comb, fit=["ce.A_rel0", "eccentric.S_e"], switching="fixed")
    first = fit_problem(problem, starts=2, seed=1, max_nfev=3)
    one = extend_fit(problem, first, 4, 2, 1, 3)
    a = extend_fit(problem, first, 1, 2, 1, 3)
    b = extend_fit(problem, a, 3, 2, 1, 3)
    assert one.start_sse == b.start_sse and one.n_extra_drawn == b.n_extra_drawn == 4
    assert one.start_sse[:2] == first.start_sse and one.sse == min(one.start_sse)
    assert one.values == b.values


def test_max_starts_below_starts_is_refused(dataset):
    with pytest.raises(mb.errors.FitError, match="--max-starts must be at least --starts"):
        compare(dataset, combos=_combos(), starts=4, max_starts=2)


def test_a_round_that_adds_no_start_is_the_last(dataset, monkeypatch):
    # further starts that always fail must not be retried round after round
    import musclebench.comparison as comparison

    calls = []

    def failing(*args, **kwargs):
        calls.append(1)
        raise RuntimeError("no simulable point")

    monkeypatch.setattr(comparison, "extend_fit", failing)
    r = compare(dataset, combos=_combos(), starts=2, max_starts=8, max_nfev=2,
                switching="fixed", fit=["ce.A_rel0", "eccentric.S_e"], jobs=1)
    truth = r.results[TRUTH]
    # one round, one call for each fit (both are relied on by the verdict), no second round
    # (each fit has its 2 starts and 1 warm start, from the other's optimum)
    assert len(calls) == 2 and truth.n_starts == 3 and r.results[OTHER].n_starts == 3
    assert "further starts failed: no simulable point" in truth.message
