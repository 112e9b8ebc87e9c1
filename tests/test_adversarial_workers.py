"""Adversarial corpus, part 4: misbehaving plugins, dead workers, signals, Dask schedulers.

The plugins (tests/adversarial_plugin/mb_adversarial_plugins.py) misbehave only inside fit
worker processes: sleep forever, ``os._exit(3)``, SIGKILL themselves, raise. Library cases run
in-process (forked workers, a second or two each); CLI cases load the same plugins through a
real entry point (a ``.dist-info`` on PYTHONPATH).
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import musclebench as mb
from musclebench.comparison import compare
from musclebench.executors import TaskFailure, run_tasks
from musclebench.registry import build_registry

ROOT = Path(__file__).resolve().parents[1]
PLUGIN_DIR = Path(__file__).resolve().parent / "adversarial_plugin"



def _load_plugins():
    """Import the plugin module by file: putting PLUGIN_DIR on sys.path would expose its
    .dist-info entry point to every later registry of this test process."""
    import importlib.util

    name = "mb_adversarial_plugins"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, PLUGIN_DIR / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


mb_adversarial_plugins = _load_plugins()

GOOD = "hatze/haeufle2014/haeufle2014"


@pytest.fixture(scope="module")
def registry():
    reg = build_registry(extra_plugins=[mb_adversarial_plugins.Plugin()])
    assert {"sleepy", "exiter", "killer", "raiser"} <= set(reg.names("eccentric"))
    return reg


@pytest.fixture(scope="module")
def small():
    return mb.load_dataset(mb.data.default_dataset_path()).subset(["h100", "h110"])


@pytest.fixture(scope="module")
def small_dir(small, tmp_path_factory):
    d = tmp_path_factory.mktemp("small") / "ds"
    mb.data.write_dataset(small, d)
    return d


def _cmp(small, registry, eccentric, **kw):
    args = dict(activation=["hatze"], eccentric=eccentric, series=["haeufle2014"],
                registry=registry, starts=1, max_nfev=3, switching="fixed", jobs=1, isolate=True)
    args.update(kw)
    return compare(small, **args)


def _row(ranking, name):
    return next(r for r in ranking.rows if r["combination"] == name)


# -- library: one bad combination fails alone ---------------------------------------------------
@pytest.mark.parametrize("bad, words", [
    ("exiter", ["worker process exited with code 3"]),
    ("killer", ["worker process was killed by SIGKILL"]),
    ("raiser", ["RuntimeError", "boom from raiser", "third-party sub-models: eccentric 'raiser'"]),
])
def test_bad_worker_fails_only_its_combination(bad, words, small, registry):
    ranking = _cmp(small, registry, ["haeufle2014", bad])
    good, failed = _row(ranking, GOOD), _row(ranking, f"hatze/{bad}/haeufle2014")
    assert good["status"] == "ok" and good["rank"] == 1
    assert failed["status"] == "failed"
    for w in words:
        assert w in failed["message"], failed["message"]


def test_stuck_fit_hits_the_time_limit(small, registry):
    t0 = time.perf_counter()
    ranking = _cmp(small, registry, ["haeufle2014", "sleepy"], fit_timeout=1.5)
    elapsed = time.perf_counter() - t0
    row = _row(ranking, "hatze/sleepy/haeufle2014")
    assert row["status"] == "failed" and "per-fit time limit of 1.5 s" in row["message"]
    assert _row(ranking, GOOD)["status"] == "ok"
    assert elapsed < 20


def test_all_bad_plugins_at_once_with_two_jobs(small, registry):
    ranking = _cmp(small, registry, ["haeufle2014", "sleepy", "exiter", "killer", "raiser"],
                   jobs=2, fit_timeout=2)
    status = {r["combination"]: r["status"] for r in ranking.rows}
    assert status.pop(GOOD) == "ok"
    assert set(status.values()) == {"failed"} and len(status) == 4


def test_dead_worker_then_resume(small, registry, tmp_path):
    out = tmp_path / "out"
    first = _cmp(small, registry, ["haeufle2014", "exiter"], output=out)
    saved = sorted(p.name for p in (out / "fits").glob("*.json"))
    assert saved == ["hatze__haeufle2014__haeufle2014.json"]  # the lost fit is not cached
    again = _cmp(small, registry, ["haeufle2014", "exiter"], output=out, resume=True)
    assert _row(again, GOOD)["sse"] == _row(first, GOOD)["sse"]
    assert "exited with code 3" in _row(again, "hatze/exiter/haeufle2014")["message"]


def test_genuine_failure_is_cached_for_resume(small, registry, tmp_path):
    out = tmp_path / "out"
    _cmp(small, registry, ["raiser"], output=out)
    assert (out / "fits" / "hatze__raiser__haeufle2014.json").is_file()


# -- executors directly -----------------------------------------------------------------------------
def test_run_tasks_without_on_error_raises():
    with pytest.raises(TaskFailure, match="exited with code 5"):
        run_tasks([(os._exit, (5,))], isolate=True)


def test_run_tasks_timeout_and_order():
    res = run_tasks([(time.sleep, (30,)), (pow, (2, 3)), (pow, (3, 2))], jobs=2, timeout=1.0,
                    on_error=lambda i, why: f"lost {i}: {why}")
    assert res[1:] == [8, 9] and res[0].startswith("lost 0:") and "time limit" in res[0]


def test_run_tasks_unpicklable_result():
    res = run_tasks([(threading.Lock, ())], isolate=True, on_error=lambda i, why: why)
    assert "could not be returned" in res[0]


def test_worker_exception_escaping_task():
    def task():
        raise SystemExit(7)

    res = run_tasks([(task, ())], isolate=True, on_error=lambda i, why: why)
    assert res == ["SystemExit: 7"]


# -- the CLI: signals and parents ----------------------------------------------------------------
def _cli(small_dir, tmp_path, *extra):
    env = dict(os.environ, PYTHONPATH=str(PLUGIN_DIR), MB_ADV_PIDDIR=str(tmp_path))
    args = [sys.executable, "-m", "musclebench", "compare", str(small_dir), "--activation",
            "hatze", "--series", "haeufle2014", "--starts", "1", "--max-nfev", "3",
            "--switching", "fixed", *extra]
    return subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for_worker(tmp_path, timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline:
        pids = [int(p.name) for p in tmp_path.iterdir() if p.name.isdigit()]
        if pids:
            return pids[0]
        time.sleep(0.1)
    raise AssertionError("the sleepy worker never started")


def _gone(pid, timeout=10.0) -> bool:
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        try:  # a zombie of ours counts as gone
            with open(f"/proc/{pid}/stat") as fh:
                if fh.read().split(")")[-1].split()[0] == "Z":
                    return True
        except OSError:
            return True
        time.sleep(0.1)
    return False


def test_cli_bad_plugins_complete_with_failed_rows(small_dir, tmp_path):
    proc = _cli(small_dir, tmp_path, "--eccentric", "haeufle2014,exiter,raiser", "--jobs", "2",
                "--format", "json")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "BrokenProcessPool" not in err
    rows = {r["combination"]: r for r in json.loads(out)["ranking"]}
    assert rows[GOOD]["status"] == "ok"
    assert "exited with code 3" in rows["hatze/exiter/haeufle2014"]["message"]


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_cli_signal_stops_run_promptly(sig, code, word, small_dir, tmp_path):
    out_dir = tmp_path / "out"
    proc = _cli(small_dir, tmp_path, "--eccentric", "haeufle2014,sleepy", "--jobs", "2",
                "--output", str(out_dir))
    try:
        worker = _wait_for_worker(tmp_path)
        time.sleep(0.3)
        t0 = time.time()
        proc.send_signal(sig)  # the main process only, as `timeout` and batch systems do
        _, err = proc.communicate(timeout=30)
        elapsed = time.time() - t0
    finally:
        proc.kill()
    assert proc.returncode == code, err
    assert elapsed < 10
    assert word in err and "--resume" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert _gone(worker), "the worker outlived the run"
    assert not (out_dir / ".musclebench.lock").exists()


def test_cli_workers_die_with_a_killed_parent(small_dir, tmp_path):
    proc = _cli(small_dir, tmp_path, "--eccentric", "sleepy", "--jobs", "2")
    try:
        worker = _wait_for_worker(tmp_path)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert _gone(worker), "the worker outlived its killed parent"


# -- Dask schedulers --------------------------------------------------------------------------------
def test_silent_scheduler_errors_within_its_timeout(small_dir, tmp_path):
    pytest.importorskip("distributed")
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    port = srv.getsockname()[1]
    held = []
    threading.Thread(target=lambda: [held.append(srv.accept()) for _ in range(8)],
                     daemon=True).start()
    t0 = time.time()
    proc = _cli(small_dir, tmp_path, "--eccentric", "haeufle2014", "--scheduler",
                f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "1")
    _, err = proc.communicate(timeout=60)
    srv.close()
    assert proc.returncode == 2, err
    assert "cannot reach the Dask scheduler" in err and "Traceback" not in err
    assert time.time() - t0 < 30


def test_refused_scheduler_errors(small_dir, tmp_path):
    pytest.importorskip("distributed")
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    proc = _cli(small_dir, tmp_path, "--eccentric", "haeufle2014", "--scheduler",
                f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "1")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "cannot reach the Dask scheduler" in err
    assert "Traceback" not in err


def test_test_plugins_do_not_leak_into_the_installed_registry():
    assert "sleepy" not in build_registry().names("eccentric")
