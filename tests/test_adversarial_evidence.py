"""Adversarial corpus, part 5: switching times and the evidence — no silently wrong number.

- Switching times that cross: on short stimulation trains (20-90 ms, as in the rat recordings)
  the default ±50 ms windows overlapped, fits ended with t_off before t_on and the forward model
  silently swapped them. Now the windows end at the midpoint of the stimulation in every mode
  and for every caller, the forward model refuses crossing times, and the truncation is said.
- One criterion everywhere: the ranking's order, ``Ranking.best``, the CLI's ``best:`` line,
  report.md and ranking.png follow AIC_eff (the naive AIC beside it).
- Standard errors: scaled by sqrt(N/N_eff) with the N_eff of the criteria, the naive ones kept.
- At a bound: one rule (the Gauss–Newton step from the optimum crosses the bound), not how
  close lmfit's bounded parametrisation happened to stop.
- Convergence of the losing families: every fit the verdict rests on gets further starts, and
  the verdict names one that is not converged as surely as the others.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import musclebench as mb
from musclebench.analyses import load_fit_values
from musclebench.cli import main
from musclebench.comparison import CompareSettings, Ranking, problem_for, rank_rows
from musclebench.data.dataset import write_dataset
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.errors import ParameterError, ProtocolError
from musclebench.files import dumps
from musclebench.fit.optimise import BOUND_NEAR, FitResult, bound_hits, fit_problem
from musclebench.fit.problem import FitProblem
from musclebench.forward import TrialSetup
from musclebench.report.compare_report import render_markdown
from musclebench.report.figures import ranking_figure
from musclebench.verdict import verdict

TRUTH = "hatze/haeufle2014/haeufle2014"
ZAJAC = "zajac/haeufle2014/haeufle2014"
ZAJAC_UNDAMPED = "zajac/haeufle2014/undamped"


def _short_trains(t_off: float = 0.12, seed: int = 2, t_end: float = 0.4):
    """Three ICEs of a 20 ms train (t_on 0.1 s), Hatze's truth, 2 ms sampling."""
    meta = dict(name="short-trains", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0615, "c": 0.0664}, meta,
                             preset="piglet",
                             protocol={"t_on": 0.1, "t_off": t_off, "t_end": t_end}, dt=2e-3,
                             noise_sd=0.05, seed=seed, on_delay=(0.003, 0.008),
                             off_delay=(0.002, 0.01))


@pytest.fixture(scope="module")
def short():
    return _short_trains()


@pytest.fixture(scope="module")
def short_dir(short, tmp_path_factory):
    path = tmp_path_factory.mktemp("short") / "ds"
    write_dataset(short, path)
    return path


def _windows(problem):
    """{trial (or None): ((lo, hi) of t_on, (lo, hi) of t_off)} of a fit problem."""
    out: dict = {}
    for p in problem.free:
        if p.kind in ("t_on", "t_off"):
            out.setdefault(p.trial, {})[p.kind] = (p.lower, p.upper, p.value)
    return out


# -- switching times: windows that cannot cross -------------------------------------------------
@pytest.mark.parametrize("switching", ["per-trial", "shared"])
def test_windows_of_every_caller_cannot_cross(short, switching):
    zajac = mb.combination(*ZAJAC.split("/"))
    settings = CompareSettings(switching=switching)
    problems = {
        "fit": problem_for(short, zajac, settings),
        # profiles and subsets hold parameters and start from an optimum
        "profile/subsets": problem_for(short, zajac, settings.holding({"ce.A_rel0": 0.2}),
                                       start={"switch.a.t_on": 0.2, "switch.a.t_off": 0.05,
                                              "switch.t_on": 0.2, "switch.t_off": 0.05}),
        # the cross-validation's held-out trial
        "cv": FitProblem(short.subset(["b"]), zajac, fit=[], switching=switching),
        # a bootstrap or recovery replicate
        "replicate": problem_for(short.subset(["a", "c"]), zajac, settings),
    }
    if switching == "per-trial":  # the analyses' refits (EMD's fit_switching, design verify)
        setups = [TrialSetup(t.id, t.l_mtc, t.time, short.trial_protocol(t.id))
                  for t in short.trials]
        problems["refit"] = FitProblem.from_trials(zajac, zajac.parameters("piglet"), setups,
                                                   [t.force for t in short.trials],
                                                   ["ce.A_rel0"], switching=switching)
    for who, problem in problems.items():
        windows = _windows(problem)
        assert windows, who
        for trial, w in windows.items():
            (on_lo, on_hi, on), (off_lo, off_hi, off) = w["t_on"], w["t_off"]
            assert on_hi <= off_lo, (who, trial, w)  # no point of the box has t_on > t_off
            assert on_hi == pytest.approx(0.11) and off_lo == pytest.approx(0.11)  # midpoint
            assert on_lo == pytest.approx(0.05) and off_hi == pytest.approx(0.17)  # ±50 ms
            assert on_lo <= on <= on_hi and off_lo <= off <= off_hi  # starts inside
        assert problem.window_notes and "midpoint" in problem.window_notes[0], who


