"""Adversarial corpus, part 5: what ``datasets new`` reads from lab files, and what it refuses.

Every unit the importer meets in a header (``time (ms)``, ``time_ms``, ``t / ms``, ``µs`` in
both of its Unicode spellings, ``kN``, ``g``, ...) is either converted (the values are checked
against hand-converted ones) or refused with a message naming the file, the column and the
unit text; a time column without a unit whose times are implausible as seconds is refused
(docs/datasets.md, "Units"); awkward text files (CR-only line ends, fields over 128 KiB, a
Windows-1252 ellipsis) are read as they are, and a ``.mat`` vector of the wrong length is
named as such. Sources are written by hand in tmp_path; nothing is fitted.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.io

from musclebench.cli import main
from musclebench.data.tabular import TableOptions, new_dataset, read_trials
from musclebench.errors import DatasetError

#: Sample times [ms] 0, 10, ..., 1500 and forces [mN] of a plausible ICE (20 N plateau).
T_MS = np.arange(0, 1501, 10)
META = {"name": "imp", "description": "adversarial import", "citation": "none",
        "species": "pig", "muscle": "x", "preset": "piglet",
        "protocol": {"t_on": 0.1, "t_off": 1.1}}


def force_mn(t_ms=T_MS, peak=20000.0):
    t = np.asarray(t_ms, float)
    f = np.where(t < 100, 50.0, 50.0 + peak * (1 - np.exp(-(t - 100) / 30.0)))
    return np.round(np.where(t >= 1100, 50.0 + (f - 50.0) * np.exp(-(t - 1100) / 30.0), f), 3)


def table(path: Path, header: str, times, *columns, newline="\n", encoding="utf-8") -> Path:
    rows = [header] + [",".join([repr(float(x)) if not float(x).is_integer() else str(int(x))
                                 for x in row]) for row in zip(times, *columns)]
    path.write_bytes((newline.join(rows) + newline).encode(encoding))
    return path


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


# -- units that are read: exact conversions -----------------------------------------------------
@pytest.mark.parametrize("head, scale", [
    ("t (ms)", 1), ("time [ms]", 1), ("time_ms", 1), ("t / ms", 1), ("Time [s]", 1e-3),
    ("time (\u00b5s)", 1000), ("time (\u03bcs)", 1000), ("time_us", 1000), ("t [usec]", 1000),
], ids=["paren", "bracket", "underscore", "iso", "seconds", "micro-sign", "greek-mu",
        "us-suffix", "usec"])
def test_time_units_in_headers_are_converted(tmp_path, head, scale):
    """250 ms written in the header's unit is 0.25 s exactly (hand-converted)."""
    times = T_MS * scale
    src = table(tmp_path / "ice.csv", f"{head},F (mN)", times, force_mn())
    trials, actions, _ = read_trials([src], TableOptions(lengths=[0.0615]))
    assert trials[0].time[25] == 0.25 and trials[0].time[-1] == 1.5
    assert "(header)" in actions[0] and "(default)" not in actions[0].split("force")[0]


@pytest.mark.parametrize("head, scale", [
    ("F (mN)", 1), ("force [N]", 1e-3), ("F_mN", 1), ("F (kN)", 1e-6), ("force_N", 1e-3),
], ids=["mN", "N", "mN-suffix", "kN", "N-suffix"])
def test_force_units_in_headers_are_converted(tmp_path, head, scale):
    """1500 mN in the header's unit is 1.5 N (to rounding of the written decimal)."""
    f = force_mn()
    f[30] = 1500.0
    src = table(tmp_path / "ice.csv", f"time (ms),{head}", T_MS, f * scale)
    trials, _, _ = read_trials([src], TableOptions(lengths=[0.0615]))
    assert trials[0].force[30] == pytest.approx(1.5, rel=1e-12)
    assert trials[0].id == head.split(" ")[0].split("_")[0]  # the unit is not part of the id


def test_length_units_in_headers_are_converted(tmp_path):
    src = tmp_path / "long.csv"
    src.write_text("time_ms,F_mN,l_mtc_mm\n" + "".join(
        f"{t},{float(f)!r},61.5\n" for t, f in zip(T_MS, force_mn())))
    trials, _, _ = read_trials([src], TableOptions(length_column="l_mtc_mm"))
    assert trials[0].l_mtc == 0.0615 and trials[0].time[25] == 0.25


@pytest.mark.parametrize("spelling", ["us", "\u00b5s", "\u03bcs"], ids=["us", "micro", "mu"])
def test_time_unit_option_accepts_both_mu_characters(tmp_path, spelling, capsys):
    src = table(tmp_path / "ice.csv", "time,F", T_MS * 1000, force_mn() / 1000)
    code, out, err = run(["datasets", "new", str(tmp_path / "ds"), "--from", str(src),
                          "--name", "x", "--description", "d", "--citation", "c", "--species",
                          "s", "--muscle", "m", "--preset", "piglet", "--t-on", "0.1",
                          "--t-off", "1.1", "--lengths", "0.0615", "--time-unit", spelling],
                         capsys)
    assert code == 0, err
    assert "t 0..1.5 s" in out and "in us (--time-unit)" in out


