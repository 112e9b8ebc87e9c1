"""Evidence a referee can check: why starts stopped, bound hits, residual-corrected criteria,
and the verdict. Expectations come from the noise that generated the data (its known
autocorrelation) and from hand computations, not from the implementation."""
import math

import numpy as np
import pytest

import musclebench as mb
from musclebench.comparison import rank_rows
from musclebench.fit import criteria, optimise
from musclebench.fit.optimise import fit_problem
from musclebench.fit.problem import FitProblem
from musclebench.forward import TrialSetup, forces_at
from musclebench.simulate import Protocol
from musclebench.verdict import verdict

HATZE = ("hatze", "haeufle2014", "haeufle2014")


def _setups(dt=2e-3):
    prot = Protocol(0.1, 1.1, 1.5)
    return [TrialSetup(f"t{i}", l, np.arange(0, 1.5 + dt / 2, dt), prot)
            for i, l in enumerate((0.0560, 0.0633))]


def _ar1(n, rho, sd, rng):
    e = np.empty(n)
    e[0] = rng.normal(0.0, sd)
    innov = sd * math.sqrt(1 - rho * rho)
    for t in range(1, n):
        e[t] = rho * e[t - 1] + rng.normal(0.0, innov)
    return e


def test_lag1_and_effective_size_by_hand():
    assert criteria.lag1_autocorrelation([1.0, -1.0, 1.0, -1.0]) == pytest.approx(-0.75)
    assert criteria.effective_size(100, 0.9) == pytest.approx(100 * 0.1 / 1.9)
    assert criteria.effective_size(100, -0.5) == 100.0  # not credited beyond n
    assert criteria.effective_size(100, math.nan) == 100.0
    # N_eff enters the likelihood term only
    assert criteria.aic_eff(2.0, 10, 3, 10) == pytest.approx(criteria.aic(2.0, 10, 3))
    assert criteria.bic_eff(2.0, 10, 3, 5) == pytest.approx(5 * math.log(0.2) + 3 * math.log(5))


@pytest.fixture(scope="module")
def nested_fits():
    """hatze/haeufle2014/haeufle2014 and its special case constant-damping (R_SE = 1) fitted
    to the same clean ICEs plus white or AR(1) (rho = 0.9) noise of the same sd."""
    comb = mb.combination(*HATZE)
    nested = mb.combination("hatze", "haeufle2014", "constant-damping")
    p = comb.parameters("piglet")
    setups = _setups()
    clean = forces_at(comb, p, setups)
    out = {}
    for kind in ("white", "ar1"):
        rng = np.random.default_rng(11)
        if kind == "white":
            data = [f + rng.normal(0.0, 0.05, f.size) for f in clean]
        else:
            data = [f + _ar1(f.size, 0.9, 0.05, rng) for f in clean]
        results = []
        for c in (comb, nested):
            base = c.parameters("piglet")
            names = ["ce.A_rel0", "series.D_SE"] + (["series.R_SE"] if c is comb else [])
            problem = FitProblem.from_trials(c, base, setups, data, names, switching="fixed",
                                             weighting="point")
            results.append(fit_problem(problem, starts=1, max_nfev=40))
        out[kind] = results
    return out


def test_corrected_criteria_agree_with_naive_ones_for_white_noise(nested_fits):
    rows = rank_rows(nested_fits["white"])
    n = rows[0]["n"]
    assert rows[0]["n_eff"] / n > 0.9
    for r in rows:
        assert r["delta_aic_eff"] == pytest.approx(r["delta_aic"], rel=0.1, abs=0.5)


def test_corrected_delta_aic_shrinks_by_n_eff_over_n_for_ar1_noise(nested_fits):
    rows = rank_rows(nested_fits["ar1"])
    n = rows[0]["n"]
    expected = (1 - 0.9) / (1 + 0.9)  # the generating process, not the estimate
    assert rows[0]["n_eff"] / n == pytest.approx(expected, rel=0.35)
    by = {r["combination"]: r for r in rows}
    full, nested = by["/".join(HATZE)], by["hatze/haeufle2014/constant-damping"]
    naive = nested["aic"] - full["aic"]
    corr = nested["aic_eff"] - full["aic_eff"]
    dk = nested["k"] - full["k"]
    # the likelihood part of the difference shrinks by N_eff/N; the naive one is as large as
    # the white-noise one would make it
    assert (corr - 2 * dk) == pytest.approx((naive - 2 * dk) * rows[0]["n_eff"] / n, rel=1e-9)
    assert abs(corr - 2 * dk) < 0.6 * abs(naive - 2 * dk)