def test_a_t_off_window_stops_at_the_end_of_the_recording():
    ds = _short_trains(t_off=0.38, t_end=0.4)
    problem = problem_for(ds, mb.combination(*ZAJAC.split("/")), CompareSettings())
    for w in _windows(problem).values():
        assert w["t_off"][1] == pytest.approx(0.4)  # not 0.43: no switch-off after the data
        assert w["t_on"][1] == pytest.approx(0.15)  # a 280 ms train: ±50 ms untouched
    assert any("end of the recording" in n for n in problem.window_notes)
    assert not any("midpoint" in n for n in problem.window_notes)


def test_the_forward_model_refuses_crossing_times_instead_of_swapping_them(short):
    problem = problem_for(short, mb.combination(*ZAJAC.split("/")), CompareSettings())
    x = problem.x0.copy()
    x[problem.names.index("switch.b.t_on")] = 0.115
    x[problem.names.index("switch.b.t_off")] = 0.105
    with pytest.raises(ProtocolError, match=r"trial 'b': switching times cross.*"
                                            r"switch\.b\.t_on, switch\.b\.t_off"):
        problem.protocols(x)
    with pytest.raises(ProtocolError):
        problem.residuals(x)
    x[problem.names.index("switch.b.t_off")] = 0.115  # equal is a (zero-length) stimulation
    assert problem.protocols(x)[1].t_off == 0.115


def test_short_trains_fit_without_crossing_and_the_cli_says_so(short_dir, tmp_path, capsys):
    # on these data the fit of Zajac's activation ended with t_off before t_on in trials b and
    # c (0.1332 > 0.1112, 0.1445 > 0.1097), and report.md listed them without comment
    out = tmp_path / "out"
    code = main(["compare", str(short_dir), "--activation", "zajac", "--eccentric",
                 "haeufle2014", "--series", "haeufle2014,undamped", "--starts", "2",
                 "--max-starts", "2", "--jobs", "1", "--output", str(out)])
    stdout, stderr = capsys.readouterr()
    assert code == 0 and "Traceback" not in stderr
    doc = json.loads((out / "ranking.json").read_text())
    for name, fit in doc["fits"].items():
        for t in "abc":
            on, off = fit["values"][f"switch.{t}.t_on"], fit["values"][f"switch.{t}.t_off"]
            assert on <= 0.11 + 1e-12 <= off + 2e-12, (name, t, on, off)
    assert "note: switching windows truncated at the midpoint of the stimulation" in stdout
    assert "3 of 3 trials: stimulation 20 ms against --window 0.05 0.05" in stdout
    assert any("midpoint" in n for n in doc["notes"])
    report = (out / "report.md").read_text()
    assert "- note: switching windows truncated at the midpoint" in report
    # one criterion: the order, the best line, the report and ranking.json agree on AIC_eff
    rows = doc["ranking"]
    assert doc["ranked_by"].startswith("AIC_eff")
    assert rows[0]["delta_aic_eff"] == 0.0 and [r["rank"] for r in rows] == [1, 2]
    assert f"best: {rows[0]['combination']} (lowest AIC_eff" in stdout
    assert "## Ranking (by AIC_eff)" in report
    assert f"The top 2 combinations ({rows[0]['combination']}, {rows[1]['combination']})" \
        in report
    # standard errors: both kinds, scaled by the ranking's N_eff
    n_eff = rows[0]["n_eff"]
    for fit in doc["fits"].values():
        assert fit["stderr_n_eff"] == pytest.approx(n_eff)
        for name, se in fit["stderr"].items():
            if se is not None:
                assert se == pytest.approx(fit["stderr_naive"][name]
                                           * math.sqrt(fit["n_points"] / n_eff), rel=1e-12)
    assert "naive std. error" in report and "stderr_naive" in (out / "parameters.csv").read_text()


