"""``musclebench datasets`` list / plot / generate-piglet, in-process."""
from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from musclebench.cli import main
from musclebench.data import load_dataset
from musclebench.data.plot import plot_dataset

EMBEDDED = Path(__file__).parents[1] / "datasets" / "piglet"


def test_check_ok(capsys):
    assert main(["datasets", "check", str(EMBEDDED)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("OK piglet-synthetic (synthetic): 8 trials, 12008 points")


def test_list_formats(capsys):
    assert main(["datasets", "list", str(EMBEDDED), "--format", "json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    rows = payload["rows"]
    assert [r["trial"] for r in rows][:2] == ["h085", "h088"]
    assert rows[0]["points"] == 1501 and rows[0]["t_last_s"] == 1.5
    assert rows[4]["l_mtc_mm"] == 61.5 and 27 < rows[4]["peak_force_N"] < 28.5
    assert payload["dataset"]["sha256"] == load_dataset(EMBEDDED).sha256()
    assert main(["datasets", "list", str(EMBEDDED), "--format", "csv"]) == 0
    table = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(table) == 8 and table[7]["trial"] == "h110"
    assert main(["datasets", "list", str(EMBEDDED)]) == 0
    assert "peak_force_N" in capsys.readouterr().out


def test_plot_outputs(tmp_path, capsys):
    for name, extra in (("a.png", []), ("b.svg", ["--overlay"]), ("c.pdf", ["--trials", "h100"])):
        assert main(["datasets", "plot", str(EMBEDDED), "--output", str(tmp_path / name)] + extra) == 0
        assert (tmp_path / name).stat().st_size > 1000
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "c.pdf").read_bytes()[:4] == b"%PDF"
    assert main(["datasets", "plot", str(EMBEDDED), "-o", str(tmp_path / "x.jpg")]) == 2
    assert "unsupported format" in capsys.readouterr().err


def test_plot_panels():
    ds = load_dataset(EMBEDDED)
    fig = plot_dataset(ds)
    assert len([a for a in fig.axes if a.get_visible()]) == 8
    assert len(plot_dataset(ds, overlay=True).axes) == 1


def test_generate_piglet_cli_byte_identical(tmp_path, capsys):
    assert main(["datasets", "generate-piglet", str(tmp_path / "p")]) == 0
    assert "seed 2016" in capsys.readouterr().out
    for name in ("dataset.toml", "trials.csv"):
        assert (tmp_path / "p" / name).read_bytes() == (EMBEDDED / name).read_bytes()
    assert main(["datasets", "generate-piglet", str(tmp_path / "q"), "--seed", "3"]) == 0
    assert load_dataset(tmp_path / "q").truth.seed == 3