# -- units that are not read: refused, naming file, column and unit text ---------------------------
@pytest.mark.parametrize("header, column, unit", [
    ("time (min),F", "time (min)", "min"),
    ("time (h),F", "time (h)", "h"),
    ("time (ns),F", "time (ns)", "ns"),
    ("time,F (g)", "F (g)", "g"),
    ("time,F_g", "F_g", "g"),
    ("time,F (V)", "F (V)", "V"),
    ("time,F (% F_max)", "F (% F_max)", "% F_max"),
    ("time,F (ch1)", "F (ch1)", "ch1"),
    ("time,F (MN)", "F (MN)", "MN"),
], ids=["minutes", "hours", "ns", "grams", "grams-suffix", "volts", "relative", "channel",
        "meganewton"])
def test_unit_not_read_is_refused_never_dropped(tmp_path, header, column, unit):
    src = table(tmp_path / "ice.csv", header, T_MS / 1000, force_mn() / 1000)
    with pytest.raises(DatasetError) as exc:
        read_trials([src], TableOptions(lengths=[0.0615]))
    msg = str(exc.value)
    assert f"ice.csv, column '{column}': unit '{unit}' in the header is not a" in msg, msg
    assert ("--time-unit" if column.startswith("time") else "--force-unit") in msg


def test_unit_option_and_header(tmp_path):
    """A unit option names the unit of a header whose text is no unit ('(ch1)', noted), but
    contradicts one that is a unit, read or not ('(g)', '(µs)' against ms)."""
    src = table(tmp_path / "a.csv", "time,F (ch1)", T_MS, force_mn())
    trials, actions, _ = read_trials([src], TableOptions(lengths=[0.0615], time_unit="ms",
                                                         force_unit="mN"))
    assert trials[0].force[0] == 0.05 and "header text 'ch1' is not a unit" in actions[0]
    src = table(tmp_path / "b.csv", "time,F (g)", T_MS, force_mn())
    with pytest.raises(DatasetError, match=r"b\.csv, column 'F \(g\)': the header says 'g' but "
                                           r"--force-unit is 'mN'"):
        read_trials([src], TableOptions(lengths=[0.0615], time_unit="ms", force_unit="mN"))
    src = table(tmp_path / "c.csv", "time (\u00b5s),F", T_MS * 1000, force_mn())
    with pytest.raises(DatasetError, match="the header says '\u00b5s' but --time-unit is 'ms'"):
        read_trials([src], TableOptions(lengths=[0.0615], time_unit="ms"))


def test_mat_variable_names_carry_units(tmp_path):
    scipy.io.savemat(tmp_path / "r.mat", {"t_ms": T_MS.astype(float), "F_mN": force_mn()})
    trials, actions, _ = read_trials([tmp_path / "r.mat"], TableOptions(lengths=[0.0615]))
    assert trials[0].time[25] == 0.25 and trials[0].force[0] == 0.05
    assert "in ms (header)" in actions[0] and "in mN (header)" in actions[0]


# -- no unit: plausibility against protocol and sampling ---------------------------------------
def test_time_in_ms_without_unit_is_refused(tmp_path, capsys):
    """Times 0..1500 without a unit, stimulation 0.1-1.1 s, no --t-end: read as seconds the
    recording would go on 1499 s after the stimulation; refused, pointing to --time-unit."""
    src = table(tmp_path / "ice.csv", "time,a", T_MS, force_mn() / 1000)
    base = ["datasets", "new", str(tmp_path / "ds"), "--from", str(src), "--name", "x",
            "--description", "d", "--citation", "c", "--species", "s", "--muscle", "m",
            "--preset", "piglet", "--t-on", "0.1", "--t-off", "1.1", "--lengths", "61.5",
            "--length-unit", "mm"]
    code, out, err = run(base, capsys)
    assert code == 2 and out == ""
    assert "t_end = 1500 s is 1498.9 s after the stimulation ends" in err
    assert "are the times in ms?" in err and "give --time-unit ms" in err
    assert not (tmp_path / "ds").exists()
    code, out, err = run(base + ["--time-unit", "ms"], capsys)  # the same file, its unit given
    assert code == 0 and "t 0..1.5 s" in out, err