def test_fitted_times_that_cross_are_refused_when_read_back(tmp_path):
    values = {"activation.tau": 0.03, "switch.ISOM06.t_on": 0.5601,
              "switch.ISOM06.t_off": 0.5400}
    res = FitResult("zajac/haeufle2014/haeufle2014", ("zajac", "haeufle2014", "haeufle2014"),
                    "ok", values=values, free=list(values), sse=1.0, n_points=10, k=3)
    f = tmp_path / "fit.json"
    f.write_text(dumps({"fingerprint": "-", "result": res.to_dict()}))
    with pytest.raises(ParameterError, match=r"switch\.ISOM06\.t_on = 0\.5601 s is after "
                                             r"switch\.ISOM06\.t_off = 0\.54 s"):
        load_fit_values(f)


# -- one criterion everywhere ---------------------------------------------------------------------
def _result(name: str, sse: float, k: int, n: int = 1000, n_eff: float = 50.0) -> FitResult:
    key = tuple(name.split("/"))
    return FitResult(name, key, "ok", sse=sse, n_points=n, k=k, n_eff=n_eff, n_starts=4,
                     n_best=4, start_sse=[sse] * 4, start_stops=["converged"] * 4)


def _disagreeing():
    """Naive AIC prefers the flexible fit by 38, AIC_eff (N_eff = 50 of 1000) the simple one
    by 7.6: by hand, AIC = N ln(SSE/N) + 2k, AIC_eff = N_eff ln(SSE/N) + 2k."""
    flexible = _result("zajac/haeufle2014/haeufle2014", 100.0, 10)
    simple = _result("zajac/haeufle2014/undamped", 105.0, 5)
    aic = {r.combination: 1000 * math.log(r.sse / 1000) + 2 * r.k for r in (flexible, simple)}
    eff = {r.combination: 50 * math.log(r.sse / 1000) + 2 * r.k for r in (flexible, simple)}
    assert aic[flexible.combination] < aic[simple.combination]
    assert eff[simple.combination] < eff[flexible.combination]
    return flexible, simple, eff


def test_order_rank_and_best_follow_the_corrected_criterion():
    flexible, simple, eff = _disagreeing()
    ranking = Ranking("d", "h", CompareSettings(), {r.combination: r for r in (flexible, simple)})
    rows = ranking.rows
    assert [r["combination"] for r in rows] == [simple.combination, flexible.combination]
    assert [r["rank"] for r in rows] == [1, 2]
    assert rows[0]["delta_aic_eff"] == 0.0
    assert rows[1]["delta_aic_eff"] == pytest.approx(eff[flexible.combination]
                                                     - eff[simple.combination])
    assert rows[0]["delta_aic"] > 30  # the naive criterion, still beside it
    assert ranking.best is ranking.results[simple.combination]
    assert ranking.criterion == "aic_eff"
    assert ranking.to_csv().splitlines()[1].split(",")[1] == simple.combination
    # without an effective sample size: the naive AIC, and said so
    naive = Ranking("d", "h", CompareSettings(),
                    {r.combination: r for r in (_result(flexible.combination, 100.0, 10,
                                                        n_eff=math.nan),
                                                _result(simple.combination, 105.0, 5,
                                                        n_eff=math.nan))})
    assert naive.criterion == "aic" and naive.best.combination == flexible.combination
    assert "the naive AIC" in naive.to_dict()["ranked_by"]
    v = naive.verdict()
    assert v.roles[2].weights[ "haeufle2014"] == pytest.approx(naive.rows[0]["akaike_weight"])
    assert "naive (no N_eff)" in v.roles[2].sentence()


