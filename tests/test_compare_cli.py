"""`musclebench compare`: the output directory, JSON on stdout, and clean user errors."""
from __future__ import annotations

import csv
import json

import pytest

import musclebench as mb

from conftest import run_cli

ONE = ["--activation", "hatze", "--eccentric", "haeufle2014", "--series", "haeufle2014"]


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "out"
    proc = run_cli(["compare", "datasets/piglet", *ONE, "--starts", "1", "--format", "json",
                    "--output", str(out)], timeout=300)
    return proc, out


def test_exit_code_and_json_on_stdout(cli_run):
    proc, _ = cli_run
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    blob = json.loads(proc.stdout)
    assert blob["ranking"][0]["combination"] == "hatze/haeufle2014/haeufle2014"
    assert blob["ranking"][0]["status"] == "ok"
    assert blob["objective"].startswith("least squares")


def test_output_directory(cli_run):
    proc, out = cli_run
    assert proc.returncode == 0, proc.stderr
    for name in ("ranking.csv", "ranking.json", "parameters.csv", "report.md",
                 "figures/ranking.png", "figures/waterfall.png",
                 "figures/hatze__haeufle2014__haeufle2014.png",
                 "fits/hatze__haeufle2014__haeufle2014.json"):
        assert (out / name).is_file(), name
    for png in (out / "figures").glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    # provenance
    blob = json.loads((out / "ranking.json").read_text())
    ds = mb.load_dataset(mb.data.default_dataset_path())
    assert blob["dataset"]["sha256"] == ds.sha256()
    prov = blob["provenance"]
    assert prov["musclebench"] == mb.__version__
    settings = prov["settings"]
    assert settings["seed"] == 0 and settings["starts"] == 1
    assert settings["switching"] == "per-trial" and settings["weighting"] == "trial"
    assert {"numpy", "scipy", "lmfit"} <= set(prov["dependencies"])
    assert json.loads(proc.stdout)["ranking"] == blob["ranking"]
    # CSV tables
    rows = list(csv.DictReader((out / "ranking.csv").open()))
    assert rows[0]["combination"] == "hatze/haeufle2014/haeufle2014" and rows[0]["rank"] == "1"
    assert float(rows[0]["rmse_N"]) == pytest.approx(0.05, rel=0.05)
    params = list(csv.DictReader((out / "parameters.csv").open()))
    fitted = {r["parameter"] for r in params if r["fitted"] == "True"}
    assert {"ce.A_rel0", "activation.m", "eccentric.S_e", "series.D_SE",
            "switch.h085.t_on"} <= fitted
    assert "ce.F_max" in {r["parameter"] for r in params if r["fitted"] == "False"}
    report = (out / "report.md").read_text()
    assert "hatze/haeufle2014/haeufle2014" in report and "figures/ranking.png" in report
    assert "figures/waterfall.png" in report
    assert ds.sha256() in report


@pytest.mark.parametrize("args, words", [
    (["datasets/does-not-exist"], ["does-not-exist"]),
    (["datasets/piglet", "--activation", "nope"], ["no activation sub-model named 'nope'",
                                                   "hatze", "zajac"]),
    (["datasets/piglet", "--series", "haeufle2014,bogus"], ["'bogus'"]),
    (["datasets/piglet", "--fix", "=3"], ["--fix", "NAME=VALUE"]),
    (["datasets/piglet", "--fix", "activation.m=abc"], ["activation.m", "'abc'"]),
    (["datasets/piglet", *ONE, "--fix", "activation.mm=3"], ["--fix", "activation.mm"]),
    (["datasets/piglet", *ONE, "--fix", "activation.m=-1"], ["activation.m", "lower bound"]),
    (["datasets/piglet", *ONE, "--fit", "activation.tau"], ["--fit", "activation.tau"]),
    (["datasets/piglet", "--starts", "0"], ["--starts", "at least 1"]),
    (["datasets/piglet", "--resume"], ["--resume", "--output"]),
])
def test_user_errors_exit_2_with_one_message(args, words):
    proc = run_cli(["compare", *args], timeout=120)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("musclebench: error: "), proc.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert proc.stdout == ""
