"""The core commands ``musclebench plugins`` and ``musclebench simulate``, and the example
third-party plugin package installed with pip and found through its entry point."""
from __future__ import annotations

import csv
import io
import json
import shutil
import subprocess
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

import musclebench.registry as registry_module
from musclebench import hookimpl
from musclebench.cli import main
from musclebench.registry import build_registry

from conftest import ROOT, run_cli

COLUMNS = ["time", "F_MTC", "l_CE", "v_CE", "q", "F_CE", "F_PEE", "F_SEE", "F_SDE"]
EXAMPLE = ROOT / "examples" / "musclebench-asymmetric-activation"


def parse_csv(text: str) -> dict[str, np.ndarray]:
    rows = list(csv.reader(io.StringIO(text)))
    assert rows[0] == COLUMNS
    data = np.array(rows[1:], dtype=float)
    return {c: data[:, i] for i, c in enumerate(COLUMNS)}


# -- plugins ----------------------------------------------------------------------------------
def test_plugins_json(capsys):
    assert main(["plugins", "--format", "json"]) == 0
    out, err = capsys.readouterr()
    data = json.loads(out)
    subs = {(s["role"], s["name"]): s for s in data["submodels"]}
    builtin = {k for k, v in subs.items() if v["package"] == "musclebench"}
    assert len(builtin) == 7
    hatze = subs[("activation", "hatze")]
    assert hatze["package"] == "musclebench" and hatze["version"] == "0.1.0"
    assert "Hatze 1977" in hatze["citation"] and hatze["laws"] == ["initial_state", "derivative", "activity"]
    m = next(p for p in hatze["parameters"] if p["name"] == "m")
    assert m == {"name": "m", "default": 11.3, "lower": 0.5, "upper": 100.0, "unit": "1/s",
                 "description": "rate constant of the Ca2+ dynamics"}
    assert hatze["exclusive"] == [["c", "eta"]]
    ser = subs[("series", "haeufle2014")]
    assert {p["name"] for p in ser["parameters"]} == {"l_SEE0", "dU_nll", "dU_l", "dF_SEE0",
                                                       "D_SE", "R_SE"}
    core = {p["name"]: p for p in data["core"]["parameters"]}
    assert core["F_max"]["unit"] == "N" and core["l_opt"]["default"] == 0.015
    assert {p["name"] for p in data["presets"]} >= {"piglet", "elbow", "cat-soleus"}
    assert data["problems"] == [] and err == ""


def test_plugins_table(capsys):
    assert main(["plugins"]) == 0
    out, _ = capsys.readouterr()
    for word in ("activation", "hatze", "zajac", "exponential", "constant-damping", "undamped",
                 "musclebench 0.1.0", "Parameters of activation hatze", "1/s", "piglet",
                 "cat-soleus", "Haeufle et al. 2014", "dF_SEE0"):
        assert word in out, word


def test_plugins_warns_about_problems(monkeypatch, capsys):
    mod = types.ModuleType("mb_cli_broken")

    def register_submodels(register):
        raise ImportError("missing dependency xyz")

    mod.register_submodels = hookimpl(register_submodels)
    monkeypatch.setattr(registry_module, "_default", build_registry(extra_plugins=[mod]))
    assert main(["plugins", "--format", "json"]) == 0
    out, err = capsys.readouterr()
    assert "warning" in err and "mb_cli_broken" in err and "missing dependency xyz" in err
    assert json.loads(out)["problems"][0]["plugin"] == "mb_cli_broken"
    assert main(["plugins"]) == 0
    assert "mb_cli_broken" in capsys.readouterr().err


# -- simulate ---------------------------------------------------------------------------------
def test_simulate_csv_stdout(capsys):
    assert main(["simulate", "--activation", "hatze", "--eccentric", "haeufle2014",
                 "--series", "haeufle2014", "--preset", "piglet", "--l-mtc", "0.0523",
                 "--t-on", "0.1", "--t-off", "1.1", "--t-end", "1.5", "--dt", "0.001"]) == 0
    cols = parse_csv(capsys.readouterr().out)
    assert cols["time"].size == 1501 and cols["time"][-1] == 1.5
    i = int(np.nonzero(cols["time"] == 1.09)[0][0])
    assert round(cols["F_MTC"][i], 3) == 3.185  # MODEL.md §8, Hatze, 52.3 mm
    np.testing.assert_allclose(cols["F_SEE"] + cols["F_SDE"], cols["F_MTC"], atol=1e-12)