def test_reading_the_best_fit_of_a_ranking_file_takes_the_corrected_best(tmp_path):
    # a ranking.json whose rows are in the naive order (as earlier versions wrote them)
    flexible, simple, _ = _disagreeing()
    for r in (flexible, simple):
        r.values, r.free = {"activation.tau": 0.03 if r is simple else 0.04}, ["activation.tau"]
    rows = sorted(rank_rows([flexible, simple]), key=lambda r: r["aic"])
    assert rows[0]["combination"] == flexible.combination
    f = tmp_path / "ranking.json"
    f.write_text(dumps({"ranking": rows, "fits": {r.combination: r.to_dict()
                                                  for r in (flexible, simple)}}))
    got = load_fit_values(f)
    assert got.combination == simple.combination and got.values["activation.tau"] == 0.03


def test_ranking_figure_and_report_show_the_corrected_criterion(short):
    flexible, simple, _ = _disagreeing()
    ranking = Ranking("d", "h", CompareSettings(), {r.combination: r for r in (flexible, simple)})
    fig = ranking_figure(ranking.rows, ranking.criterion)
    bars = [p.get_width() for p in fig.axes[0].patches]
    assert bars == pytest.approx([max(r["delta_aic_eff"], 1e-3) for r in ranking.rows])
    weights = [p.get_width() for p in fig.axes[1].patches]
    assert weights == pytest.approx([r["weight_eff"] for r in ranking.rows])
    naive_marks = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "ΔAIC (naive)"]
    assert list(naive_marks[0].get_xdata()) == pytest.approx(
        [max(r["delta_aic"], 1e-3) for r in ranking.rows])
    text = render_markdown(ranking, short, {})
    table = [ln for ln in text.splitlines() if ln.startswith("| 1 |") or ln.startswith("| 2 |")]
    assert simple.combination in table[0] and flexible.combination in table[1]
    assert "## Ranking (by AIC_eff)" in text


# -- standard errors on the evidence's N_eff ------------------------------------------------------
def test_standard_errors_use_the_n_eff_of_the_criteria():
    best = _result("zajac/haeufle2014/haeufle2014", 100.0, 10, n_eff=48.0)
    other = _result("zajac/haeufle2014/undamped", 300.0, 5, n_eff=20.0)
    best.stderr_naive = {"activation.tau": 0.0001}
    other.stderr_naive = {"activation.tau": 0.0002}
    ranking = Ranking("d", "h", CompareSettings(), {r.combination: r for r in (best, other)})
    # the criteria's N_eff is the lowest-SSE fit's (48), for every fit
    assert ranking.rows[0]["n_eff"] == 48.0
    for res, naive in ((best, 0.0001), (other, 0.0002)):
        got = ranking.results[res.combination]
        assert got.stderr_n_eff == 48.0
        assert got.stderr["activation.tau"] == pytest.approx(naive * math.sqrt(1000 / 48))
        assert got.stderr_naive["activation.tau"] == naive
    assert "sqrt(N/N_eff)" in ranking.to_dict()["stderr"]


# -- at a bound: the Gauss-Newton step, not the distance ------------------------------------------
@pytest.fixture(scope="module")
def one_parameter():
    """Noise-free ICEs of Hatze's truth (A_rel0 = 0.1), nominal switching times."""
    meta = dict(name="bound", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    ds = synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0664}, meta, preset="piglet",
                           protocol={"t_on": 0.1, "t_off": 0.4, "t_end": 0.6}, dt=4e-3,
                           noise_sd=0.0, seed=1, on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))
    comb = mb.combination(*TRUTH.split("/"))
    assert ds.truth.parameters["ce.A_rel0"] == 0.1

    def problem(upper: float) -> FitProblem:
        return FitProblem(ds, comb, fit=["ce.A_rel0"], switching="fixed",
                          bounds={"ce.A_rel0": (0.05, upper)})
    return problem


