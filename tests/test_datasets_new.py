"""``musclebench datasets new``: datasets from lab-style files (musclebench.data.tabular).

Every input is written by the tests into tmp_path: wide tables in mN/ms, one file per trial,
long format, MATLAB files (scipy.io.savemat), broken variants of each; and one end-to-end run
through the command line only (lab files -> datasets new -> datasets check -> compare).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from musclebench.cli import main
from musclebench.data import load_dataset
from musclebench.data.tabular import (
    TEMPLATE, TableOptions, new_dataset, read_metadata, read_trials, write_template,
)
from musclebench.errors import DatasetError

from conftest import run_cli

#: Metadata every test needs (preset piglet, so the plausibility checks have a model).
META = {"name": "lab", "description": "test recordings", "citation": "none",
        "species": "pig", "muscle": "test muscle", "preset": "piglet",
        "protocol": {"t_on": 0.1, "t_off": 1.1}}
#: Sample times [ms] of the hand-made trials: 0, 5, ..., 1500.
T_MS = np.arange(0, 1501, 5)


def force_mn(peak_mn: float) -> np.ndarray:
    """A plausible ICE shape in mN: rest, rise at 100 ms, plateau, relaxation after 1100 ms.
    At 250 ms the force is exactly 1500 mN for peak 2000 (values chosen for hand checks)."""
    f = np.where(T_MS < 100, 0.0, peak_mn * (1 - np.exp(-(T_MS - 100) / 60.0)))
    f = np.where(T_MS >= 1100, f * np.exp(-(T_MS - 1100) / 40.0), f)
    f = np.round(f, 3)
    f[T_MS == 250] = 1500.0
    return f


def write_wide(path: Path, sep: str = ",", peaks=(2000.0, 2600.0, 3100.0)) -> Path:
    cols = [force_mn(p) for p in peaks]
    lines = [sep.join(["time (ms)"] + [f"L{k} (mN)" for k in range(len(peaks))])]
    for i, t in enumerate(T_MS):
        lines.append(sep.join([f"{t:d}"] + [repr(float(c[i])) for c in cols]))
    path.write_text("\n".join(lines) + "\n")
    return path


def no_leftovers(parent: Path, dest_name: str) -> None:
    assert not (parent / dest_name).exists()
    assert not [p.name for p in parent.iterdir() if p.name.startswith(f".{dest_name}.")]


# -- layouts -------------------------------------------------------------------------------
def test_wide_mn_ms_column_per_length(tmp_path):
    src = write_wide(tmp_path / "ice.csv")
    rep = new_dataset([src], tmp_path / "ds", META,
                      TableOptions(lengths=[61.5, 64.0, 66.4], length_unit="mm"))
    ds = load_dataset(tmp_path / "ds")
    assert ds == rep.dataset
    assert [t.id for t in ds.trials] == ["L0", "L1", "L2"]
    assert [t.l_mtc for t in ds.trials] == [0.0615, 0.064, 0.0664]  # exact: 61.5 / 1000
    tr = ds.trial("L0")
    k = int(np.nonzero(tr.time == 0.25)[0][0])  # 250 ms -> 0.25 s exactly
    assert tr.force[k] == 1.5                   # 1500 mN -> 1.5 N exactly
    assert tr.time[-1] == 1.5 and tr.n_points == T_MS.size
    assert ds.protocol.t_end == 1.5             # t_end: the last sample time
    assert not ds.synthetic
    assert "ice.csv (sha256" in ds.metadata.provenance and "in mN (header)" in \
        ds.metadata.provenance
    assert any("MTC lengths from --lengths in mm" in a for a in rep.actions)


def test_units_from_options_and_conflict_with_header(tmp_path):
    src = tmp_path / "raw.csv"
    src.write_text("t,F\n" + "".join(f"{t},{float(f)!r}\n" for t, f in zip(T_MS, force_mn(2000))))
    trials, _, _ = read_trials([src], TableOptions(time_unit="ms", force_unit="mN",
                                                   lengths=[0.0615]))
    assert trials[0].time[50] == 0.25 and trials[0].force[50] == 1.5
    wide = write_wide(tmp_path / "w.csv")
    with pytest.raises(DatasetError, match=r"w\.csv, column 'L0 \(mN\)': the header says 'mN' "
                                           r"but --force-unit is 'N'"):
        read_trials([wide], TableOptions(force_unit="N", lengths=[1, 2, 3]))


def test_one_file_per_trial_whitespace(tmp_path):
    files = []
    for tag, peak in (("h100", 2000.0), ("h108", 2600.0)):
        p = tmp_path / f"{tag}.txt"
        p.write_text("# exported by the lab rig\ntime\tforce\n" + "".join(
            f"{t / 1000}   {f / 1000}\n" for t, f in zip(T_MS, force_mn(peak))))
        files.append(p)
    rep = new_dataset(files, tmp_path / "ds", META, TableOptions(lengths=[0.0615, 0.0664]))
    ds = rep.dataset
    assert [t.id for t in ds.trials] == ["h100", "h108"]  # file names
    assert ds.trial("h108").l_mtc == 0.0664
    assert ds.trial("h100").force[50] == 1.5


def test_one_file_per_trial_with_length_column(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("time [ms];force [mN];length [mm]\n" + "".join(
        f"{t};{float(f)!r};61.5\n" for t, f in zip(T_MS, force_mn(2000))))
    trials, _, origin = read_trials([p], TableOptions(length_column="length"))
    assert len(trials) == 1 and trials[0].l_mtc == 0.0615 and trials[0].id == "l61.5mm"
    assert origin[trials[0].id] == "a.csv, column 'length [mm]' = 61.5"


def test_long_format_trial_and_length_columns(tmp_path):
    p = tmp_path / "long.csv"
    rows = ["trial;l_mm;t_ms;F_mN"]
    for tid, l_mm, peak in (("a", "61,5", 2000.0), ("b", "64", 2600.0)):
        for t, f in zip(T_MS, force_mn(peak)):
            rows.append(f"{tid};{l_mm};{t};{str(f).replace('.', ',')}")
    p.write_text("\n".join(rows) + "\n")
    opts = TableOptions(time_column="t_ms", force_columns=["F_mN"], trial_column="trial",
                        length_column="l_mm", time_unit="ms", force_unit="mN",
                        length_unit="mm", decimal_comma=True)
    ds = new_dataset([p], tmp_path / "ds", META, opts).dataset
    assert [(t.id, t.l_mtc, t.n_points) for t in ds.trials] == [("a", 0.0615, 301),
                                                                ("b", 0.064, 301)]
    assert ds.trial("a").force[50] == 1.5
    with pytest.raises(DatasetError, match=r"long\.csv line 2, column 'F_mN': '0,0' is not a "
                                           r"number \(a decimal comma\? pass --decimal-comma\)"):
        read_trials([p], TableOptions(**{**opts.__dict__, "decimal_comma": False}))


def test_long_format_by_length_and_ragged_wide(tmp_path):
    p = tmp_path / "bylen.tsv"
    rows = ["time\tforce\tlength"]
    for l_m, peak in ((0.0615, 2.0), (0.0664, 3.0)):
        rows += [f"{t / 1000}\t{f / 1000}\t{l_m}" for t, f in zip(T_MS, force_mn(peak * 1000))]
    p.write_text("\n".join(rows) + "\n")
    trials, _, _ = read_trials([p], TableOptions(length_column="length"))
    assert [(t.id, t.l_mtc) for t in trials] == [("l61.5mm", 0.0615), ("l66.4mm", 0.0664)]
    # wide table whose second column ends early: the empty cells are skipped and counted
    w = tmp_path / "ragged.csv"
    w.write_text("time,a,b\n" + "".join(
        f"{t},{f},{'' if i > 200 else f}\n" for i, (t, f) in enumerate(zip(T_MS, force_mn(2)))))
    trials, actions, _ = read_trials([w], TableOptions(lengths=[0.06, 0.065]))
    assert trials[0].n_points == 301 and trials[1].n_points == 201
    assert "100 empty force cell(s) skipped" in actions[0]


def test_no_header_column_indices(tmp_path):
    p = tmp_path / "plain.dat"
    p.write_text("".join(f"{i} {t} {f}\n" for i, (t, f) in enumerate(zip(T_MS,
                                                                      force_mn(2000)))))
    with pytest.raises(DatasetError, match=r"plain\.dat line 1: the first row .* looks like "
                                           r"data, not a header; pass --no-header"):
        read_trials([p], TableOptions(lengths=[61.5], length_unit="mm"))
    trials, _, _ = read_trials([p], TableOptions(header=False, time_column=2,
                                                 force_columns=["3"], time_unit="ms",
                                                 force_unit="mN", lengths=[61.5],
                                                 length_unit="mm", trial_ids=["x"]))
    assert trials[0].id == "x" and trials[0].force[50] == 1.5 and trials[0].time[50] == 0.25
    with pytest.raises(DatasetError, match=r"--time-column 0: column indices start at 1"):
        read_trials([p], TableOptions(header=False, time_column=0, lengths=[1, 2]))


def test_mat_matrix_and_scalar_length(tmp_path):
    f = np.column_stack([force_mn(2000), force_mn(2600)])
    scipy.io.savemat(tmp_path / "rig.mat", {"t_ms": T_MS.astype(float).reshape(1, -1),
                                            "F": f.T, "L": np.array([61.5, 66.4]),
                                            "note": "trial block 3"})
    opts = TableOptions(time_column="t_ms", force_columns=["F"], length_column="L",
                        time_unit="ms", force_unit="mN", length_unit="mm")
    ds = new_dataset([tmp_path / "rig.mat"], tmp_path / "ds", META, opts).dataset
    assert [(t.id, t.l_mtc) for t in ds.trials] == [("F_1", 0.0615), ("F_2", 0.0664)]
    assert ds.trial("F_1").time[50] == 0.25 and ds.trial("F_1").force[50] == 1.5
    assert ds.trial("F_2").peak_force == pytest.approx(2.6, rel=1e-3)
    # variables found by default: 'time' and every other vector of its length
    scipy.io.savemat(tmp_path / "b.mat", {"time": T_MS / 1000, "force": force_mn(2000) / 1000})
    trials, _, _ = read_trials([tmp_path / "b.mat"], TableOptions(lengths=[0.0615]))
    assert trials[0].force[50] == 1.5 and trials[0].id == "force"
    with pytest.raises(DatasetError, match=r"b\.mat: no variable 'Fz' for --force-columns "
                                           r"\(variables: 'time', 'force'\)"):
        read_trials([tmp_path / "b.mat"], TableOptions(force_columns=["Fz"], lengths=[1]))
    (tmp_path / "bad.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(DatasetError, match=r"bad\.mat: not a readable MATLAB file"):
        read_trials([tmp_path / "bad.mat"], TableOptions(lengths=[1]))


def test_delimiters_sniffed(tmp_path):
    for name, sep in (("c.csv", ","), ("s.csv", ";"), ("t.tsv", "\t"), ("w.txt", "  ")):
        trials, _, _ = read_trials([write_wide(tmp_path / name, sep)],
                                   TableOptions(lengths=[61.5, 64, 66.4], length_unit="mm"))
        assert [t.id for t in trials] == ["L0", "L1", "L2"], name
        assert trials[0].force[50] == 1.5


# -- errors: one message naming file and column/field; nothing written ------------------------
@pytest.mark.parametrize("case, pattern", [
    ("text", r"bad\.csv line 5, column 'L1 \(mN\)': 'oops' is not a number"),
    ("decreasing", r"bad\.csv line 6, column 'time \(ms\)': time goes back from 0\.015 s "
                   r"\(bad\.csv line 5\); times must increase within bad\.csv, column 'L0"),
    ("negative", r"bad\.csv line 2, column 'time \(ms\)': time -0\.005 s is negative"),
    ("column", r"bad\.csv: no column 'Force' for --force-columns \(columns: 'time \(ms\)', "
               r"'L0 \(mN\)', 'L1 \(mN\)', 'L2 \(mN\)'\)"),
    ("lengths", r"--lengths: 2 value\(s\) for 3 trial\(s\) \(bad\.csv, column 'L0 \(mN\)'; "),
    ("nolength", r"no MTC length for bad\.csv, column 'L0 \(mN\)' \(and 2 more\): give one "
                 r"per trial with --lengths"),
    ("fields", r"bad\.csv line 4: 5 fields, the header has 4"),
    ("ids", r"trial id 'x' is used by bad\.csv, column 'L0 \(mN\)' and by bad\.csv, column "
            r"'L1 \(mN\)'; give distinct ids with --trial-ids"),
])
def test_bad_tables(tmp_path, case, pattern):
    src = write_wide(tmp_path / "bad.csv")
    lines = src.read_text().splitlines()
    opts = dict(lengths=[61.5, 64, 66.4], length_unit="mm")
    if case == "text":
        lines[4] = lines[4].split(",")[0] + ",1.0,oops,2.0"
    elif case == "decreasing":
        lines[5] = "10" + lines[5][lines[5].index(","):]
    elif case == "negative":
        lines[1] = "-5" + lines[1][lines[1].index(","):]
    elif case == "column":
        opts["force_columns"] = ["Force"]
    elif case == "lengths":
        opts["lengths"] = [61.5, 64]
    elif case == "nolength":
        opts.pop("lengths")
    elif case == "fields":
        lines[3] += ",7"
    elif case == "ids":
        opts["trial_ids"] = ["x", "x", "y"]
    src.write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=pattern) as exc:
        new_dataset([src], tmp_path / "ds", META, TableOptions(**opts))
    assert "\n" not in str(exc.value)
    no_leftovers(tmp_path, "ds")


def test_long_length_not_constant(tmp_path):
    p = tmp_path / "long.csv"
    rows = ["trial,l,time,force"] + [f"a,{0.0615 if i != 7 else 0.0616},{t / 1000},{f / 1000}"
                                      for i, (t, f) in enumerate(zip(T_MS, force_mn(2000)))]
    p.write_text("\n".join(rows) + "\n")
    with pytest.raises(DatasetError, match=r"long\.csv line 9, column 'l': length differs from "
                                           r"the one on line 2 within long\.csv, column 'trial'"
                                           r" = a; the MTC length must be constant"):
        new_dataset([p], tmp_path / "ds", META, TableOptions(trial_column="trial",
                                                             length_column="l"))
    no_leftovers(tmp_path, "ds")


def test_missing_metadata_names_every_field(tmp_path):
    src = write_wide(tmp_path / "w.csv")
    meta = {k: v for k, v in META.items() if k not in ("citation", "protocol")}
    with pytest.raises(DatasetError) as exc:
        new_dataset([src], tmp_path / "ds", meta, TableOptions(lengths=[61.5, 64, 66.4],
                                                               length_unit="mm"))
    msg = str(exc.value)
    for fld, opt in (("citation", "--citation"), ("protocol.t_on", "--t-on"),
                     ("protocol.t_off", "--t-off")):
        assert f"missing required field '{fld}': pass {opt}" in msg
    with pytest.raises(DatasetError, match=r"metadata field 'fixed_parameters': unknown "
                                           r"parameter 'ce.Fmax'"):
        new_dataset([src], tmp_path / "ds", {**META, "fixed_parameters": {"ce.Fmax": 30.0}},
                    TableOptions(lengths=[61.5, 64, 66.4], length_unit="mm"))
    with pytest.raises(DatasetError, match=r"metadata field 'protocol': .* is before t_off = "
                                           r"1100\.0 s; --t-on, --t-off and --t-end are in "
                                           r"seconds"):
        new_dataset([src], tmp_path / "ds", {**META, "protocol": {"t_on": 100, "t_off": 1100}},
                    TableOptions(lengths=[61.5, 64, 66.4], length_unit="mm"))
    no_leftovers(tmp_path, "ds")


def test_loader_validation_names_the_source_and_writes_nothing(tmp_path):
    """Forces in mN read as N: the loader's plausibility check refuses them (F_max fixed at
    30 N); the message names the trial and where it came from; DEST does not appear."""
    src = write_wide(tmp_path / "w.csv")
    src.write_text(src.read_text().replace(" (mN)", ""))  # no unit in the header: N assumed
    meta = {**META, "fixed_parameters": {"ce.F_max": 30.0}}
    with pytest.raises(DatasetError) as exc:
        new_dataset([src], tmp_path / "sub" / "ds", meta,
                    TableOptions(lengths=[61.5, 64, 66.4], length_unit="mm"))
    msg = str(exc.value)
    assert msg.startswith(f"dataset {tmp_path / 'sub' / 'ds'}: ")
    assert "trial 'L0'" in msg and "[trial 'L0' = w.csv, column 'L0']" in msg
    assert "give --force-unit mN" in msg and "trials.csv" not in msg
    assert not (tmp_path / "sub").exists()  # the parent it created is gone too


def test_dest_refused_unless_force(tmp_path):
    src = write_wide(tmp_path / "w.csv")
    opts = TableOptions(lengths=[61.5, 64, 66.4], length_unit="mm")
    (tmp_path / "empty").mkdir()
    new_dataset([src], tmp_path / "empty", META, opts)  # an empty directory is fine
    before = (tmp_path / "empty" / "trials.csv").read_bytes()
    with pytest.raises(DatasetError, match=r"DEST .*empty: exists and is not empty; pass "
                                           r"--force"):
        new_dataset([src], tmp_path / "empty", {**META, "name": "other"}, opts)
    rep = new_dataset([src], tmp_path / "empty", {**META, "name": "other"}, opts,
                      overwrite=True)
    assert rep.dataset.name == "other"
    assert (tmp_path / "empty" / "trials.csv").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty", "w.csv"]
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "thesis.tex").write_text("x")
    with pytest.raises(DatasetError, match=r"holds 'thesis.tex', not only dataset.toml and "
                                           r"trials.csv; --force replaces a dataset directory"):
        new_dataset([src], tmp_path / "home", META, opts, overwrite=True)
    assert (tmp_path / "home" / "thesis.tex").read_text() == "x"
    # a failing replacement keeps the old dataset
    with pytest.raises(DatasetError):
        new_dataset([src], tmp_path / "empty", {**META, "preset": "nope"}, opts,
                    overwrite=True)
    assert load_dataset(tmp_path / "empty").name == "other"


# -- the metadata template --------------------------------------------------------------------
def test_template_round_trip(tmp_path, capsys):
    tpl = tmp_path / "meta.toml"
    assert main(["datasets", "new", "--template", str(tpl)]) == 0
    assert tpl.read_text() == TEMPLATE and "wrote" in capsys.readouterr().out
    assert main(["datasets", "new", "--template", str(tpl)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert read_metadata(tpl) == {"synthetic": False, "protocol": {}, "fixed_parameters": {},
                                  "fit_bounds": {}, "notes": {}}
    src = write_wide(tmp_path / "w.csv")
    args = ["datasets", "new", str(tmp_path / "ds"), "--from", str(src), "--metadata", str(tpl),
            "--lengths", "61.5,64,66.4", "--length-unit", "mm"]
    assert main(args) == 2  # the unfilled template: every required field named
    err = capsys.readouterr().err
    assert err.count("missing required field") == 7 and "or set it in meta.toml" in err
    assert "Traceback" not in err
    filled = (TEMPLATE.replace('name = ""', 'name = "rat-edl"')
              .replace('description = ""', 'description = "three ICEs"')
              .replace('citation = ""', 'citation = "unpublished"')
              .replace('species = ""', 'species = "rat"')
              .replace('muscle = ""', 'muscle = "EDL"')
              .replace('# preset = "piglet"', 'preset = "piglet"')
              .replace("# t_on = 0.1", "t_on = 0.1").replace("# t_off = 1.1", "t_off = 1.1")
              .replace('# "ce.F_max" = 30.0', '"ce.F_max" = 30.0')
              .replace('# h085 = "starts after the rise began"', 'L1 = "electrode moved"'))
    write_template(tpl, overwrite=True)
    tpl.write_text(filled)
    assert main(args + ["--muscle", "extensor digitorum longus"]) == 0  # options override
    ds = load_dataset(tmp_path / "ds")
    assert (ds.name, ds.metadata.species, ds.metadata.muscle) == (
        "rat-edl", "rat", "extensor digitorum longus")
    assert ds.fixed_parameters == {"ce.F_max": 30.0} and ds.metadata.notes == {
        "L1": "electrode moved"}
    (tmp_path / "u.toml").write_text(filled + '\n[units]\nforce = "mN"\n')
    with pytest.raises(DatasetError, match=r"u\.toml: unknown field 'units' \(units are "
                                           r"options: --time-unit"):
        read_metadata(tmp_path / "u.toml")


def test_cli_errors_are_one_line(tmp_path, capsys):
    src = write_wide(tmp_path / "w.csv")
    base = ["datasets", "new", str(tmp_path / "ds"), "--from", str(src), "--name", "x",
            "--description", "d", "--citation", "c", "--species", "s", "--muscle", "m",
            "--preset", "piglet", "--t-on", "0.1", "--t-off", "1.1"]
    for extra, pattern in (
            (["--lengths", "61.5", "64"], "--lengths: 2 value(s) for 3 trial(s)"),
            (["--lengths", "61.5,64,x"], "--lengths 'x': not a number"),
            (["--lengths", "1", "2", "3", "--time-column", "tijd"], "w.csv: no column 'tijd' "
                                                                     "for --time-column"),
            (["--lengths", "1", "2", "3", "--set", "ce.F_max"], "--set 'ce.F_max': expected "
                                                                "NAME=VALUE")):
        assert main(base + extra) == 2
        err = capsys.readouterr().err
        assert err.startswith("musclebench: error: ") and pattern in err, err
        assert err.count("\n") == 1
    assert not (tmp_path / "ds").exists()
    assert main(base + ["--lengths", "61.5", "64", "--lengths", "66.4", "--length-unit", "mm",
                        "--set", "ce.F_max=30,series.l_SEE0=0.045"]) == 0
    out = capsys.readouterr().out
    assert "wrote 3 trials, 903 points" in out and "L0: w.csv, column 'L0 (mN)'" in out
    assert load_dataset(tmp_path / "ds").fixed_parameters == {"ce.F_max": 30.0,
                                                               "series.l_SEE0": 0.045}


# -- end to end, command line only ------------------------------------------------------------
def test_end_to_end_lab_files_to_compare(tmp_path):
    """Simulated ICEs written as a lab would (a wide semicolon CSV in mN/ms and a .mat file),
    made into a dataset, checked and compared, all through the command line."""
    from musclebench.data.literature import fixed_parameters
    from musclebench.data.synthetic import synthetic_dataset
    from musclebench.data.tomlwriter import dumps

    truth = "zajac/exponential/undamped"
    meta = dict(name="sim", description="sim", citation="none", provenance="test",
                species="pig", muscle="x")
    sim = synthetic_dataset(truth, {"a": 0.0615, "b": 0.0640, "c": 0.0664}, meta,
                            preset="piglet", dt=5e-3, noise_sd=0.05, seed=3,
                            on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))
    a, b, c = sim.trials
    with open(tmp_path / "rig.csv", "w") as fh:
        fh.write("Time (ms);61.5 mm (mN);64 mm (mN)\n")
        for i, t in enumerate(a.time):
            fh.write(f"{t * 1000:.0f};{a.force[i] * 1000:.3f};{b.force[i] * 1000:.3f}\n")
    scipy.io.savemat(tmp_path / "c.mat", {"time": c.time * 1000, "F": c.force * 1000})
    (tmp_path / "meta.toml").write_text(dumps({
        "name": "lab-e2e", "description": "simulated ICEs written like lab files",
        "synthetic": True, "citation": "none", "species": "pig", "muscle": "x",
        "preset": "piglet", "protocol": {"t_on": 0.1, "t_off": 1.1},
        "fixed_parameters": fixed_parameters("piglet", truth)}))
    r = run_cli(["datasets", "new", str(tmp_path / "ds"), "--from", str(tmp_path / "rig.csv"),
                 str(tmp_path / "c.mat"), "--metadata", str(tmp_path / "meta.toml"),
                 "--time-unit", "ms", "--force-unit", "mN", "--lengths", "61.5", "64", "66.4",
                 "--length-unit", "mm", "--trial-ids", "h100", "h104", "h108"])
    assert r.returncode == 0, r.stderr
    assert "wrote 3 trials, 903 points" in r.stdout
    r = run_cli(["datasets", "check", str(tmp_path / "ds")])
    assert r.returncode == 0 and r.stdout.startswith("OK lab-e2e (synthetic): 3 trials"), \
        r.stdout + r.stderr
    r = run_cli(["compare", str(tmp_path / "ds"), "--activation", "zajac", "--eccentric",
                 "exponential", "--series", "undamped", "--starts", "1", "--max-starts", "1",
                 "--jobs", "1"])
    assert r.returncode == 0, r.stderr
    assert "dataset lab-e2e (3 trials, 903 points); ranked by AIC" in r.stdout
    row = next(ln for ln in r.stdout.splitlines() if ln.startswith("1 "))
    assert "zajac/exponential/undamped" in row and " ok " in row
    rmse = float(row.split()[5])
    assert math.isclose(rmse, 0.05, rel_tol=0.2)  # the noise sd: the data survived the trip
