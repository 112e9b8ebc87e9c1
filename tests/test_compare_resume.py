"""--resume after an interruption gives the result of an uninterrupted run, recomputing only
the missing fits; an interrupt never leaves a half-written file."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

import musclebench as mb
import musclebench.comparison as comparison
from musclebench.comparison import compare

from conftest import ROOT

KW = dict(activation=["hatze", "zajac"], eccentric=["haeufle2014"],
          series=["haeufle2014", "constant-damping"], starts=2, max_starts=2, max_nfev=6)
NAMES = ["hatze/haeufle2014/constant-damping", "hatze/haeufle2014/haeufle2014",
         "zajac/haeufle2014/constant-damping"]


@pytest.fixture(scope="module")
def small():
    return mb.load_dataset(mb.data.default_dataset_path()).subset(["h094", "h108"])


def _combos(names):
    return [mb.combination(*n.split("/")) for n in names]


@pytest.fixture(scope="module")
def reference(small):
    return compare(small, combos=_combos(NAMES), starts=2, max_starts=2, max_nfev=6)


def _no_tmp(path: Path):
    leftovers = [p for p in path.rglob("*") if p.name.endswith(".tmp")]
    assert not leftovers, leftovers


class Interrupt:
    """Progress callback that raises KeyboardInterrupt after the n-th finished fit."""

    def __init__(self, after: int):
        self.after = after
        self.seen: list[str] = []

    def __call__(self, done, total, res):
        self.seen.append(res.combination)
        if len(self.seen) >= self.after:
            raise KeyboardInterrupt


def _counting(monkeypatch):
    calls: list[str] = []
    real = comparison.fit_combination

    def counted(dataset, comb, settings, *rest):
        calls.append(comb.name)
        return real(dataset, comb, settings, *rest)

    monkeypatch.setattr(comparison, "fit_combination", counted)
    return calls


def test_resume_after_keyboard_interrupt(small, reference, tmp_path, monkeypatch):
    out = tmp_path / "out"
    interrupt = Interrupt(1)
    with pytest.raises(KeyboardInterrupt):
        compare(small, combos=_combos(NAMES), starts=2, max_starts=2, max_nfev=6, output=out,
                progress=interrupt)
    saved = sorted(p.name for p in (out / "fits").iterdir())
    done_first = interrupt.seen[0]
    assert saved == [done_first.replace("/", "__") + ".json"]
    _no_tmp(out)
    first = json.loads((out / "fits" / saved[0]).read_text())["result"]

    calls = _counting(monkeypatch)
    seen = []
    resumed = compare(small, combos=_combos(NAMES), starts=2, max_starts=2, max_nfev=6, output=out,
                      resume=True, progress=lambda d, t, r: seen.append((d, r.combination)))
    assert sorted(calls) == sorted(set(NAMES) - {done_first})  # only the missing fits ran
    assert seen[0] == (1, done_first)  # the reused fit is reported first
    assert resumed.rows == reference.rows
    for n in NAMES:
        assert resumed.results[n].values == reference.results[n].values
        assert resumed.results[n].start_sse == reference.results[n].start_sse
    # the reused fit is the saved one: saved after the first round (its starts still open),
    # it was refined from there, its first round's time included
    assert "open" in first["start_stops"] and first["budget"] == ""
    assert "open" not in resumed.results[done_first].start_stops
    assert resumed.results[done_first].seconds >= first["seconds"]
    assert resumed.results[done_first].first_round == reference.results[done_first].first_round
    _no_tmp(out)


def test_resume_recomputes_a_deleted_fit_only(small, reference, tmp_path, monkeypatch):
    out = tmp_path / "out"
    full = compare(small, combos=_combos(NAMES), starts=2, max_starts=2, max_nfev=6, output=out)
    assert full.rows == reference.rows
    seconds = {n: full.results[n].seconds for n in NAMES}
    (out / "fits" / "hatze__haeufle2014__haeufle2014.json").unlink()
    calls = _counting(monkeypatch)
    again = compare(small, combos=_combos(NAMES), starts=2, max_starts=2, max_nfev=6, output=out,
                    resume=True)
    assert calls == ["hatze/haeufle2014/haeufle2014"]
    assert again.rows == reference.rows
    assert again.results[NAMES[0]].seconds == seconds[NAMES[0]]
    assert again.results[NAMES[2]].seconds == seconds[NAMES[2]]


def test_changed_settings_or_corrupt_file_are_not_reused(small, tmp_path, monkeypatch):
    out = tmp_path / "out"
    names = NAMES[:2]
    compare(small, combos=_combos(names), starts=1, max_starts=1, max_nfev=4, output=out)
    (out / "fits" / "hatze__haeufle2014__haeufle2014.json").write_text("{ half a file")
    calls = _counting(monkeypatch)
    compare(small, combos=_combos(names), starts=1, max_starts=1, max_nfev=4, output=out, resume=True)
    assert calls == ["hatze/haeufle2014/haeufle2014"]  # the corrupt one
    calls.clear()
    compare(small, combos=_combos(names), starts=1, max_starts=1, max_nfev=4, seed=1, output=out, resume=True)
    assert sorted(calls) == sorted(names)  # another seed: nothing reusable


def test_interrupt_during_a_write_leaves_no_partial_file(small, tmp_path, monkeypatch):
    """KeyboardInterrupt while the fit file is being written (after the temporary file got its
    bytes, before the rename): neither a .tmp leftover nor a truncated fits/*.json."""
    import musclebench.files as files

    out = tmp_path / "out"

    def interrupted_fsync(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(files.os, "fsync", interrupted_fsync)
    with pytest.raises(KeyboardInterrupt):
        compare(small, combos=_combos(NAMES[:1]), starts=1, max_starts=1, max_nfev=2, output=out)
    assert not list((out / "fits").glob("*.json"))
    _no_tmp(out)


def test_cli_sigint_then_resume(small, tmp_path):
    """The real thing: SIGINT to `musclebench compare --output` after the first fit, exit 130,
    no .tmp files, then --resume completes with the same ranking as an uninterrupted run."""
    mb.data.write_dataset(small, tmp_path / "ds")
    args = [sys.executable, "-m", "musclebench", "compare", str(tmp_path / "ds"),
            "--activation", "hatze,zajac", "--eccentric", "haeufle2014",
            "--series", "haeufle2014", "--series", "constant-damping",
            "--starts", "2", "--max-starts", "2", "--max-nfev", "6", "--jobs", "1", "--format", "json"]
    out = tmp_path / "out"
    proc = subprocess.Popen(args + ["--output", str(out)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and not line.startswith("[1/4]"):
        line = proc.stderr.readline()
    assert line.startswith("[1/4]"), line
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    _no_tmp(out)
    n_saved = len(list((out / "fits").glob("*.json")))
    assert 1 <= n_saved < 4
    resumed = subprocess.run(args + ["--output", str(out), "--resume"], cwd=ROOT,
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    clean = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert clean.returncode == 0, clean.stderr
    assert json.loads(resumed.stdout)["ranking"] == json.loads(clean.stdout)["ranking"]
    _no_tmp(out)
