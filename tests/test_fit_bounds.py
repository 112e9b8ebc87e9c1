"""Fit ranges narrower than a parameter's bounds: per dataset ([fit_bounds]) or per run."""
import json

import pytest

from musclebench.data.model_checks import load_checked

import musclebench as mb
from musclebench.cli import main
from musclebench.data.dataset import write_dataset
from musclebench.errors import DatasetError, FitError, ParameterError
from musclebench.fit.problem import FitProblem

COMB = ("hatze", "haeufle2014", "haeufle2014")


@pytest.fixture(scope="module")
def small():
    return mb.load_dataset(mb.data.default_dataset_path()).subset(["h100", "h110"])


def test_run_ranges_narrow_the_fit_and_move_the_start(small):
    comb = mb.combination(*COMB)
    p = FitProblem(small, comb, bounds={"ce.A_rel0": (0.2, 0.5), "activation.m": (5.0, 20.0)})
    i = p.names.index("ce.A_rel0")
    assert (p.lower[i], p.upper[i]) == (0.2, 0.5)
    assert p.x0[i] == 0.2  # the preset 0.1 lies below the range
    j = p.names.index("activation.m")
    assert p.x0[j] == comb.parameters("piglet").flat()["activation.m"]
    assert p.fit_bounds == {"ce.A_rel0": (0.2, 0.5), "activation.m": (5.0, 20.0)}
    with pytest.raises(ParameterError, match=r"fit range of ce.A_rel0: \[0.001, 0.5\] is not "
                                             r"within its bounds \[0.01, 1\]"):
        FitProblem(small, comb, bounds={"ce.A_rel0": (0.001, 0.5)})


def test_dataset_fit_bounds_round_trip_and_validation(small, tmp_path):
    meta = small.metadata.model_dump()
    meta["fit_bounds"] = {"ce.A_rel0": [0.05, 0.5]}
    ds = write_dataset((meta, small.trials), tmp_path / "ds")
    again = mb.load_dataset(tmp_path / "ds")
    assert again.fit_bounds == {"ce.A_rel0": (0.05, 0.5)}
    assert "[fit_bounds]" in (tmp_path / "ds" / "dataset.toml").read_text()
    p = FitProblem(again, mb.combination(*COMB))
    i = p.names.index("ce.A_rel0")
    assert (p.lower[i], p.upper[i]) == (0.05, 0.5)
    # the run's range wins over the dataset's
    p = FitProblem(again, mb.combination(*COMB), bounds={"ce.A_rel0": (0.06, 0.4)})
    assert (p.lower[i], p.upper[i]) == (0.06, 0.4)
    assert ds.fit_bounds == again.fit_bounds
    # a malformed range is a format error: nothing is written
    meta["fit_bounds"] = {"ce.A_rel0": [0.5, 0.05]}
    with pytest.raises(DatasetError, match="fit_bounds") as info:
        write_dataset((meta, small.trials), tmp_path / "bad")
    assert "lower < upper" in str(info.value)
    assert not (tmp_path / "bad").exists()
    # names and bounds are the sub-models' business: checked where the dataset meets them
    for k, (bad, msg) in enumerate(((({"ce.A_rel0": [0.001, 0.5]}), "is not within its bounds"),
                                    ({"ce.nope": [0.1, 0.2]}, "unknown parameter 'ce.nope'"))):
        meta["fit_bounds"] = bad
        written = write_dataset((meta, small.trials), tmp_path / f"model{k}")
        with pytest.raises(DatasetError, match="fit_bounds") as info:
            load_checked(tmp_path / f"model{k}")
        assert msg in str(info.value)
        with pytest.raises(DatasetError, match=msg):
            mb.compare(written, activation=["hatze"], eccentric=["haeufle2014"],
                       series=["haeufle2014"], starts=1)


def test_compare_records_the_ranges_and_rejects_bad_ones(small, tmp_path, capsys):
    ranking = mb.compare(small, activation=["hatze"], eccentric=["haeufle2014"],
                         series=["haeufle2014"], starts=1, max_nfev=3, switching="fixed",
                         bounds={"ce.A_rel0": (0.05, 0.5)})
    assert ranking.settings.to_dict()["bounds"] == {"ce.A_rel0": [0.05, 0.5]}
    assert 0.05 <= ranking.best.values["ce.A_rel0"] <= 0.5
    with pytest.raises(FitError, match="--bounds: no combination has parameter"):
        mb.compare(small, activation=["hatze"], eccentric=["haeufle2014"],
                   series=["haeufle2014"], bounds={"ce.typo": (0.1, 0.2)})
    rc = main(["compare", str(mb.data.default_dataset_path()), "--bounds", "ce.A_rel0=0.5"])
    err = capsys.readouterr().err
    assert rc == 2 and "expected NAME=LOWER,UPPER" in err and "Traceback" not in err
    rc = main(["compare", str(mb.data.default_dataset_path()), "--activation", "hatze",
               "--bounds", "ce.A_rel0=0.001,0.5"])
    err = capsys.readouterr().err
    assert rc == 2 and "0.01 <= lower < upper <= 1" in err
    json.dumps(ranking.settings.to_dict())
