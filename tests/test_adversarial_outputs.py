"""Adversarial corpus, part 3: output folders and files.

Bad output locations are refused before any work (exit 2); concurrent writers are locked out;
results of another dataset are never mixed in; corrupt fit files are refitted; files get the
umask's mode; write errors (disk full, file size limit) are one clear message, no traceback.
"""
from __future__ import annotations

import errno
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

import musclebench as mb
import musclebench.comparison as comparison
from musclebench.cli import main
from musclebench.files import LOCK_NAME, OutputLock, atomic_write

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_DIR = Path(__file__).resolve().parent / "adversarial_plugin"
ONE = ["--activation", "hatze", "--eccentric", "haeufle2014", "--series", "haeufle2014",
       "--starts", "1", "--max-nfev", "3", "--jobs", "1", "--switching", "fixed"]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    d = tmp_path_factory.mktemp("small") / "ds"
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100", "h110"])
    mb.data.write_dataset(ds, d)
    return d


@pytest.fixture(scope="module")
def other(tmp_path_factory):
    d = tmp_path_factory.mktemp("other") / "ds"
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h085", "h091"])
    mb.data.write_dataset(ds, d)
    return d


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return code, out, err


# -- locations, refused before work -----------------------------------------------------------
def test_compare_output_is_a_file(small, tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    code, out, err = run(["compare", str(small), *ONE, "--output", str(f)], capsys)
    assert code == 2 and "--output" in err and "not a directory" in err and out == ""


def test_compare_output_below_a_file(small, tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    code, out, err = run(["compare", str(small), *ONE, "--output", str(f / "sub")], capsys)
    assert code == 2 and "is a file, not a directory" in err


def test_compare_output_figures_is_a_file(small, tmp_path, capsys):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "figures").write_text("x")
    code, out, err = run(["compare", str(small), *ONE, "--output", str(tmp_path / "out")], capsys)
    assert code == 2 and "figures exists and is not a directory" in err


def test_compare_output_unwritable(small, tmp_path, capsys, monkeypatch):
    out_dir = tmp_path / "ro"
    out_dir.mkdir()
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, m, **k: False if Path(p) == out_dir
                        else real(p, m, **k))
    code, out, err = run(["compare", str(small), *ONE, "--output", str(out_dir)], capsys)
    assert code == 2 and "not writable" in err


def test_simulate_output_is_a_directory(tmp_path, capsys):
    code, out, err = run(["simulate", "--l-mtc", "0.06", "-o", str(tmp_path)], capsys)
    assert code == 2 and "is a directory; expected a file name" in err


def test_simulate_output_trailing_slash(tmp_path, capsys):
    code, out, err = run(["simulate", "--l-mtc", "0.06", "-o", str(tmp_path / "new") + "/"],
                         capsys)
    assert code == 2 and "is a directory" in err and not (tmp_path / "new").exists()


def test_simulate_output_parent_is_a_file(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    code, out, err = run(["simulate", "--l-mtc", "0.06", "-o", str(tmp_path / "f" / "a.csv")],
                         capsys)
    assert code == 2 and "is a file, not a directory" in err


def test_simulate_output_existing_non_regular(tmp_path, capsys):
    os.mkfifo(tmp_path / "pipe")
    code, out, err = run(["simulate", "--l-mtc", "0.06", "-o", str(tmp_path / "pipe")], capsys)
    assert code == 2 and "not a regular file" in err


# -- write errors ------------------------------------------------------------------------------
def test_disk_full_is_one_message(tmp_path, capsys, monkeypatch):
    import musclebench.files as files

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files.os, "fsync", full)
    code, out, err = run(["simulate", "--l-mtc", "0.06", "--dt", "0.01", "-o",
                          str(tmp_path / "a.csv")], capsys)
    assert code == 1 and "cannot write" in err and "the disk is full" in err
    assert not list(tmp_path.iterdir())  # no temporary file left behind


def test_file_size_limit_is_one_message(tmp_path):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))

    proc = subprocess.run([sys.executable, "-m", "musclebench", "simulate", "--l-mtc", "0.06",
                           "--dt", "0.001", "-o", str(tmp_path / "a.csv")], cwd=ROOT,
                          capture_output=True, text=True, timeout=120, preexec_fn=limit)
    assert proc.returncode == 1, proc.stderr
    assert "File too large" in proc.stderr and "file size limit" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o027, 0o640), (0o077, 0o600)])
