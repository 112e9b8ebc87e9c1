"""Adversarial corpus, part 2: implausible data, hostile names and hostile input files.

Every dataset is written by hand (raw dataset.toml and trials.csv text) in tmp_path from one
plausible base: piglet preset, F_max 30 N held fixed, protocol 0.1/1.1/1.5 s, two trials at
10 ms with a force plateau of 20 N. Each case changes one thing. Errors must exit 2 from
``datasets check`` naming the problem; warnings keep exit 0 but are printed on stderr.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from musclebench.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "research-data" / "guenther2007-piglet" / "isometric"

TOML = """format = "musclebench-dataset/1"
name = "{name}"
description = "adversarial corpus base"
synthetic = false
citation = "test"
provenance = "test"
species = "none"
muscle = "none"
preset = "piglet"

[units]
time = "s"
force = "N"
length = "m"

[protocol]
t_on = {t_on}
t_off = {t_off}
t_end = {t_end}

[fixed_parameters]
"ce.F_max" = 30.0
"""


def _force(t, peak=20.0):
    on = (t >= 0.1) & (t < 1.1)
    rise = peak * (1 - np.exp(-(t - 0.1) / 0.03))
    f = np.where(on, rise, 0.0)
    after = t >= 1.1
    f[after] = peak * np.exp(-(t[after] - 1.1) / 0.03)
    return 0.05 + f


def write(d: Path, *, name="adv", t_on=0.1, t_off=1.1, t_end=1.5, trials=None, scale_t=1.0,
          scale_f=1.0, edit=None, toml_extra="") -> Path:
    d.mkdir(parents=True, exist_ok=True)
    t = np.round(np.arange(151) * 0.01, 6)
    trials = trials or {"a": 0.0615, "b": 0.0578}
    rows = ["trial,l_mtc,time,force"]
    for tid, l in trials.items():
        f = _force(t) * scale_f
        if edit:
            f = edit(tid, t, f.copy())
        rows += [f"{tid},{l!r},{float(ti) * scale_t!r},{float(fi)!r}" for ti, fi in zip(t, f)]
    (d / "dataset.toml").write_text(TOML.format(name=name, t_on=t_on, t_off=t_off, t_end=t_end)
                                    + toml_extra)
    (d / "trials.csv").write_text("\n".join(rows) + "\n")
    return d


def check(path, capsys):
    code = main(["datasets", "check", str(path)])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    return code, out, err


def test_base_is_clean(tmp_path, capsys):
    code, out, err = check(write(tmp_path / "ds"), capsys)
    assert code == 0 and out.startswith("OK adv") and err == ""


def test_embedded_piglet_is_clean(capsys):
    code, out, err = check(ROOT / "datasets" / "piglet", capsys)
    assert code == 0 and err == ""


@pytest.mark.skipif(not SHARED.is_dir(), reason="measured piglet curves not available")
def test_measured_piglet_import_is_clean(tmp_path, capsys):
    assert main(["datasets", "import-digitized", str(SHARED), str(tmp_path / "g")]) == 0
    capsys.readouterr()
    code, out, err = check(tmp_path / "g", capsys)
    assert code == 0 and "warning" not in err, err


ERRORS = [
    ("forces-in-mN", dict(scale_f=115.0), ["trial 'a'", "peak force", "F_max = 30 N", "mN"]),
    ("l-mtc-0.5", dict(trials={"a": 0.5, "b": 0.0578}), ["trial 'a'", "l_MTC = 0.5 m", "l_opt", "metres"]),
    ("l-mtc-0.1-passive", dict(trials={"a": 0.1, "b": 0.0578}), ["trial 'a'", "l_MTC = 0.1 m", "passive force"]),
    ("l-mtc-below-slack", dict(trials={"a": 0.03, "b": 0.0578}), ["trial 'a'", "slack length", "0.045"]),
    ("times-and-protocol-in-ms", dict(t_on=100, t_off=1100, t_end=1500, scale_t=1000.0),
     ["protocol", "lasts 1000 s", "ms"]),
    ("times-in-s-protocol-in-ms", dict(t_on=100, t_off=1100, t_end=1500),
     ["ends at 1.5 s, before the stimulation starts", "seconds"]),
    # times in ms, protocol in s (and no t_end: datasets new takes the last sample's)
    ("times-in-ms-protocol-in-s", dict(t_end=1500, scale_t=1000.0),
     ["field 'protocol'", "t_end = 1500 s is 1498.9 s after the stimulation ends",
      "are the times in ms?"]),
    ("times-in-ms-short-recording", dict(t_end=60, scale_t=40.0),
     ["trial 'a': 2 of its 151 samples (t 0..60 s) lie within its stimulation 0.1..1.1 s",
      "at least 3", "are the times in ms?"]),
    ("trial-protocol-t-end-in-ms", dict(toml_extra='\n[trial_protocols.b]\nt_end = 1500.0\n'),
     ["field 'trial_protocols.b'", "1498.9 s after the stimulation ends"]),
    ("fit-bounds-on-fixed-parameter", dict(toml_extra='\n[fit_bounds]\n"ce.F_max" = [10.0, 40.0]\n'),
     ["field 'fit_bounds'", "ce.F_max is held fixed by [fixed_parameters] (= 30.0)",
      "never applies", "--fit"]),
    ("ids-differ-in-punctuation", dict(trials={"h-100": 0.0615, "h_100": 0.0578}),
     ["'h-100'", "'h_100'", "punctuation"]),
    ("ids-differ-in-dots", dict(trials={"h.1": 0.0615, "h_1": 0.0578}), ["'h.1'", "'h_1'", "punctuation"]),
    ("name-with-escape", dict(name="evil\\u001b[2Jname"), ["field 'name'", "control characters", "\\x1b"]),
    ("name-with-newline", dict(name="two\\nlines"), ["field 'name'", "control characters", "\\n"]),
    ("name-with-nul", dict(name="nul\\u0000x"), ["field 'name'", "control characters"]),
]


@pytest.mark.parametrize("name, kw, words", ERRORS, ids=[e[0] for e in ERRORS])
def test_impossible_data_is_an_error(name, kw, words, tmp_path, capsys):
    code, out, err = check(write(tmp_path / "ds", **kw), capsys)
    assert code == 2, (out, err)
    for w in words:
        assert w in err, (w, err)
    assert "\x1b" not in err and "\x00" not in err  # never printed raw


def _dead(tid, t, f):
    return np.zeros_like(f) if tid == "b" else f


def _spike(tid, t, f):
    if tid == "a":
        f[70] = 9e4
    return f


WARNINGS = [
    ("dead-channel", dict(edit=_dead), ["trial 'b'", "constant at 0 N", "dead channel"]),
    ("single-spike", dict(edit=_spike), ["trial 'a'", "single spike of 90000 N", "t = 0.7 s"]),
    ("forces-near-fmax", dict(scale_f=2.5), ["trial 'a'", "peak force", "x F_max = 30 N"]),
    ("forces-in-kN", dict(scale_f=0.0005), ["trial 'a'", "kN"]),
    ("long-length", dict(trials={"a": 0.073, "b": 0.0578}), ["trial 'a'", "passive force at rest", "unusually long"]),
    ("fit-bounds-not-fitted-by-default", dict(toml_extra='\n[fit_bounds]\n"ce.l_opt" = [0.02, 0.03]\n'),
     ["field 'fit_bounds'", "no sub-model fits ce.l_opt by default", "--fit"]),
]


@pytest.mark.parametrize("name, kw, words", WARNINGS, ids=[w[0] for w in WARNINGS])
def test_implausible_data_is_a_warning(name, kw, words, tmp_path, capsys):
    code, out, err = check(write(tmp_path / "ds", **kw), capsys)
    assert code == 0 and out.startswith("OK"), err
    assert err.startswith("musclebench: warning:"), err
    for w in words:
        assert w in err, (w, err)


def test_trial_id_with_escape_sequence(tmp_path, capsys):
    d = write(tmp_path / "ds")
    text = (d / "trials.csv").read_text().replace("\nb,", '\n"b\x1b[31m",')
    (d / "trials.csv").write_text(text)
    code, out, err = check(d, capsys)
    assert code == 2 and "control characters" in err and "\x1b" not in err


def test_check_accepted_length_never_crashes_simulation(tmp_path, capsys):
    """The longest length the check accepts (error threshold) still simulates."""
    from musclebench.data.plausibility import length_problem
    import musclebench as mb

    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    params = comb.parameters("piglet")
    ls = np.linspace(0.046, 0.2, 80)
    ok = [l for l in ls if length_problem(comb, params, float(l))[0] is None]
    assert ok and max(ok) < 0.1
    for l in (min(ok), max(ok)):
        assert main(["simulate", "--l-mtc", repr(float(l)), "--dt", "0.01"]) == 0
    capsys.readouterr()


def test_a_short_stimulation_well_sampled_is_fine(tmp_path, capsys):
    """The sampling rule is about samples, not durations: a 30 ms stimulation sampled at
    100 Hz holds 4 samples (0.10, 0.11, 0.12, 0.13) and passes; the relaxation tail of 1.37 s
    is far below the 60 s limit."""
    code, out, err = check(write(tmp_path / "ds", t_off=0.13), capsys)
    assert code == 0 and out.startswith("OK adv"), err


def test_trials_csv_with_cr_only_line_ends(tmp_path, capsys):
    """CR-only line ends (old Mac exports) are lines: the same trials as with LF, not the csv
    module's "open the file in universal-newline mode"."""
    from musclebench.data import load_dataset

    d = write(tmp_path / "ds")
    lf = load_dataset(d)
    raw = (d / "trials.csv").read_bytes()
    (d / "trials.csv").write_bytes(raw.replace(b"\n", b"\r"))
    code, out, err = check(d, capsys)
    assert code == 0 and out.startswith("OK adv"), err
    assert load_dataset(d).trials == lf.trials


