"""Parameter-subset selection: on synthetic data generated with one parameter at its preset
value and the others away from theirs, backward selection holds exactly that one (and keeps
all three when none is at its preset), forward selection frees exactly the others, and the
sensitivity-based prediction of a candidate's criterion change matches its fit."""
import csv
import io
import json
from dataclasses import replace

import numpy as np
import pytest

import musclebench as mb
from musclebench.comparison import Ranking, problem_for
from musclebench.data.dataset import write_dataset
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.subsets import select_subsets

from conftest import run_cli

TRUTH = "zajac/haeufle2014/haeufle2014"
POOL = ["activation.tau", "activation.beta", "ce.A_rel0"]
# piglet preset: tau 0.025 s, beta 0.5, A_rel0 0.1
AWAY = {"activation.tau": 0.04, "ce.A_rel0": 0.15}
SETTINGS = dict(starts=2, max_starts=2, switching="fixed", fit=POOL)


def _dataset(values, seed=3):
    meta = dict(name="subsets", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0640, "c": 0.0664}, meta,
                             preset="piglet", values=values, dt=5e-3, noise_sd=0.05, seed=seed,
                             on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))


@pytest.fixture(scope="module")
def frozen():
    """beta generated at its preset value, tau and A_rel0 away from theirs."""
    ds = _dataset(AWAY)
    comb = mb.combination(*TRUTH.split("/"))
    ranking = mb.compare(ds, combos=[comb], **SETTINGS)
    return ds, comb, ranking


@pytest.mark.parametrize("seed", [3, 11])
def test_backward_selection_drops_the_frozen_parameter(seed):
    ds = _dataset(AWAY, seed=seed)
    comb = mb.combination(*TRUTH.split("/"))
    ranking = mb.compare(ds, combos=[comb], **SETTINGS)
    sel = select_subsets(ds, ranking, [comb], "backward").selections[comb.name]
    assert sel.status == "ok"
    assert sel.held == ["activation.beta"] and sel.path() == ["activation.beta"]
    assert sel.held_values["activation.beta"] == pytest.approx(0.5)
    assert sel.result.values["activation.beta"] == pytest.approx(0.5)
    # the fitted values of the others are those the data were generated with
    assert sel.result.values["activation.tau"] == pytest.approx(0.04, rel=0.02)
    assert sel.result.values["ce.A_rel0"] == pytest.approx(0.15, rel=0.02)
    # one parameter fewer: the criterion gains at most its penalty of 2
    assert -2.0 <= sel.criterion - sel.full_criterion < 0.0
    # the last step tried holding each remaining parameter and every one made it worse
    last = sel.steps[-1]
    assert last.chosen is None
    assert {c.parameter for c in last.candidates} == set(AWAY)
    assert all(c.status == "ok" and c.delta > 10 for c in last.candidates)


def test_backward_selection_keeps_every_parameter_when_none_is_at_its_preset():
    ds = _dataset(dict(AWAY, **{"activation.beta": 0.8}))
    comb = mb.combination(*TRUTH.split("/"))
    ranking = mb.compare(ds, combos=[comb], **SETTINGS)
    sel = select_subsets(ds, ranking, [comb], "backward").selections[comb.name]
    assert sel.held == [] and sel.selected == POOL
    assert len(sel.steps) == 1 and sel.n_fits == len(POOL)
    assert sel.criterion == pytest.approx(sel.full_criterion)


def test_forward_selection_frees_the_parameters_away_from_their_presets(frozen):
    ds, comb, ranking = frozen
    result = select_subsets(ds, ranking, [comb], "forward")
    sel = result.selections[comb.name]
    assert sel.status == "ok"
    assert sorted(sel.selected) == sorted(AWAY) and sel.held == ["activation.beta"]
    assert sel.steps[0].free == []  # started from every parameter held
    assert sel.steps[-1].candidates[0].parameter == "activation.beta"
    assert sel.steps[-1].candidates[0].delta > 0.0  # freeing beta does not pay
    assert result.held_counts() == {"activation.beta": 1}


