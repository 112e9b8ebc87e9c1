"""A corpus of broken datasets: each yields its specific message and a non-zero exit, no traceback.

The corpus is built in a fixture from one valid dataset (two trials 'a' and 'b', 12 points each;
trials.csv line 2-13 are trial 'a', lines 14-25 trial 'b') by one edit per case.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from musclebench.cli import main
from musclebench.data import Trial, load_dataset, write_dataset
from musclebench.data.model_checks import load_checked
from musclebench.errors import DatasetError


def _base(tmp: Path) -> Path:
    meta = dict(
        name="base", description="valid base of the broken corpus", synthetic=False,
        citation="test", provenance="test", species="none", muscle="none",
        units={"time": "s", "force": "N", "length": "m"},
        protocol={"t_on": 0.1, "t_off": 1.1, "t_end": 1.5}, preset="piglet",
        fixed_parameters={"ce.F_max": 30.0},
    )
    t = np.round(np.arange(12) * 0.1, 6)
    trials = [Trial("a", 0.0615, t, 1.0 + t), Trial("b", 0.0523, t, 2.0 + t)]
    write_dataset((meta, trials), tmp / "base")
    return tmp / "base"


def _csv_line(lineno: int, col: str, value: str):
    idx = ("trial", "l_mtc", "time", "force").index(col)

    def edit(toml: str, lines: list[str]):
        cells = lines[lineno - 1].split(",")
        cells[idx] = value
        lines[lineno - 1] = ",".join(cells)
        return toml, lines
    return edit


def _toml(old: str, new: str):
    def edit(toml: str, lines: list[str]):
        assert old in toml, old
        return toml.replace(old, new, 1), lines
    return edit


def _lines(fn):
    def edit(toml, lines):
        return toml, fn(lines)
    return edit


# name → (edit, expected substrings)
CASES = {
    "missing-column": (_lines(lambda L: [",".join(x.split(",")[:3]) for x in L]),
                       ["trials.csv line 1", "missing column(s) 'force'"]),
    "extra-column": (_lines(lambda L: [L[0] + ",temperature"] + [x + ",1" for x in L[1:]]),
                     ["trials.csv line 1", "unexpected column(s) 'temperature'"]),
    "field-count": (_lines(lambda L: L[:4] + [L[4] + ",9"] + L[5:]),
                    ["trials.csv line 5: 5 fields, expected 4"]),
    "non-numeric": (_csv_line(5, "force", "12,5".replace(",", ";")),
                    ["trials.csv line 5: force '12;5' is not a number"]),
    "nan": (_csv_line(6, "force", "nan"), ["trials.csv line 6: force is 'nan' (NaN or infinite)"]),
    "inf": (_csv_line(7, "time", "inf"), ["trials.csv line 7: time is 'inf' (NaN or infinite)"]),
    "duplicate-time": (_csv_line(8, "time", "0.5"),
                       ["trials.csv line 8: duplicate time 0.5 s in trial 'a' (also on line 7)"]),
    "decreasing-time": (_csv_line(8, "time", "0.25"),
                        ["trials.csv line 8: time 0.25 s is before 0.5 s on line 7"]),
    "negative-time": (_csv_line(2, "time", "-0.1"), ["trials.csv line 2: time -0.1 s is negative"]),
    "too-few-points": (_lines(lambda L: L[:8] + L[14:]),
                       ["trial 'a' has 7 points (lines 2-8); at least 10 are needed"]),
    "l_mtc-not-constant": (_csv_line(9, "l_mtc", "0.0616"),
                           ["trials.csv line 9: l_mtc 0.0616 m differs from 0.0615 m on line 2",
                            "constant within trial 'a'"]),
    "l_mtc-in-mm": (_lines(lambda L: [L[0]] + [x.replace(",0.0615,", ",61.5,") for x in L[1:]]),
                    ["trials.csv line 2: trial 'a' l_mtc 61.5 m is outside the plausible range "
                     "[0.001, 2] m"]),
    "l_mtc-too-short": (_lines(lambda L: [L[0]] + [x.replace(",0.0523,", ",0.0005,") for x in L[1:]]),
                        ["trials.csv line 14: trial 'b' l_mtc 0.0005 m is outside the plausible"]),
    "force-too-large": (_csv_line(10, "force", "2e5"),
                        ["trials.csv line 10: force 200000.0 N is above the plausible maximum"]),
    "force-too-negative": (_csv_line(11, "force", "-3.0"),
                           ["trials.csv line 11: force -3.0 N is below the plausible minimum -1 N"]),
    "time-after-t_end": (_csv_line(13, "time", "1.6"),
                         ["trial 'a' ends at 1.6 s, after dataset.toml field 'protocol.t_end'"]),
    "empty-csv": (_lines(lambda L: []), ["trials.csv line 1: file is empty"]),
    "no-rows": (_lines(lambda L: L[:1]), ["trials.csv: no data rows after the header"]),
    "missing-metadata-field": (_toml('citation = "test"\n', ""),
                               ["dataset.toml: missing required field 'citation'"]),
    "missing-protocol-field": (_toml("t_off = 1.1\n", ""),
                               ["dataset.toml: missing required field 'protocol.t_off'"]),
    "extra-metadata-field": (_toml('species = "none"', 'species = "none"\ncolour = "red"'),
                             ["dataset.toml: unknown field 'colour'"]),
    "wrong-type": (_toml("synthetic = false", 'synthetic = "no"'),
                   ["dataset.toml field 'synthetic': Input should be a valid boolean"]),
    "unknown-parameter": (_toml('"ce.F_max" = 30.0', '"ce.Fmax" = 30.0'),
                          ["dataset.toml field 'fixed_parameters': unknown parameter 'ce.Fmax'"]),
    "unqualified-parameter": (_toml('"ce.F_max" = 30.0', 'F_max = 30.0'),
                              ["unknown parameter 'F_max'"]),
    "parameter-out-of-bounds": (_toml('"ce.F_max" = 30.0', '"ce.F_max" = -30.0'),
                                ["ce.F_max = -30.0 is outside its bounds"]),
    "wrong-force-unit": (_toml('force = "N"', 'force = "kN"'),
                         ["dataset.toml field 'units.force': is 'kN', must be 'N'"]),
    "wrong-length-unit": (_toml('length = "m"', 'length = "mm"'),
                          ["dataset.toml field 'units.length': is 'mm', must be 'm'"]),
    "wrong-time-unit": (_toml('time = "s"', 'time = "ms"'),
                        ["dataset.toml field 'units.time': is 'ms', must be 's'"]),
    "malformed-toml": (_toml('name = "base"', 'name = "base'),
                       ["dataset.toml: malformed TOML", "line 3"]),
    "bad-protocol": (_toml("t_off = 1.1", "t_off = 0.05"),
                     ["dataset.toml field 'protocol': protocol t_off = 0.05 s is before t_on"]),
    "unknown-preset": (_toml('preset = "piglet"', 'preset = "pigeon"'),
                       ["dataset.toml field 'preset': no registered parameter preset 'pigeon'"]),
    "notes-unknown-trial": (_toml("[units]", '[notes]\nzz = "?"\n\n[units]'),
                            ["dataset.toml field 'notes.zz': no trial 'zz' in trials.csv"]),
}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("broken")
    base = _base(root)
    toml0 = (base / "dataset.toml").read_text(encoding="utf-8")
    lines0 = (base / "trials.csv").read_text(encoding="utf-8").splitlines()
    out = {}
    for name, (edit, _) in CASES.items():
        toml, lines = edit(toml0, list(lines0))
        d = root / name
        d.mkdir()
        (d / "dataset.toml").write_text(toml, encoding="utf-8")
        (d / "trials.csv").write_text("\n".join(lines) + ("\n" if lines else ""),
                                      encoding="utf-8")
        out[name] = d
    for missing in ("dataset.toml", "trials.csv"):
        d = root / f"missing-{missing}"
        d.mkdir()
        other = "trials.csv" if missing == "dataset.toml" else "dataset.toml"
        (d / other).write_bytes((base / other).read_bytes())
        out[f"missing-{missing}"] = d
    out["base"] = base
    return out


EXPECTED = {name: exp for name, (_, exp) in CASES.items()}
EXPECTED["missing-dataset.toml"] = ["dataset.toml: missing file"]
EXPECTED["missing-trials.csv"] = ["trials.csv: missing file"]


def test_base_is_valid(corpus):
    assert len(load_dataset(corpus["base"]).trials) == 2


#: Problems that need the registered sub-models: found where a dataset meets them (compare,
#: ``datasets check``: :func:`load_checked`), not by :func:`load_dataset`, which needs none.
MODEL_CASES = {"unknown-parameter", "unqualified-parameter", "parameter-out-of-bounds",
               "unknown-preset"}


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_broken_dataset_message(corpus, case):
    if case in MODEL_CASES:
        load_dataset(corpus[case])  # the format is fine
    with pytest.raises(DatasetError) as exc:
        load_checked(corpus[case])
    text = str(exc.value)
    for fragment in EXPECTED[case]:
        assert fragment in text, f"{case}: {fragment!r} not in:\n{text}"
    assert exc.value.problems and exc.value.path == corpus[case]


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_check_cli_fails_without_traceback(corpus, case, capsys):
    rc = main(["datasets", "check", str(corpus[case])])
    out, err = capsys.readouterr()
    assert rc != 0
    assert "Traceback" not in err + out
    for fragment in EXPECTED[case]:
        assert fragment in err


def test_every_problem_reported_at_once(tmp_path):
    base = _base(tmp_path)
    toml = (base / "dataset.toml").read_text(encoding="utf-8")
    toml = toml.replace('force = "N"', 'force = "kN"').replace('"ce.F_max"', '"ce.nope"')
    toml = toml.replace('citation = "test"\n', "")
    (base / "dataset.toml").write_text(toml, encoding="utf-8")
    lines = (base / "trials.csv").read_text(encoding="utf-8").splitlines()
    lines[4] = lines[4].replace(",1.3", ",x")  # line 5 force
    lines[20] = "b,0.0523,-1.0,2.0"  # line 21: negative and decreasing time
    (base / "trials.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(DatasetError) as exc:
        load_checked(base)
    text = str(exc.value)
    for fragment in ("units.force", "unknown parameter 'ce.nope'",
                     "missing required field 'citation'", "trials.csv line 5: force 'x'",
                     "trials.csv line 21: time -1.0 s is negative",
                     "trials.csv line 21: time -1.0 s is before"):
        assert fragment in text, text
    assert len(exc.value.problems) >= 6


def test_not_a_directory(tmp_path):
    f = tmp_path / "file.csv"
    f.write_text("x", encoding="utf-8")
    for path, msg in ((tmp_path / "nope", "no such directory"), (f, "is not a dataset directory")):
        with pytest.raises(DatasetError, match=msg):
            load_dataset(path)


def test_many_bad_lines_are_summarised(tmp_path):
    base = _base(tmp_path)
    lines = (base / "trials.csv").read_text(encoding="utf-8").splitlines()
    lines = [lines[0]] + [",".join(x.split(",")[:3] + ["bad"]) for x in lines[1:]]
    (base / "trials.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(DatasetError) as exc:
        load_dataset(base)
    assert "and 7 more non-numeric problems in trial 'a'" in str(exc.value)


def test_check_cli_subprocess(corpus):
    ok = subprocess.run([sys.executable, "-m", "musclebench", "datasets", "check",
                         str(corpus["base"])], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and ok.stdout.startswith("OK base"), ok.stderr
    bad = subprocess.run([sys.executable, "-m", "musclebench", "datasets", "check",
                          str(corpus["nan"])], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2
    assert "Traceback" not in bad.stderr
    assert "trials.csv line 6: force is 'nan'" in bad.stderr


def test_loading_a_dataset_needs_no_plugins_nor_the_simulator():
    """Layering: reading and validating the format imports neither the registry (plugins)
    nor the compiled simulator (numba) nor the fitter."""
    code = ("import sys, musclebench as mb; mb.load_dataset('datasets/piglet'); "
            "print(sorted(m for m in ('musclebench.registry', 'musclebench.kernel', 'numba', "
            "'lmfit', 'scipy', 'musclebench_plugins') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1], check=True).stdout
    assert out.strip() == "[]"


def test_compare_checks_the_dataset_against_the_sub_models(corpus):
    """A name no sub-model has is refused before any fit, naming the field."""
    import musclebench as mb

    ds = load_dataset(corpus["unknown-parameter"])
    with pytest.raises(DatasetError, match="field 'fixed_parameters': unknown parameter 'ce.Fmax'"):
        mb.compare(ds, activation=["zajac"], eccentric=["haeufle2014"], series=["haeufle2014"],
                   starts=1)
