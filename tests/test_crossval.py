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


def test_cv_needs_two_lengths(dataset):
    with pytest.raises(mb.errors.FitError, match="needs trials at two MTC lengths at least; "
                                                  "dataset 'cv' has 1 trial"):
        cross_validate(dataset.subset(["a"]), [mb.combination(*TRUTH.split("/"))],
                       CompareSettings())


def test_cv_holds_out_every_trial_at_a_length(dataset, monkeypatch):
    """Repeated trials at one length form one fold: holding out one of them would leave its
    length in the training set, and the score would not be leave-one-length-out."""
    from musclebench import crossval
    from musclebench.data.dataset import Dataset, Trial

    a, b, c = dataset.trials
    ds = Dataset(None, dataset.metadata, (a, c, Trial("a2", a.l_mtc, b.time, b.force)))
    assert crossval.length_folds(ds) == [("a", "a2"), ("c",)]
    same = Dataset(None, dataset.metadata, (a, Trial("a2", a.l_mtc, b.time, b.force)))
    with pytest.raises(mb.errors.FitError, match=r"2 trial\(s\) at one MTC length \(54.1 mm\)"):
        crossval.length_folds(same)
    fold = crossval.cv_fold(ds, mb.combination(*TRUTH.split("/")), ("a", "a2"),
                            CompareSettings(starts=1, max_nfev=3))
    assert fold.status == "ok" and fold.held_out == "a+a2" and fold.test_points == 2 * 301
    held = []

    def tasks_of(tasks, **kw):
        held.extend(args[2] for _, args in tasks)
        return [crossval.FoldResult(args[1].name, "+".join(args[2]), "failed", "not run")
                for _, args in tasks]

    monkeypatch.setattr(crossval, "run_tasks", tasks_of)
    out = crossval.cross_validate(ds, [mb.combination(*TRUTH.split("/"))], CompareSettings())
    assert held == [("a", "a2"), ("c",)]
    assert [f.held_out for f in out.folds[TRUTH]] == ["a+a2", "c"]


def test_block_resample_keeps_blocks_and_values():
    import numpy as np

    from musclebench.bootstrap import _block_length, block_resample

    e = np.arange(10.0)
    rng = np.random.default_rng(0)
    r = block_resample(e, rng, 10)  # one block: a rotation of the series
    k = int(r[0])
    assert r.tolist() == [(k + i) % 10 for i in range(10)]
    r = block_resample(e, np.random.default_rng(1), 3)
    assert r.size == 10 and set(r.tolist()) <= set(e.tolist())
    # consecutive within a block (circularly), so lag-1 structure survives
    assert sum((r[i + 1] - r[i]) % 10 == 1 for i in range(9)) >= 6
    # block length: 2 (1 + rho)/(1 - rho) for AR(1) residuals, 1 for white noise
    rng = np.random.default_rng(2)
    white = rng.normal(size=2000)
    assert _block_length(white) <= 3
    ar = np.empty(2000)
    ar[0] = 0.0
    for t in range(1, 2000):
        ar[t] = 0.9 * ar[t - 1] + rng.normal()
    assert 25 <= _block_length(ar) <= 50  # 2 * 1.9 / 0.1 = 38


def test_bootstrap_names_the_generating_activation_model(dataset):
    from musclebench.bootstrap import bootstrap

    combos = [mb.combination(*TRUTH.split("/")),
              mb.combination("zajac", "haeufle2014", "haeufle2014")]
    ranking = compare(dataset, combos=combos, starts=1, max_nfev=20, jobs=1)
    boot = bootstrap(dataset, ranking, combos, n=3, seed=4, jobs=2)
    assert boot.generating == TRUTH and set(boot.combinations) == {c.name for c in combos}
    assert boot.winners == [TRUTH] * 3
    assert boot.frequencies("activation") == {"hatze": 1.0}
    ranking.bootstrap = boot
    v = ranking.verdict()
    act = v.roles[0]
    assert act.decided and act.bootstrap == {"hatze": 1.0} and act.replicates == 3
    assert "bootstrap wins in 3 replicates: hatze 1.00" in act.sentence()
    # the replicates depend on the seed only (not on workers or on how many are drawn)
    from musclebench.bootstrap import replicate_datasets

    curves = [t.force * 0.0 + 1.0 for t in dataset.trials]
    a = replicate_datasets(dataset, curves, 3, 4)
    b = replicate_datasets(dataset, curves, 2, 4)
    c = replicate_datasets(dataset, curves, 1, 5)
    assert all((x.force == y.force).all() for x, y in zip(a[1].trials, b[1].trials))
    assert not all((x.force == y.force).all() for x, y in zip(a[0].trials, c[0].trials))


def test_cv_reports_progress_per_fold(dataset):
    seen = []
    cross_validate(dataset.subset(["a", "c"]), [mb.combination(*TRUTH.split("/"))],
                   CompareSettings(starts=1, max_nfev=3),
                   progress=lambda d, t, r: seen.append((d, t, r.held_out)))
    assert [(d, t) for d, t, _ in seen] == [(1, 2), (2, 2)]
    assert sorted(h for _, _, h in seen) == ["a", "c"]