def test_predicted_change_matches_the_fitted_one(frozen):
    ds, comb, ranking = frozen
    sel = select_subsets(ds, ranking, [comb], "backward").selections[comb.name]
    first = sel.steps[0]
    # the frozen parameter is predicted to cost least, and the prediction (Wald, from the
    # Jacobian at the optimum) is close to the fit for a nearly linear direction
    assert first.candidates[0].parameter == "activation.beta"
    assert first.candidates[0].predicted == pytest.approx(first.candidates[0].delta, abs=0.3)
    # the ones away from the preset are predicted to cost far more than the penalty saves
    assert all(c.predicted > 100 for c in first.candidates[1:])
    # and the same order holds after the first step (the prediction is re-made there)
    last = {c.parameter: c for c in sel.steps[-1].candidates}
    for c in last.values():
        assert c.predicted == pytest.approx(c.delta, rel=0.25)


def test_compare_cli_subsets_writes_table_report_and_resumes(tmp_path, frozen):
    ds = frozen[0]
    write_dataset(ds, tmp_path / "data")
    out = tmp_path / "out"
    args = ["compare", str(tmp_path / "data"), "--activation", "zajac", "--eccentric",
            "haeufle2014", "--series", "haeufle2014", "--fit", *POOL, "--switching", "fixed",
            "--starts", "2", "--max-starts", "2", "--jobs", "1", "--subsets", "backward",
            "--output", str(out)]
    first = run_cli(args, timeout=300)
    assert first.returncode == 0, first.stderr
    assert "backward selection holds at the preset value: activation.beta in 1 of 1" \
        in first.stdout
    (row,) = csv.DictReader(io.StringIO((out / "subsets.csv").read_text()))
    assert row["held"] == "activation.beta" and row["path"] == "activation.beta"
    assert row["free"] == "activation.tau, ce.A_rel0" and row["k"] == "2"
    report = (out / "report.md").read_text()
    assert "## Parameter subsets (backward selection)" in report
    saved = json.loads((out / "ranking.json").read_text())["subsets"]
    assert saved["selections"][TRUTH]["held"] == ["activation.beta"]
    # resumed: the saved search is reused, not redone
    (saved_file,) = (out / "subsets").glob("*.backward.json")
    stamp = saved_file.stat().st_mtime_ns
    again = run_cli(args + ["--resume"], timeout=300)
    assert again.returncode == 0, again.stderr
    assert saved_file.stat().st_mtime_ns == stamp
    assert json.loads((out / "ranking.json").read_text())["subsets"]["selections"][TRUTH][
        "held"] == ["activation.beta"]


def test_unknown_direction_is_a_clear_error(tmp_path, frozen):
    ds = frozen[0]
    write_dataset(ds, tmp_path / "data")
    res = run_cli(["compare", str(tmp_path / "data"), "--subsets", "sideways"])
    assert res.returncode == 2 and "--subsets" in res.stderr and "Traceback" not in res.stderr


def test_a_subset_that_fits_better_exposes_and_repairs_a_missed_optimum(frozen):
    """A nested subset cannot fit better than its superset: when it does, the superset's fit
    missed its optimum, and the search refits it from the subset's optimum and says so."""
    ds, comb, ranking = frozen
    good = ranking.results[comb.name]
    problem = problem_for(ds, comb, ranking.settings)
    values = dict(good.values, **{"activation.tau": 0.03})  # a point off the optimum
    r = problem.residuals(np.array([values[n] for n in problem.names]))
    poor = replace(good, values=values, sse=float(r @ r))
    assert poor.sse > 2 * good.sse
    spoiled = Ranking(ranking.dataset_name, ranking.dataset_hash, ranking.settings,
                      {comb.name: poor})
    result = select_subsets(ds, spoiled, [comb], "backward")
    sel = result.selections[comb.name]
    missed = sel.full_missed
    assert missed is not None and missed["sse_before"] == pytest.approx(poor.sse)
    assert missed["sse_after"] == pytest.approx(good.sse, rel=1e-4)
    assert any(s.startswith(f"warning: the comparison's fit of {comb.name} missed")
               for s in result.sentences())
    # and the search then goes on as from the good fit
    assert sel.held == ["activation.beta"]
