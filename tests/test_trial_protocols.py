"""Trials with a stimulation protocol of their own (``[trial_protocols]`` in dataset.toml):
read, validated with the field named, written back, and used by the fit — data generated with
a trial's own protocol are fitted to the noise level only when the fit knows it."""
import math

import numpy as np
import pytest

import musclebench as mb
from musclebench.data.dataset import load_dataset, write_dataset
from musclebench.data.literature import fixed_parameters
from musclebench.errors import DatasetError, FitError
from musclebench.data.synthetic import synthetic_dataset

TRUTH = "zajac/haeufle2014/haeufle2014"
OWN = {"b": {"t_off": 0.35, "t_end": 0.6}, "c": {"t_on": 0.2}}


def _dataset(trial_protocols=OWN):
    meta = dict(name="own-protocols", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0640, "c": 0.0664}, meta,
                             preset="piglet", dt=5e-3, noise_sd=0.05, seed=5,
                             on_delay=(0.0, 0.0), off_delay=(0.0, 0.0),
                             trial_protocols=trial_protocols)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    path = tmp_path_factory.mktemp("own") / "data"
    write_dataset(_dataset(), path)
    return path


def test_trial_protocols_are_read_merged_and_written_back(written):
    ds = load_dataset(written)
    assert ds.trial_protocol("a") == ds.protocol
    b, c = ds.trial_protocol("b"), ds.trial_protocol("c")
    assert (b.t_on, b.t_off, b.t_end) == (0.1, 0.35, 0.6)
    assert (c.t_on, c.t_off, c.t_end) == (0.2, 1.1, 1.5)
    assert ds.trial("b").time[-1] == pytest.approx(0.6)  # sampled up to its own end
    assert "[trial_protocols.b]" in (written / "dataset.toml").read_text()
    assert ds.truth.switching["b"].t_off == 0.35


def _broken(written, tmp_path, edit):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "trials.csv").write_bytes((written / "trials.csv").read_bytes())
    (bad / "dataset.toml").write_text(edit((written / "dataset.toml").read_text()))
    with pytest.raises(DatasetError) as info:
        load_dataset(bad)
    return str(info.value)


def test_a_trial_protocol_of_no_trial_is_named(written, tmp_path):
    msg = _broken(written, tmp_path, lambda t: t.replace("[trial_protocols.c]",
                                                         "[trial_protocols.x]"))
    assert "field 'trial_protocols.x': no trial 'x' in trials.csv" in msg


def test_an_impossible_trial_protocol_is_named(written, tmp_path):
    msg = _broken(written, tmp_path, lambda t: t.replace("t_off = 0.35", "t_off = 0.05"))
    assert "field 'trial_protocols.b'" in msg and "t_on" in msg


def test_data_after_the_trials_own_end_is_named(written, tmp_path):
    msg = _broken(written, tmp_path, lambda t: t.replace("t_end = 0.6", "t_end = 0.5"))
    assert "trial 'b' ends at 0.6 s, after dataset.toml field 'trial_protocols.b.t_end'" in msg


def test_the_fit_uses_each_trials_own_protocol(written, tmp_path):
    comb = mb.combination(*TRUTH.split("/"))
    settings = dict(combos=[comb], starts=1, max_starts=1, switching="fixed",
                    fit=["activation.tau"])
    own = mb.compare(load_dataset(written), **settings).best
    assert own.rmse == pytest.approx(0.05, rel=0.15)  # the noise level: the model is right
    assert own.values["activation.tau"] == pytest.approx(0.025, rel=0.02)
    # the same data with the trials' own protocols removed cannot be fitted
    text = (written / "dataset.toml").read_text()
    head, _, rest = text.partition("[trial_protocols.b]")
    tail = rest[rest.index("[fixed_parameters]"):]
    blind = tmp_path / "blind"
    blind.mkdir()
    (blind / "dataset.toml").write_text(head + tail)
    (blind / "trials.csv").write_bytes((written / "trials.csv").read_bytes())
    wrong = mb.compare(load_dataset(blind), **settings).best
    assert wrong.rmse > 20 * own.rmse


def test_shared_switching_refuses_trials_with_their_own_protocol(written):
    # refused before any fit (it was a failed row for every combination)
    comb = mb.combination(*TRUTH.split("/"))
    with pytest.raises(mb.errors.FitError, match=r"--switching shared: .* trial 'b' has a "
                                                  r"stimulation protocol of its own"):
        mb.compare(load_dataset(written), combos=[comb], starts=1, max_starts=1,
                   switching="shared", fit=["activation.tau"])


def test_summary_counts_the_trials_with_their_own_protocol(written):
    from musclebench.data.summary import summary, summary_line

    ds = load_dataset(written)
    assert summary(ds)["trial_protocols"] == 2
    assert "(2 trials with their own)" in summary_line(ds)
    assert math.isclose(float(np.max(ds.trial("a").time)), 1.5)
