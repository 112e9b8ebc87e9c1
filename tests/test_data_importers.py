"""Importers of the measured data in ../shared/research-data (skipped when it is absent).

Nothing is copied into the repository: the imports are written to pytest's tmp_path.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musclebench.cli import main
from musclebench.data import load_dataset
from musclebench.data.importers import import_guenther2007, import_herzog2002
from musclebench.data.literature import LITERATURE_PARAMETERS
from musclebench.errors import DatasetError

RESEARCH = Path(__file__).parents[1].parent / "shared" / "research-data"
GUENTHER = RESEARCH / "guenther2007-piglet"
HERZOG = RESEARCH / "herzog-leonard2002-cat-soleus"

needs_guenther = pytest.mark.skipif(
    not (GUENTHER / "isometric").is_dir(),
    reason=f"digitised piglet data not found at {GUENTHER} (no licence: not shipped with "
           "musclebench; see docs/datasets.md for where to get it)")
needs_herzog = pytest.mark.skipif(not HERZOG.is_dir(),
                                  reason=f"Herzog & Leonard 2002 data not found at {HERZOG}")

#: SOURCE.md: l_MTC [mm] and points per curve; no exact duplicates exist, so the repaired
#: (sorted) curves keep every point.
SOURCE_MD = {"h085": (52.275, 23), "h088": (54.120, 29), "h091": (55.965, 31),
             "h094": (57.810, 40), "h100": (61.500, 51), "h103": (63.345, 51),
             "h108": (66.420, 193), "h110": (67.650, 157)}
SOURCE_PEAK = {"h085": 3.10, "h088": 7.08, "h091": 11.98, "h094": 18.20, "h100": 29.03,
               "h103": 31.92, "h108": 34.95, "h110": 39.06}


@pytest.fixture(scope="module")
def guenther(tmp_path_factory):
    return import_guenther2007(GUENTHER, tmp_path_factory.mktemp("g") / "guenther")


@needs_guenther
def test_guenther_trials_match_source_md(guenther):
    ds = load_dataset(guenther.dataset.path)
    assert [t.id for t in ds.trials] == list(SOURCE_MD)
    for tr in ds.trials:
        l_mm, n = SOURCE_MD[tr.id]
        assert tr.l_mtc * 1000 == pytest.approx(l_mm, abs=1e-9)
        assert tr.n_points == n
        assert np.all(np.diff(tr.time) > 0)
        assert round(tr.peak_force, 2) == SOURCE_PEAK[tr.id]
    assert ds.trial("h110").time[-1] == pytest.approx(1.215, abs=1e-3)
    assert not ds.synthetic and ds.preset == "piglet"
    p = ds.protocol
    assert (p.t_on, p.t_off, p.t_end) == (0.1, 1.1, 1.5)
    assert set(ds.fixed_parameters) == set(LITERATURE_PARAMETERS)
    assert "NONE STATED" in ds.metadata.licence and "Günther" in ds.metadata.citation


@needs_guenther
def test_guenther_repairs_are_reported(guenther):
    c = guenther.counts
    assert c["h108"]["out_of_order"] == 2 and c["h110"]["out_of_order"] == 1
    assert all(v["duplicates_dropped"] == 0 for v in c.values())
    assert all(c[k]["out_of_order"] == 0 for k in c if k not in ("h108", "h110"))
    notes = guenther.dataset.metadata.notes
    for tid in ("h085", "h088", "h091"):
        assert "after the force rise began" in notes[tid]
    assert "ends early at 1.215 s" in notes["h110"]
    text = "\n".join(guenther.actions)
    assert "2 point(s) out of time order: sorted" in text and "irregular spacing kept" in text


@needs_guenther
def test_guenther_accepts_parent_or_isometric_dir(tmp_path):
    a = import_guenther2007(GUENTHER / "isometric", tmp_path / "a").dataset
    b = load_dataset(tmp_path / "a")
    assert a == b and len(b) == 8


@needs_guenther
def test_import_digitized_cli(tmp_path, capsys):
    assert main(["datasets", "import-digitized", str(GUENTHER), str(tmp_path / "g")]) == 0
    out = capsys.readouterr().out
    assert "33_isometric_piglet_guenther108.dat -> trial h108" in out
    assert "wrote 8 trials, 575 points" in out
    assert main(["datasets", "check", str(tmp_path / "g")]) == 0


def test_guenther_missing_source(tmp_path, capsys):
    with pytest.raises(DatasetError, match="missing source file 33_isometric_piglet_guenther085"):
        import_guenther2007(tmp_path, tmp_path / "out")
    assert main(["datasets", "import-digitized", str(tmp_path), str(tmp_path / "o")]) == 2
    assert "missing source file" in capsys.readouterr().err


@needs_herzog
def test_herzog_import_loads_and_validates(tmp_path, capsys):
    rep = import_herzog2002(HERZOG, tmp_path / "cat")
    ds = load_dataset(tmp_path / "cat")
    assert ds == rep.dataset
    assert [t.id for t in ds.trials] == ["F31", "F32", "F43", "F44", "F51", "F52", "F59", "F60"]
    assert [round(t.l_mtc * 1000, 6) for t in ds.trials] == [113.0, 122.0] * 4
    assert all(t.n_points == 701 for t in ds.trials)
    assert ds.preset == "cat-soleus" and ds.fixed_parameters == {}
    assert ds.protocol.t_on == 0.95 and ds.protocol.t_end == 7.0
    assert "ASSUMED" in ds.metadata.description and ds.metadata.licence.startswith("MIT")
    # plateau forces of SOURCE.md (within the window)
    assert ds.trial("F31").peak_force == pytest.approx(32.7, abs=0.5)
    assert main(["datasets", "check", str(tmp_path / "cat")]) == 0
    assert main(["datasets", "import-herzog", str(HERZOG), str(tmp_path / "c2"),
                 "--t-end", "9"]) == 2
    assert "must be in" in capsys.readouterr().err