def test_an_optimum_beyond_the_bound_is_at_it_wherever_lmfit_stopped(one_parameter):
    problem = one_parameter(0.0995)  # the optimum, 0.1, lies beyond the bound
    span = 0.0995 - 0.05
    for gap in (5.4e-4, 7.5e-5, 5e-3):  # the stops seen on the measured curves, and farther
        x = np.array([0.0995 - gap * span])
        assert bound_hits(problem, x) == {"ce.A_rel0": "upper"}, gap
    res = fit_problem(problem, starts=1)
    assert res.at_bound == {"ce.A_rel0": "upper"} and res.stderr["ce.A_rel0"] is None
    # farther than BOUND_NEAR of the range: not a candidate (a fit does not stop there)
    assert bound_hits(problem, np.array([0.0995 - 2 * BOUND_NEAR * span])) == {}


def test_an_optimum_just_inside_the_bound_is_not_at_it(one_parameter):
    problem = one_parameter(0.100002)  # the optimum, 0.1, inside by 4e-5 of the range
    assert bound_hits(problem, np.array([0.1])) == {}
    res = fit_problem(problem, starts=1)
    assert res.values["ce.A_rel0"] == pytest.approx(0.1, rel=1e-5)
    assert res.at_bound == {} and res.stderr["ce.A_rel0"] is not None


# -- every fit the verdict rests on converges as surely as the winner ---------------------------
FOUR = (TRUTH, "hatze/haeufle2014/constant-damping", ZAJAC,
        "zajac/haeufle2014/constant-damping")


@pytest.fixture(scope="module")
def adaptive_data():
    meta = dict(name="adaptive", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0664}, meta, preset="piglet",
                             dt=5e-3, noise_sd=0.05, seed=8)


def _compare(dataset, **kw):
    combos = [mb.combination(*c.split("/")) for c in FOUR]
    # one evaluation per run: no start converges, so every fit extended runs to the budget
    return mb.compare(dataset, combos=combos, starts=2, max_nfev=1, switching="fixed",
                      fit=["ce.A_rel0", "eccentric.S_e"], jobs=1, **kw)


def test_the_fits_the_verdict_rests_on_get_further_starts_whatever_their_delta(adaptive_data):
    r = _compare(adaptive_data, max_starts=4)
    relied = {}
    for role in ("activation", "eccentric", "series"):
        for row in r.rows:  # the best fit of each sub-model of each role
            relied.setdefault((role, row[role]), row["combination"])
    relied_fits = set(relied.values())
    zajac_best = relied[("activation", "zajac")]
    assert next(row for row in r.rows if row["combination"] == zajac_best)[
        "delta_aic_eff"] > 100  # far behind: the leading-group rule alone never extends it
    for row in r.rows:
        n = r.results[row["combination"]].n_starts
        assert n == (4 if row["combination"] in relied_fits else 2), row["combination"]
    assert len(relied_fits) == 3  # the fourth, the worse Zajac fit, rests under nothing


def test_the_verdict_names_a_fit_it_rests_on_that_is_not_converged(adaptive_data):
    r = _compare(adaptive_data, max_starts=2)  # no further starts
    act = next(x for x in r.verdict().roles if x.role == "activation")
    names = {c for _, c, _ in act.unconverged}
    assert {row["combination"] for row in r.rows if row["activation"] == "zajac"} & names
    text = act.sentence()
    # 2 starts allowed: both must agree; each fit also had 2 warm starts (its neighbours'
    # optima), and none of its 4 starts converged
    assert "not converged as surely as the verdict needs (2 converged starts at the best SSE)" \
        in text and "(0/4 converged starts)" in text
    d = r.verdict().to_dict()["roles"]["activation"]["unconverged"]
    assert {u["combination"] for u in d} == names
    # hand-made rows: converged fits are not named; the default need is AGREE = 3
    rows = rank_rows(list(r.results.values()))
    for row in rows:
        row["converged_at_best"] = "3/4"
    assert all(not x.unconverged for x in verdict(rows).roles)
    zajac = [row for row in rows if row["activation"] == "zajac"]
    zajac[0]["converged_at_best"] = "2/4"  # the best Zajac fit: the activation sums rest on it
    zajac[1]["converged_at_best"] = "0/4"  # the worse one: nothing rests on it alone
    act = next(x for x in verdict(rows).roles if x.role == "activation")
    assert act.unconverged == [("zajac", zajac[0]["combination"], "2/4")]