def test_simulate_output_file_and_json(tmp_path, capsys):
    out = tmp_path / "sub" / "ice.csv"
    args = ["simulate", "--activation", "zajac", "--l-mtc", "0.0615", "--dt", "0.01"]
    assert main(args + ["--output", str(out)]) == 0
    assert capsys.readouterr().out == ""
    from_file = parse_csv(out.read_text())
    assert main(args) == 0
    np.testing.assert_array_equal(parse_csv(capsys.readouterr().out)["F_MTC"], from_file["F_MTC"])
    assert [p.name for p in out.parent.iterdir()] == ["ice.csv"]  # no temporary files left
    js = tmp_path / "ice.json"
    assert main(args + ["--format", "json", "-o", str(js)]) == 0
    data = json.loads(js.read_text())
    assert data["combination"] == "zajac/haeufle2014/haeufle2014"
    assert data["backend"] == "compiled" and data["l_MTC"] == 0.0615
    assert list(data["columns"]) == COLUMNS and data["units"]["F_MTC"] == "N"
    np.testing.assert_allclose(data["columns"]["F_MTC"], from_file["F_MTC"], rtol=1e-15)
    assert data["parameters"]["activation.tau"] == 0.025


def test_simulate_set_and_backends(capsys):
    base = ["simulate", "--activation", "zajac", "--eccentric", "exponential", "--series",
            "constant-damping", "--l-mtc", "0.0578", "--dt", "0.01"]
    assert main(base) == 0
    ref = parse_csv(capsys.readouterr().out)
    assert main(base + ["--set", "activation.tau=0.05", "--set", "ce.A_rel0=0.2"]) == 0
    slow = parse_csv(capsys.readouterr().out)
    assert slow["F_MTC"][15] < ref["F_MTC"][15] - 0.5  # slower activation, 50 ms after t_on
    assert main(base + ["--backend", "python"]) == 0
    py = parse_csv(capsys.readouterr().out)
    assert np.max(np.abs(py["F_MTC"] - ref["F_MTC"])) < 1e-4


@pytest.mark.parametrize("extra, words", [
    (["--set", "activation.m=abc"], ["activation.m", "'abc'", "not a number"]),
    (["--set", "activation.m=-1"], ["activation.m", "-1", "lower bound 0.5"]),
    (["--set", "eccentric.F_e=5"], ["eccentric.F_e", "5", "upper bound 3"]),
    (["--set", "activation.nope=1"], ["activation.nope", "unknown"]),
    (["--set", "nope=1"], ["'nope'", "unknown"]),
    (["--set", "activation.m"], ["NAME=VALUE"]),
    (["--set", "activation.m=inf"], ["activation.m", "finite"]),
    (["--t-on", "0.5", "--t-off", "0.2"], ["t_off", "0.2", "t_on", "0.5"]),
    (["--t-on", "-0.1"], ["t_on", "-0.1", "negative"]),
    (["--t-end", "1.0"], ["t_end", "1.0", "t_off"]),
    (["--dt", "0"], ["dt", "positive"]),
    (["--dt", "-0.001"], ["dt", "positive"]),
    (["--activation", "nope"], ["activation", "'nope'", "hatze", "zajac"]),
    (["--series", "nope"], ["series", "'nope'", "undamped"]),
    (["--preset", "nope"], ["preset", "'nope'", "piglet"]),
    (["--l-mtc", "0.04"], ["l_MTC", "0.04", "slack", "0.045"]),
    (["--l-mtc", "-1"], ["l_MTC", "-1"]),
])
def test_simulate_bad_input(capsys, extra, words):
    args = ["simulate", "--l-mtc", "0.06", "--dt", "0.01"] + extra
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("musclebench: error:")
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)


def test_simulate_bad_input_subprocess_no_traceback():
    for args in (["--l-mtc", "0.06", "--set", "activation.m=abc"], ["--l-mtc", "0.03"]):
        proc = run_cli(["simulate", *args])
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and "musclebench: error:" in proc.stderr
        assert proc.stdout == ""