def test_files_get_the_umask_mode(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        atomic_write(tmp_path / "x.txt", "hello")
    finally:
        os.umask(old)
    assert (tmp_path / "x.txt").stat().st_mode & 0o777 == mode


# -- locks ---------------------------------------------------------------------------------------
def test_lock_held_by_live_process_refuses(small, tmp_path, capsys):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        import socket

        (out_dir / LOCK_NAME).write_text(json.dumps({"pid": sleeper.pid,
                                                     "host": socket.gethostname()}))
        code, out, err = run(["compare", str(small), *ONE, "--output", str(out_dir)], capsys)
    finally:
        sleeper.kill()
        sleeper.wait()
    assert code == 1 and f"in use by process {sleeper.pid}" in err
    assert not (out_dir / "ranking.json").exists()


def test_stale_lock_is_taken_over(small, tmp_path, capsys):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    import socket

    (out_dir / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname()}))
    code, out, err = run(["compare", str(small), *ONE, "--output", str(out_dir)], capsys)
    assert code == 0, err
    assert (out_dir / "ranking.json").is_file() and not (out_dir / LOCK_NAME).exists()


def test_lock_is_exclusive_in_process(tmp_path):
    a = OutputLock(tmp_path).acquire()
    with pytest.raises(mb.MusclebenchError, match="in use by process"):
        OutputLock(tmp_path).acquire()
    a.release()
    OutputLock(tmp_path).acquire().release()