def _one_trial_problem() -> FitProblem:
    """A_rel0 and S_e of Hatze fitted to one noisy simulated trial (truth A_rel0 = 0.12)."""
    comb = mb.combination(*HATZE)
    p = comb.parameters("piglet")
    setups = _setups(5e-3)[:1]
    truth = p.replace({"ce.A_rel0": 0.12})
    rng = np.random.default_rng(2)
    data = [f + rng.normal(0.0, 0.01, f.size) for f in forces_at(comb, truth, setups)]
    return FitProblem.from_trials(comb, p, setups, data, ["ce.A_rel0", "eccentric.S_e"],
                                  switching="fixed")


def test_stop_reasons_budget_and_converged():
    problem = _one_trial_problem()
    short = fit_problem(problem, starts=1, max_nfev=1)  # no run can take a step
    assert short.start_stops == ["budget"] and short.n_converged == 0
    assert short.start_criteria == ["budget"]
    full = fit_problem(problem, starts=2, max_nfev=60)
    assert full.start_stops == ["converged", "converged"]
    assert set(full.start_criteria) <= {"gtol", "ftol", "xtol", "ftol+xtol"}
    assert full.n_best_converged == 2
    assert full.values["ce.A_rel0"] == pytest.approx(0.12, rel=1e-2)


def test_a_start_converges_only_when_a_restart_cannot_improve_it(monkeypatch):
    # SciPy's step test made so loose that its first run stops far from the optimum: that
    # run alone is not an optimum; the restarts carry it there and then show it converged
    problem = _one_trial_problem()
    reference = fit_problem(problem, starts=1)
    monkeypatch.setattr(optimise, "XTOL", 0.3)
    monkeypatch.setattr(optimise, "RESTARTS", 0)
    single = fit_problem(problem, starts=1)
    assert single.start_criteria == ["xtol"] and single.start_stops == ["budget"]
    assert single.sse > reference.sse * (1 + 1e-3)  # SciPy stopped it far from the optimum
    monkeypatch.setattr(optimise, "RESTARTS", 20)
    restarted = fit_problem(problem, starts=1)
    assert restarted.start_stops == ["converged"]
    assert restarted.sse == pytest.approx(reference.sse, rel=1e-5)


def test_starts_far_behind_the_best_are_abandoned_not_refined(monkeypatch):
    problem = _one_trial_problem()
    # max_nfev 2: the first runs end short of the optimum, at different SSEs
    normal = fit_problem(problem, starts=3, max_nfev=2)
    assert "abandoned" not in normal.start_stops
    monkeypatch.setattr(optimise, "ABANDON_RATIO", 1.0)  # anything behind the best
    strict = fit_problem(problem, starts=3, max_nfev=2)
    best = min(range(3), key=lambda i: strict.start_sse[i])
    assert strict.start_stops[best] == "converged"
    others = [strict.start_stops[i] for i in range(3) if i != best]
    assert "abandoned" in others
    # the lowest first run is refined first, so the optimum is the same
    assert strict.sse == pytest.approx(normal.sse, rel=1e-6)