def test_simulate_missing_length_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["simulate"])
    assert info.value.code == 2
    assert "--l-mtc" in capsys.readouterr().err


def test_second_simulate_call_is_fast(tmp_path):
    """numba caches the compiled kernel on disk: a repeated call loads it instead of compiling
    (which takes > 10 s). Checked with numba's cache log, plus a loose wall-time bound because
    CI machines vary (about 1-2 s is typical)."""
    args = ["simulate", "--l-mtc", "0.0615", "--dt", "0.001"]
    first = run_cli(args + ["-o", str(tmp_path / "a.csv")])
    assert first.returncode == 0, first.stderr
    t0 = time.perf_counter()
    second = run_cli(args + ["-o", str(tmp_path / "b.csv")], env_extra={"NUMBA_DEBUG_CACHE": "1"})
    wall = time.perf_counter() - t0
    assert second.returncode == 0, second.stderr
    log = second.stdout + second.stderr
    assert "data loaded from" in log and "simulate" in log
    assert "data saved to" not in log, "a kernel was recompiled"
    assert "compiling" not in second.stderr
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    assert wall < 20.0, f"second musclebench simulate took {wall:.2f} s"


# -- the example third-party plugin package ---------------------------------------------------
@pytest.fixture(scope="module")
def example_target(tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("plugin-target")
    # build from a copy so that pip's build/ and *.egg-info never land in the source tree
    source = tmp_path_factory.mktemp("plugin-source") / EXAMPLE.name
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info",
                                                                    "__pycache__"))
    base = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-input",
            "--disable-pip-version-check", "--target", str(target), str(source)]
    proc = subprocess.run(base[:5] + ["--no-build-isolation"] + base[5:], capture_output=True,
                          text=True, timeout=300)
    if proc.returncode != 0:  # no 'wheel' in the environment: let pip build in isolation
        proc = subprocess.run(base, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        pytest.skip(f"cannot pip-install the example package: {proc.stderr[-500:]}")
    return target


@pytest.mark.slow
def test_example_plugin_found_listed_and_simulates(example_target):
    env = {"PYTHONPATH": str(example_target)}
    proc = run_cli(["plugins", "--format", "json"], env_extra=env)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["problems"] == []
    subs = {(s["role"], s["name"]): s for s in data["submodels"]}
    asym = subs[("activation", "asymmetric")]
    assert asym["package"] == "musclebench-asymmetric-activation"
    assert asym["version"] == "0.1.0" and asym["plugin"] == "asymmetric"
    assert asym["laws"] == ["initial_state", "derivative", "activity"]
    assert {p["name"] for p in asym["parameters"]} == {"q0", "tau_act", "tau_deact"}
    assert sum(s["package"] == "musclebench" for s in subs.values()) == 7

    proc = run_cli(["simulate", "--activation", "asymmetric", "--l-mtc", "0.0615",
                    "--dt", "0.005",
                    "--set", "activation.tau_deact=0.08"], env_extra=env)
    assert proc.returncode == 0, proc.stderr
    cols = parse_csv(proc.stdout)
    t, f = cols["time"], cols["F_MTC"]
    rest = f[t < 0.1]
    assert np.ptp(rest) < 1e-9
    on = (t >= 0.1) & (t <= 1.1)
    assert np.all(np.diff(f[on]) > -1e-9)          # rises after t_on
    assert f[t == 1.1][0] > 10 * rest[0]
    after = t >= 1.1
    assert f[after][-1] < 0.2 * f[t == 1.1][0]     # falls after t_off
    assert cols["q"][t == 1.1][0] > 0.99 and cols["q"][-1] < 0.01
    np.testing.assert_allclose(cols["F_SEE"] + cols["F_SDE"] - cols["F_CE"] - cols["F_PEE"],
                               0.0, atol=1e-8)

    # the same laws uncompiled give the same ICE (the example's kernel is compiled)
    proc = run_cli(["simulate", "--activation", "asymmetric", "--l-mtc", "0.0615",
                    "--dt", "0.005", "--backend", "python",
                    "--set", "activation.tau_deact=0.08"], env_extra=env)
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_allclose(parse_csv(proc.stdout)["F_MTC"], f, rtol=0, atol=1e-9)