def test_two_concurrent_runs_same_output(small, tmp_path):
    """A real second `compare` while the first is still fitting is refused; the first ends
    normally and the folder holds its results only."""
    out_dir = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(PLUGIN_DIR), MB_ADV_PIDDIR=str(tmp_path))
    base = [sys.executable, "-m", "musclebench", "compare", str(small), "--activation", "hatze",
            "--series", "haeufle2014", "--starts", "1", "--max-nfev", "3",
            "--switching", "fixed", "--output", str(out_dir)]
    first = subprocess.Popen(base + ["--eccentric", "haeufle2014,sleepy", "--fit-timeout", "4",
                                     "--jobs", "2"], cwd=ROOT, env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while not (out_dir / LOCK_NAME).exists() and time.time() < deadline:
            time.sleep(0.1)
        second = subprocess.run(base + ["--eccentric", "haeufle2014"], cwd=ROOT, env=env,
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == 1, second.stderr
        assert "is in use by process" in second.stderr and "Traceback" not in second.stderr
        _, err = first.communicate(timeout=120)
    finally:
        first.kill()
    assert first.returncode == 0, err
    ranking = json.loads((out_dir / "ranking.json").read_text())
    assert {r["combination"] for r in ranking["ranking"]} == {
        "hatze/haeufle2014/haeufle2014", "hatze/sleepy/haeufle2014"}
    assert not (out_dir / LOCK_NAME).exists()


# -- another dataset's results -----------------------------------------------------------------
def test_resume_into_other_datasets_folder_refused(small, other, tmp_path, capsys):
    out_dir = tmp_path / "out"
    assert run(["compare", str(other), *ONE, "--output", str(out_dir)], capsys)[0] == 0
    code, out, err = run(["compare", str(small), *ONE, "--output", str(out_dir), "--resume"],
                         capsys)
    assert code == 2 and "holds results of another dataset" in err and "--resume" in err


def test_fresh_run_clears_other_datasets_results(small, other, tmp_path, capsys):
    out_dir = tmp_path / "out"
    assert run(["compare", str(other), "--activation", "hatze,zajac", "--eccentric",
                "haeufle2014", "--series", "haeufle2014", "--starts", "1", "--max-nfev", "3",
                "--switching", "fixed", "--output", str(out_dir)], capsys)[0] == 0
    assert len(list((out_dir / "fits").glob("*.json"))) == 2
    code, out, err = run(["compare", str(small), *ONE, "--output", str(out_dir)], capsys)
    assert code == 0 and "removed" in err and "another dataset" in err
    fits = list((out_dir / "fits").glob("*.json"))
    assert [f.name for f in fits] == ["hatze__haeufle2014__haeufle2014.json"]
    figs = sorted(f.name for f in (out_dir / "figures").glob("*.png"))
    assert figs == ["hatze__haeufle2014__haeufle2014.png", "ranking.png", "waterfall.png"]
    blob = json.loads((out_dir / "ranking.json").read_text())
    assert blob["dataset"]["sha256"] == mb.load_dataset(small).sha256()


# -- corrupt fit files ---------------------------------------------------------------------------
def _corruptions():
    def field(name, value):
        def edit(blob):
            blob["result"][name] = value
            return blob
        return edit
    return {
        "sse-string": field("sse", "abc"),
        "values-list": field("values", [1, 2]),
        "value-string": lambda b: (b["result"]["values"].update({"ce.A_rel0": "x"}), b)[1],
        "n-points-string": field("n_points", "12"),
        "k-negative": field("k", -3),
        "key-wrong": field("key", ["a", "b", "c"]),
        "free-unknown": field("free", ["nope"]),
        "status-unknown": field("status", "great"),
        "result-not-dict": lambda b: dict(b, result=[1, 2, 3]),
        "correlated-garbage": field("correlated", [[1]]),
        "top-level-list": lambda b: [b],
        "missing-field": lambda b: (b["result"].pop("values"), b)[1],
        "stderr-string": field("stderr", {"ce.A_rel0": "big"}),
        "sse-negative-ok": field("sse", -1.0),
        "nested-too-deeply": lambda b: {"fingerprint": b["fingerprint"], "x": "DEEP"},
    }


@pytest.mark.parametrize("kind", sorted(_corruptions()))
def test_corrupt_fit_file_is_refitted(kind, small, tmp_path, monkeypatch):
    ds = mb.load_dataset(small)
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    out = tmp_path / "out"
    kw = dict(combos=[comb], starts=1, max_nfev=3, switching="fixed", output=out)
    first = comparison.compare(ds, **kw)
    path = out / "fits" / "hatze__haeufle2014__haeufle2014.json"
    blob = _corruptions()[kind](json.loads(path.read_text()))
    path.write_text(json.dumps(blob).replace('"DEEP"', "[" * 100000 + "]" * 100000))
    calls = []
    real = comparison.fit_combination
    monkeypatch.setattr(comparison, "fit_combination",
                        lambda *a: (calls.append(a[1].name), real(*a))[1])
    again = comparison.compare(ds, resume=True, **kw)
    assert calls == [comb.name]  # refitted, not reused, no crash
    assert again.rows[0]["sse"] == pytest.approx(first.rows[0]["sse"])


def test_truncated_fit_file_is_refitted(small, tmp_path, monkeypatch):
    ds = mb.load_dataset(small)
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    out = tmp_path / "out"
    kw = dict(combos=[comb], starts=1, max_nfev=3, switching="fixed", output=out)
    comparison.compare(ds, **kw)
    path = out / "fits" / "hatze__haeufle2014__haeufle2014.json"
    path.write_text(path.read_text()[:50])
    again = comparison.compare(ds, resume=True, **kw)
    assert again.rows[0]["status"] == "ok"
    json.loads(path.read_text())  # rewritten whole


# -- fingerprints follow the plugin code -------------------------------------------------------
PLUGIN_SRC = '''
from musclebench import hookimpl
from musclebench_plugins.eccentric.haeufle2014 import Haeufle2014


class CopyEcc(Haeufle2014):
    name = "copyecc"


class P:
    __name__ = "copyecc-plugin"

    @hookimpl
    def register_submodels(self, register):
        register(CopyEcc())
'''


def test_changed_plugin_source_invalidates_saved_fits(small, tmp_path, monkeypatch):
    import importlib

    from musclebench.registry import build_registry

    (tmp_path / "copyecc_mod.py").write_text(PLUGIN_SRC)
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("copyecc_mod")
    reg = build_registry(extra_plugins=[mod.P()])
    ds = mb.load_dataset(small)
    kw = dict(activation=["hatze"], eccentric=["copyecc"], series=["haeufle2014"],
              registry=reg, starts=1, max_nfev=3, switching="fixed", output=tmp_path / "out")
    comparison.compare(ds, **kw)
    calls = []
    real = comparison.fit_combination
    monkeypatch.setattr(comparison, "fit_combination",
                        lambda *a: (calls.append(a[1].name), real(*a))[1])
    comparison.compare(ds, resume=True, **kw)
    assert calls == []  # unchanged code: reused
    with open(tmp_path / "copyecc_mod.py", "a") as fh:
        fh.write("\n# the law changed here\n")
    import musclebench._compare_checks as checks

    checks._CODE_IDS.clear()  # a new process would read the file afresh
    comparison.compare(ds, resume=True, **kw)
    assert calls == ["hatze/copyecc/haeufle2014"]  # changed code: refitted


def test_rerun_leaves_no_stale_figures(small, tmp_path, capsys):
    out_dir = tmp_path / "out"
    two = ["--activation", "hatze,zajac", "--eccentric", "haeufle2014", "--series",
           "haeufle2014", "--starts", "1", "--max-nfev", "3", "--switching", "fixed"]
    assert run(["compare", str(small), *two, "--output", str(out_dir)], capsys)[0] == 0
    assert len(list((out_dir / "figures").glob("*.png"))) == 5  # 2 fits, overlay, ranking, waterfall
    assert run(["compare", str(small), *ONE, "--output", str(out_dir)], capsys)[0] == 0
    figs = sorted(f.name for f in (out_dir / "figures").glob("*.png"))
    assert figs == ["hatze__haeufle2014__haeufle2014.png", "ranking.png", "waterfall.png"]