def test_fit_pushed_against_a_bound_is_flagged_with_errors_for_the_rest():
    comb = mb.combination(*HATZE)
    p = comb.parameters("piglet").replace({"series.R_SE": 0.0})  # at its lower bound
    setups = _setups(4e-3)
    at0 = forces_at(comb, p, setups)
    at5 = forces_at(comb, p.replace({"series.R_SE": 0.05}), setups)
    rng = np.random.default_rng(5)
    # data as if R_SE were -0.05: the optimum lies beyond the bound
    data = [2 * a - b + rng.normal(0.0, 0.01, a.size) for a, b in zip(at0, at5)]
    problem = FitProblem.from_trials(comb, p.replace({"series.R_SE": 0.3}), setups, data,
                                     ["ce.A_rel0", "series.R_SE"], switching="fixed",
                                     weighting="point")
    res = fit_problem(problem, starts=1, max_nfev=40)
    assert res.ok
    assert res.at_bound == {"series.R_SE": "lower"}
    assert res.stderr["series.R_SE"] is None
    # the other's standard error: s sqrt((J^T J)^-1) over its own column, by hand
    x = np.array([res.values[n] for n in problem.names])
    r = problem.residuals(x)
    J = problem.jacobian(x, r)[:, :1]
    s2 = float(r @ r) / (problem.n_points - 2)
    naive = math.sqrt(s2 / float(J[:, 0] @ J[:, 0]))
    assert res.stderr_naive["ce.A_rel0"] == pytest.approx(naive, rel=1e-6)
    # the reported one counts the residuals' information for N_eff, not N, points
    assert res.stderr_n_eff == res.n_eff < problem.n_points
    assert res.stderr["ce.A_rel0"] == pytest.approx(
        naive * math.sqrt(problem.n_points / res.n_eff), rel=1e-6)
    row = rank_rows([res])[0]
    assert row["at_bound"] == "series.R_SE (lower)"


def test_verdict_sums_weights_per_sub_model_and_says_when_undecided():
    def row(comb, w, wn):
        a, e, s = comb.split("/")
        return {"status": "ok", "combination": comb, "activation": a, "eccentric": e,
                "series": s, "weight_eff": w, "akaike_weight": wn, "n_eff": 50.0, "n": 500}

    rows = [row("zajac/x/s1", 0.60, 0.9), row("zajac/y/s1", 0.38, 0.1),
            row("hatze/x/s1", 0.02, 0.0)]
    v = verdict(rows)
    act, ecc, ser = v.roles
    assert act.favoured == "zajac" and act.decided and act.weights["zajac"] == pytest.approx(0.98)
    assert ecc.favoured == "x" and not ecc.decided
    assert ecc.weights == pytest.approx({"x": 0.62, "y": 0.38})
    assert "cannot decide between x (0.62), y (0.38)" in ecc.sentence()
    assert ser.sentence() == "series: only s1 was compared"
    assert any("N_eff = 50 effective of N = 500" in x for x in v.sentences())
    assert "bootstrap of the verdict not run (--bootstrap N)" in v.sentences()


def test_unconverged_warning_only_for_fits_that_could_change_the_lead(capsys):
    from musclebench.cli.compare import _warn_unconverged
    from musclebench.comparison import CompareSettings, Ranking
    from musclebench.fit.optimise import FitResult

    def fit(name, sse, start_sse, stops):
        return FitResult(name, tuple(name.split("/")), "ok", sse=sse, n_points=1000, k=5,
                         n_starts=len(start_sse), n_best=sum(s <= sse * 1.001 for s in start_sse),
                         start_sse=start_sse, start_stops=stops, n_eff=1000.0)

    lead = fit("a/x/s", 100.0, [100.0, 100.0, 100.0, 100.0], ["converged"] * 4)
    close = fit("b/x/s", 100.2, [100.2, 130.0, 140.0, 150.0], ["budget"] + ["converged"] * 3)
    far = fit("c/x/s", 200.0, [200.0, 300.0, 310.0, 320.0], ["budget"] * 4)
    _warn_unconverged(Ranking("d", "h", CompareSettings(), {f.combination: f
                                                            for f in (lead, close, far)}))
    err = capsys.readouterr().err
    assert "at most half of the starts reached the best optimum for b/x/s;" in err
    assert "the best start of b/x/s stopped at the evaluation budget" in err
    assert "c/x/s" not in err and "a/x/s" not in err


def test_report_counts_scipy_tests_over_converged_starts_only():
    from musclebench.fit.optimise import FitResult
    from musclebench.report.compare_report import _stops_summary

    res = FitResult("a/b/c", ("a", "b", "c"), "ok", start_sse=[1.0, 1.0, 2.0, 3.0],
                    start_stops=["converged", "converged", "budget", "abandoned"],
                    start_criteria=["ftol", "xtol", "xtol", "ftol"], n_rejected=2)
    assert _stops_summary(res) == ("2 converged (1 by ftol, 1 by xtol), 1 abandoned, 1 budget; "
                                   "2 start points could not be simulated")
