"""Experiment design for S_e: Fisher prediction and verification by refitting."""
import json

import numpy as np
import pytest

from musclebench import combination
from musclebench.analyses.design import (
    Candidate, candidate_grid, candidate_info, design, expected_se, standard_design, verify,
)
from musclebench.cli import main

NUIS = ["ce.A_rel0", "eccentric.F_e", "activation.m"]


@pytest.fixture(scope="module")
def model():
    comb = combination("hatze", "haeufle2014", "haeufle2014")
    return comb, comb.parameters("piglet")


@pytest.fixture(scope="module")
def small(model):
    comb, params = model
    cands = candidate_grid([0.054, 0.062, 0.066], durations=(0.2, 1.0), tails=(0.4,))
    return design(comb, params, "eccentric.S_e", NUIS, 0.05, 2e-3, cands, n_trials=4,
                  standard=standard_design()[::2], switching=False)


def test_information_matches_single_parameter_formula(model):
    comb, params = model
    c = Candidate(0.0633, 0.1, 1.1, 1.5)
    ci = candidate_info(comb, params, c, ["eccentric.S_e"], dt=1e-3, switching=False)
    from musclebench.analyses.sensitivity import force_jacobian
    _, J, _ = force_jacobian(comb, params, c.l_mtc, c.protocol, c.protocol.times(1e-3),
                             ["eccentric.S_e"])
    se = expected_se(ci.info, 0, 2.0, 0.05)
    assert se == pytest.approx(0.05 * 2.0 / np.linalg.norm(J[:, 0]), rel=1e-9)


def test_nuisance_and_switching_increase_se(model):
    comb, params = model
    c = [Candidate(0.0633, 0.1, 1.1, 1.5)]
    se1 = design(comb, params, nuisance=[], candidates=c, n_trials=1, standard=c,
                 switching=False).standard_se
    se2 = design(comb, params, nuisance=NUIS, candidates=c, n_trials=1, standard=c,
                 switching=False).standard_se
    se3 = design(comb, params, nuisance=NUIS, candidates=c, n_trials=1, standard=c,
                 switching=True).standard_se
    assert se1 < se2 < se3


def test_greedy_beats_standard_and_ranking_sorted(small):
    assert small.greedy_se < small.standard_se
    assert len(small.greedy) == 4
    ses = [se for _, se in small.ranked]
    assert ses == sorted(ses)
    assert np.all(np.diff(small.greedy_path) <= 1e-12)
    rows = small.rows(3)
    assert rows[0]["se_ratio"] == 1.0 and rows[1]["se_ratio"] < 1.0


def test_refit_verifies_the_prediction(model, small):
    comb, params = model
    v = verify(comb, params, {"recommended": small.greedy, "standard": small.standard},
               "eccentric.S_e", NUIS, 0.05, 2e-3, repeats=6, seed=3, switching=False)
    rec, std = v["experiments"]["recommended"], v["experiments"]["standard"]
    assert rec["empirical_sd"] < std["empirical_sd"]
    # the Fisher prediction is right in magnitude (6 repeats: sd known to about +-40 %)
    assert rec["empirical_sd"] == pytest.approx(small.greedy_se, rel=0.7)
    assert std["empirical_sd"] == pytest.approx(small.standard_se, rel=0.7)
    assert abs(rec["mean"] - 2.0) < 4 * small.greedy_se


def test_cli_design(tmp_path, capsys):
    rc = main(["design", "--parameter", "eccentric.S_e", "--lengths", "0.058,0.066",
               "--durations", "0.2,1.0", "--tails", "0.4", "--top", "2", "--format", "json",
               "--output", str(tmp_path / "d")])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["greedy"]["expected_se"] < doc["standard"]["expected_se"]
    assert len(doc["top"]) == 2 and doc["per_trial_switching_nuisance"] is True
    assert (tmp_path / "d" / "design.png").exists()
    assert main(["design", "--parameter", "eccentric.nope"]) != 0
