"""Write → load → compare must be exact, including awkward strings and floats."""
from __future__ import annotations

import numpy as np
import pytest

from musclebench.data import Dataset, Trial, load_dataset, write_dataset
from musclebench.data.dataset import tomllib
from musclebench.data.tomlwriter import dumps
from musclebench.errors import DatasetError


def _meta(**over):
    m = dict(
        name="roundtrip", description='two lines\nwith "quotes", \\ backslash, tab\t and ü',
        synthetic=False, citation="nobody (2026)", provenance="made in a test",
        species="none", muscle="none", units={"time": "s", "force": "N", "length": "m"},
        protocol={"t_on": 0.1, "t_off": 1.1, "t_end": 1.5}, preset="piglet",
        fixed_parameters={"ce.F_max": 30.0, "series.l_SEE0": 0.045},
        notes={"b": "irregular"},
    )
    m.update(over)
    return m


def _trials(seed=1):
    rng = np.random.default_rng(seed)
    t_a = np.sort(rng.uniform(0.0, 1.5, 57))
    return [
        Trial("a", 0.0523, t_a, np.abs(rng.normal(5.0, 1.0, t_a.size)) * np.pi),
        Trial("b", 1 / 3 * 0.2, np.linspace(0.0, 1.5, 11), np.abs(rng.normal(size=11)) + 1e-17),
    ]


def test_round_trip_is_exact(tmp_path):
    trials = _trials()
    ds = write_dataset((_meta(), trials), tmp_path / "ds")
    again = load_dataset(tmp_path / "ds")
    assert again.trials == tuple(trials)
    for a, b in zip(again.trials, trials):
        assert a.time.tobytes() == b.time.tobytes() and a.force.tobytes() == b.force.tobytes()
        assert a.l_mtc == b.l_mtc
    assert again.metadata.description == _meta()["description"]
    assert again.fixed_parameters == {"ce.F_max": 30.0, "series.l_SEE0": 0.045}
    assert again.preset == "piglet" and again.truth is None and again.name == "roundtrip"
    assert again.protocol.t_off == 1.1
    assert again.n_points == 68 and len(again) == 2
    assert ds == again
    # writing the loaded dataset again gives the same bytes
    write_dataset(again, tmp_path / "ds2")
    for name in ("dataset.toml", "trials.csv"):
        assert (tmp_path / "ds" / name).read_bytes() == (tmp_path / "ds2" / name).read_bytes()
    assert load_dataset(tmp_path / "ds2").sha256() == again.sha256()
    # the in-memory digest equals the on-disk one
    assert Dataset(None, again.metadata, again.trials).sha256() == again.sha256()


def test_sha256_changes_with_content(tmp_path):
    a = write_dataset((_meta(), _trials(1)), tmp_path / "a")
    b = write_dataset((_meta(), _trials(2)), tmp_path / "b")
    assert a.sha256() != b.sha256() and len(a.sha256()) == 64


def test_trials_are_read_only():
    tr = _trials()[0]
    with pytest.raises(ValueError):
        tr.force[0] = 1.0
    with pytest.raises(AttributeError):
        tr.l_mtc = 1.0  # type: ignore[misc]


def test_write_refuses_invalid_content(tmp_path):
    bad = [Trial("a", 5.0, np.linspace(0, 1, 3), np.zeros(3))]
    with pytest.raises(DatasetError) as exc:
        write_dataset((_meta(), bad), tmp_path / "bad")
    text = str(exc.value)
    assert "has 3 points" in text and "plausible range" in text
    assert not (tmp_path / "bad" / "trials.csv").exists()


def test_toml_writer_round_trips_through_tomllib():
    data = {"a": "x\ny\r\"\\\x01", "b": 1e-05, "c": 3, "d": True,
            "t": {"ce.F_max": 30.0, "plain": -0.0, "sub": {"k k": "v"}}}
    assert tomllib.loads(dumps(data)) == data


def test_subset_and_trial_lookup(tmp_path):
    ds = write_dataset((_meta(), _trials()), tmp_path / "ds")
    assert ds.subset(["b"]).trial_ids == ("b",)
    with pytest.raises(DatasetError, match="no trial 'zz'"):
        ds.trial("zz")


def test_top_level_exports():
    import musclebench

    assert musclebench.load_dataset is load_dataset
    assert musclebench.Dataset is Dataset and musclebench.Trial is Trial


def test_spreadsheet_quirks_are_tolerated(tmp_path):
    """A byte-order mark and CRLF line ends (spreadsheet exports) still load identically."""
    ds = write_dataset((_meta(), _trials()), tmp_path / "ds")
    csv_path = tmp_path / "ds" / "trials.csv"
    text = csv_path.read_text(encoding="utf-8")
    csv_path.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode("utf-8"))
    again = load_dataset(tmp_path / "ds")
    assert again.trials == ds.trials and again.sha256() != ds.sha256()


def test_subset_restricts_per_trial_metadata(tmp_path):
    ds = write_dataset((_meta(), _trials()), tmp_path / "ds")
    sub = ds.subset(["a"])
    assert sub.metadata.notes == {}
    again = write_dataset(sub, tmp_path / "sub")  # would fail if notes named a missing trial
    assert again.trial_ids == ("a",)


def test_duplicate_trial_ids_are_refused(tmp_path):
    a = _trials()[0]
    with pytest.raises(DatasetError, match="used by more than one trial"):
        write_dataset((_meta(notes={}), [a, a]), tmp_path / "dup")