def test_short_recording_in_ms_without_unit_is_refused(tmp_path):
    """A 60 ms recording (1 kHz, stimulation 5-25 ms) read as seconds ends within a minute of
    t_off, but its stimulation would hold no sample at all."""
    t = np.arange(0, 61)  # ms
    src = table(tmp_path / "tw.csv", "time,a", t, force_mn(t * 20) / 1000)
    meta = {**META, "protocol": {"t_on": 0.005, "t_off": 0.025}}
    with pytest.raises(DatasetError) as exc:
        new_dataset([src], tmp_path / "ds", meta, TableOptions(lengths=[0.0615]))
    msg = str(exc.value)
    assert "trial 'a': 0 of its 61 samples (t 0..60 s) lie within its stimulation" in msg
    assert "are the times in ms?" in msg and "[trial 'a' = tw.csv, column 'a']" in msg
    rep = new_dataset([src], tmp_path / "ds", meta, TableOptions(lengths=[0.0615],
                                                                 time_unit="ms"))
    assert rep.dataset.trial("a").time[-1] == 0.06


def test_forces_in_mn_without_unit(tmp_path):
    """Forces in mN without a unit and F_max only the preset's (not held fixed): 20 N read as
    20000 N, 668 x the preset F_max; refused with the hint. Without a preset the message names
    the sub-models' defaults (it said "preset None")."""
    src = table(tmp_path / "ice.csv", "time (ms),a", T_MS, force_mn())
    for preset, source in (("piglet", "of preset 'piglet'"),
                           (None, "the sub-models' default, no preset")):
        meta = {k: v for k, v in META.items() if k != "preset"}
        if preset:
            meta["preset"] = preset
        with pytest.raises(DatasetError) as exc:
            new_dataset([src], tmp_path / "ds", meta, TableOptions(lengths=[0.0615]))
        msg = str(exc.value)
        assert "peak force 20050 N is 668 x F_max = 30 N" in msg and source in msg
        assert "give --force-unit mN" in msg


# -- awkward text files -------------------------------------------------------------------------
def test_cr_only_line_ends_are_lines(tmp_path):
    lf = table(tmp_path / "lf.csv", "time (ms),a", T_MS, force_mn())
    cr = table(tmp_path / "cr.csv", "time (ms),a", T_MS, force_mn(), newline="\r")
    a, _, _ = read_trials([lf], TableOptions(lengths=[0.0615]))
    b, _, _ = read_trials([cr], TableOptions(lengths=[0.0615]))
    assert b[0] == a[0] and b[0].n_points == T_MS.size


def test_field_over_128_kib_is_read(tmp_path):
    """A notes column holding one 200 000-character field (the csv module's default limit is
    131072): the file is read, not a traceback."""
    src = tmp_path / "notes.csv"
    rows = ["time (ms),a (mN),notes"] + [f"{t},{float(f)!r}," for t, f in zip(T_MS, force_mn())]
    rows[3] += '"' + "x" * 200_000 + '"'
    src.write_text("\n".join(rows) + "\n")
    trials, _, _ = read_trials([src], TableOptions(lengths=[0.0615], force_columns=["a (mN)"]))
    assert trials[0].n_points == T_MS.size and trials[0].force[0] == 0.05


def test_huge_bad_cell_is_shown_cut(tmp_path):
    src = tmp_path / "bad.csv"
    rows = ["time (ms),a (mN)"] + [f"{t},{float(f)!r}" for t, f in zip(T_MS, force_mn())]
    rows[3] = "20," + "y" * 200_000
    src.write_text("\n".join(rows) + "\n")
    with pytest.raises(DatasetError) as exc:
        read_trials([src], TableOptions(lengths=[0.0615]))
    msg = str(exc.value)
    assert "bad.csv line 4, column 'a (mN)': 'yyyy" in msg and "(200000 characters) is not a " \
        "number" in msg and len(msg) < 300


def test_windows_1252_ellipsis_does_not_split_a_line(tmp_path):
    """Byte 0x85 ('…' in Windows-1252) decodes as U+0085 under Latin-1, which str.splitlines
    takes for a line break: the comment line would become a data row."""
    src = table(tmp_path / "w.csv", "# rig export \u2026 channel 2\ntime (ms),a (mN)", T_MS,
                force_mn(), encoding="cp1252")
    assert b"\x85" in src.read_bytes()
    trials, _, _ = read_trials([src], TableOptions(lengths=[0.0615]))
    assert trials[0].n_points == T_MS.size


# -- .mat files ----------------------------------------------------------------------------------
def test_mat_vector_one_value_short(tmp_path):
    scipy.io.savemat(tmp_path / "s.mat", {"time": T_MS / 1000.0, "force": force_mn()[:-1]})
    n = T_MS.size
    with pytest.raises(DatasetError, match=rf"s\.mat: variable 'force' for --force-columns is a "
                                           rf"1x{n - 1} array, but the time vector 'time' has "
                                           rf"{n} values"):
        read_trials([tmp_path / "s.mat"], TableOptions(lengths=[0.06], force_columns=["force"]))
    with pytest.raises(DatasetError, match=rf"s\.mat: no force variable with one value per time "
                                           rf"\(the time vector 'time' has {n} values; other "
                                           rf"variables: 'force' \(1x{n - 1}\)\)"):
        read_trials([tmp_path / "s.mat"], TableOptions(lengths=[0.06]))
