"""Leave-one-length-out cross-validation: the generating model predicts unseen lengths at
the noise level; a wrong activation model does not."""
import json

import pytest

import musclebench as mb
from musclebench.comparison import CompareSettings, compare
from musclebench.crossval import cross_validate
from musclebench.data.synthetic import synthetic_dataset
from musclebench.data.literature import fixed_parameters

TRUTH = "hatze/haeufle2014/haeufle2014"
NOISE = 0.05


@pytest.fixture(scope="module")
def dataset():
    meta = dict(name="cv", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0541, "b": 0.0600, "c": 0.0664}, meta,
                             preset="piglet", dt=5e-3, noise_sd=NOISE, seed=3)


@pytest.fixture(scope="module")
def cv(dataset):
    combos = [mb.combination(*TRUTH.split("/")), mb.combination("zajac", "haeufle2014",
                                                                 "haeufle2014")]
    settings = CompareSettings(starts=1, max_nfev=20)
    return cross_validate(dataset, combos, settings, jobs=2)


def test_generating_model_predicts_held_out_lengths_at_the_noise_level(cv):
    rows = {r["combination"]: r for r in cv.rows()}
    assert cv.best == TRUTH
    truth, wrong = rows[TRUTH], rows["zajac/haeufle2014/haeufle2014"]
    assert truth["cv_rank"] == 1 and truth["failed_folds"] == 0 and truth["folds"] == 3
    # prediction of an unseen length: noise plus the error of parameters fitted on two lengths
    assert NOISE * 0.9 < truth["cv_rmse_N"] < NOISE * 2.0
    assert wrong["cv_rmse_N"] > 3 * truth["cv_rmse_N"]
    for f in cv.folds[TRUTH]:
        assert f.status == "ok" and f.test_points == 301
        assert f.train_sse > 0 and f.test_sse > 0


def test_cv_enters_the_verdict_and_the_json(dataset, cv):
    ranking = compare(dataset, combos=[mb.combination(*TRUTH.split("/")),
                                       mb.combination("zajac", "haeufle2014", "haeufle2014")],
                      starts=1, max_nfev=20, jobs=1)
    ranking.cv = cv
    v = ranking.verdict()
    assert v.cv_best == TRUTH and v.cv_agrees == {"activation": True}
    assert any("cross-validation ranks hatze/haeufle2014/haeufle2014 first" in s
               for s in v.sentences())
    blob = json.loads(ranking.to_json())
    assert blob["cross_validation"]["ranking"][0]["combination"] == TRUTH
    assert blob["verdict"]["cv_best"] == TRUTH


def test_cv_needs_two_trials(dataset):
    with pytest.raises(mb.errors.FitError, match="at least two trials"):
        cross_validate(dataset.subset(["a"]), [mb.combination(*TRUTH.split("/"))],
                       CompareSettings())