def test_trials_csv_field_over_128_kib(tmp_path, capsys):
    """A field longer than the csv module's default limit (131072) is read and reported as
    what it is, shortened, with the other trials still checked."""
    d = write(tmp_path / "ds")
    lines = (d / "trials.csv").read_text().splitlines()
    lines[3] = "a,0.0615," + "1" * 140_000 + ",0.05"
    (d / "trials.csv").write_text("\n".join(lines) + "\n")
    code, out, err = check(d, capsys)
    assert code == 2
    assert "trials.csv line 4: time is '1111" in err and "(140000 characters) (NaN or " \
        "infinite)" in err
    assert len(err) < 400 and "field limit" not in err


# -- hostile files ---------------------------------------------------------------------------
def test_trials_csv_symlink_to_dev_zero(tmp_path, capsys):
    d = write(tmp_path / "ds")
    (d / "trials.csv").unlink()
    (d / "trials.csv").symlink_to("/dev/zero")
    code, out, err = check(d, capsys)
    assert code == 2 and "trials.csv: is a device; expected a regular file" in err


def test_trials_csv_is_a_fifo(tmp_path):
    d = write(tmp_path / "ds")
    (d / "trials.csv").unlink()
    os.mkfifo(d / "trials.csv")
    proc = subprocess.run([sys.executable, "-m", "musclebench", "datasets", "check", str(d)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "FIFO" in proc.stderr and "Traceback" not in proc.stderr


def test_dataset_toml_is_a_directory(tmp_path, capsys):
    d = write(tmp_path / "ds")
    (d / "dataset.toml").unlink()
    (d / "dataset.toml").mkdir()
    code, out, err = check(d, capsys)
    assert code == 2 and "dataset.toml: is a directory" in err


def test_trials_csv_too_large(tmp_path, capsys):
    d = write(tmp_path / "ds")
    with open(d / "trials.csv", "r+b") as fh:  # sparse: cheap to create, huge to read
        fh.truncate(300 * 1024 * 1024)
    code, out, err = check(d, capsys)
    assert code == 2 and "larger than the limit" in err


def test_toml_nested_5000_deep(tmp_path, capsys):
    d = write(tmp_path / "ds")
    with open(d / "dataset.toml", "a") as fh:
        fh.write("deep = " + "[" * 5000 + "]" * 5000 + "\n")
    code, out, err = check(d, capsys)
    assert code == 2 and "nested too deeply" in err


def test_fit_result_nested_deep(tmp_path, capsys):
    f = tmp_path / "fit.json"
    f.write_text("[" * 100000 + "]" * 100000)
    code = main(["velocities", "--fit-result", str(f)])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "fit result" in err and "nested too deeply" in err


def test_fit_result_is_a_fifo(tmp_path, capsys):
    f = tmp_path / "fit.json"
    os.mkfifo(f)
    code = main(["velocities", "--fit-result", str(f)])
    err = capsys.readouterr().err
    assert code == 2 and "FIFO" in err and "Traceback" not in err


def test_dataset_name_cannot_escape_in_plot(tmp_path, capsys, monkeypatch):
    d = write(tmp_path / "ds", name="../escape/x")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["datasets", "plot", str(d)]) == 0
    out = capsys.readouterr().out
    assert not (tmp_path / "escape").exists()
    files = [p.name for p in work.iterdir()]
    assert files == ["__escape__x.png"], files
    assert "wrote __escape__x.png" in out


# -- hostile importer sources ------------------------------------------------------------------
HERZOG = ROOT.parent / "shared" / "research-data" / "herzog-leonard2002-cat-soleus"
G100 = "33_isometric_piglet_guenther100.dat"


@pytest.fixture
def gsrc(tmp_path):
    if not SHARED.is_dir():
        pytest.skip("measured piglet curves not available")
    import shutil

    return Path(shutil.copytree(SHARED, tmp_path / "src"))


@pytest.mark.parametrize("content, words", [
    (b"\xff\xfe garbage", ["not UTF-8 text"]),
    (b"", ["file is empty"]),
    (b"time\tforce\n0.1\tabc\n", ["line 2", "expected two numbers"]),
], ids=["not-utf8", "empty", "non-numeric"])
def test_importer_hostile_source_file(gsrc, tmp_path, content, words, capsys):
    (gsrc / G100).write_bytes(content)
    code = main(["datasets", "import-digitized", str(gsrc), str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and G100 in err
    for w in words:
        assert w in err, err
    assert not (tmp_path / "out").exists()  # nothing created, not even the directory


def test_importer_source_is_a_fifo(gsrc, tmp_path, capsys):
    (gsrc / G100).unlink()
    os.mkfifo(gsrc / G100)
    code = main(["datasets", "import-digitized", str(gsrc), str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and G100 in err and "Traceback" not in err


@pytest.mark.skipif(not HERZOG.is_dir(), reason="Herzog & Leonard data not available")
def test_herzog_truncated_source(tmp_path, capsys):
    import shutil

    src = Path(shutil.copytree(HERZOG, tmp_path / "src"))
    f = src / "dataHerzogLeonard2002Figure5.dat"
    f.write_bytes(f.read_bytes()[:2000])
    code = main(["datasets", "import-herzog", str(src), str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "fields, header has" in err
