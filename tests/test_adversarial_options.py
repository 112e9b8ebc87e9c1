"""Adversarial corpus, part 1: every command-line option is validated before any work.

Each case is one way of going wrong: the command must exit 2 with a message that names the
option (and the specific problem), print nothing on stdout, and never show a traceback. The
cases run in-process through ``musclebench.cli.main``; nothing is fitted or simulated, so a
case that started work instead of refusing would be slow and fail its assertions.
"""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from musclebench.cli import main

ROOT = Path(__file__).resolve().parents[1]
PIGLET = str(ROOT / "datasets" / "piglet")
CMP = ["compare", PIGLET, "--activation", "hatze", "--eccentric", "haeufle2014",
       "--series", "haeufle2014"]

CASES = [
    # compare: ranges, finiteness, names
    ("compare-max-nfev-0", CMP + ["--max-nfev", "0"], ["--max-nfev", "at least 1"]),
    ("compare-max-nfev-huge", CMP + ["--max-nfev", "10000000"], ["--max-nfev", "at most"]),
    ("compare-starts-0", CMP + ["--starts", "0"], ["--starts", "at least 1"]),
    ("compare-starts-100000", CMP + ["--starts", "100000"], ["--starts 100000", "at most 1000"]),
    ("compare-jobs-0", CMP + ["--jobs", "0"], ["--jobs", "at least 1"]),
    ("compare-jobs-negative", CMP + ["--jobs", "-3"], ["--jobs", "at least 1"]),
    ("compare-seed-negative", CMP + ["--seed", "-1"], ["--seed", "non-negative"]),
    ("compare-window-negative", CMP + ["--window", "-1", "-1"], ["--window", "-1", "negative"]),
    ("compare-window-zero", CMP + ["--window", "0", "0"], ["--window 0 0", "> 0", "--switching fixed"]),
    ("compare-window-inf", CMP + ["--window", "inf", "inf"], ["--window", "inf", "finite"]),
    ("compare-window-nan", CMP + ["--window", "nan", "0.05"], ["--window", "nan", "finite"]),
    ("compare-window-huge", CMP + ["--window", "0.05", "50"], ["--window (AFTER)", "<= 1"]),
    ("compare-fit-misspelt", CMP + ["--fit", "activation.mm"], ["--fit", "activation.mm"]),
    ("compare-fit-unqualified", CMP + ["--fit", "S_e"], ["--fit", "S_e", "qualified"]),
    ("compare-fit-bad-switch", CMP + ["--fit", "switch.h999.t_on"], ["--fit", "switch.h999.t_on"]),
    ("compare-fit-switch-when-shared", CMP + ["--switching", "shared", "--fit",
                                              "switch.h100.t_on"], ["--fit", "switch.h100.t_on"]),
    ("compare-fix-misspelt", CMP + ["--fix", "activation.mm=3"], ["--fix", "activation.mm"]),
    ("compare-fix-nan", CMP + ["--fix", "activation.m=nan"], ["activation.m", "finite"]),
    ("compare-fix-underflow", CMP + ["--fix", "activation.m=1e-400"], ["--fix", "1e-400", "underflows"]),
    ("compare-fix-out-of-bounds", CMP + ["--fix", "activation.m=1e9"], ["activation.m", "bound"]),
    ("compare-fix-no-name", CMP + ["--fix", "=3"], ["--fix", "NAME=VALUE"]),
    ("compare-fix-bare-misspelt", CMP + ["--fix", "activation.mm"], ["--fix", "activation.mm"]),
    ("compare-unknown-activation", ["compare", PIGLET, "--activation", "hatz"], ["'hatz'", "hatze"]),
    ("compare-resume-without-output", CMP + ["--resume"], ["--resume", "--output"]),
    ("compare-scheduler-garbage", CMP + ["--scheduler", "not an address"], ["--scheduler", "tcp://HOST:PORT"]),
    ("compare-scheduler-port-0", CMP + ["--scheduler", "tcp://127.0.0.1:0"], ["--scheduler", "port"]),
    ("compare-scheduler-port-huge", CMP + ["--scheduler", "tcp://localhost:99999"], ["--scheduler", "port"]),
    ("compare-scheduler-timeout-0", CMP + ["--scheduler-timeout", "0"], ["--scheduler-timeout", "positive"]),
    ("compare-fit-timeout-negative", CMP + ["--fit-timeout", "-5"], ["--fit-timeout", "negative"]),
    ("compare-fit-timeout-nan", CMP + ["--fit-timeout", "nan"], ["--fit-timeout", "finite"]),
    ("compare-output-is-dataset", CMP + ["--output", PIGLET], ["--output", "dataset directory"]),
    ("compare-missing-dataset", ["compare", "/nonexistent/ds"], ["no such directory"]),
    # simulate
    ("simulate-dt-1e-9", ["simulate", "--l-mtc", "0.06", "--dt", "1e-9"], ["--dt", "1,500,000,001 samples", "GiB", "limit"]),
    ("simulate-dt-nan", ["simulate", "--l-mtc", "0.06", "--dt", "nan"], ["--dt", "finite"]),
    ("simulate-t-end-inf", ["simulate", "--l-mtc", "0.06", "--t-end", "inf"], ["--t-end", "finite"]),
    ("simulate-t-end-huge", ["simulate", "--l-mtc", "0.06", "--t-end", "1e5", "--dt", "1"], ["--t-end", "1000"]),
    ("simulate-l-mtc-nan", ["simulate", "--l-mtc", "nan"], ["--l-mtc", "finite"]),
    ("simulate-l-mtc-0.5", ["simulate", "--l-mtc", "0.5"], ["--l-mtc", "0.5 m", "l_opt", "metres"]),
    ("simulate-l-mtc-mm", ["simulate", "--l-mtc", "61.5"], ["--l-mtc", "61.5 m", "metres"]),
    ("simulate-set-underflow", ["simulate", "--l-mtc", "0.06", "--set", "activation.m=1e-400"], ["--set", "1e-400", "underflows", "0.0"]),
    ("simulate-set-subnormal", ["simulate", "--l-mtc", "0.06", "--set", "activation.c=1e-310"], ["--set", "1e-310", "precision"]),
    # sensitivity
    ("sensitivity-threshold-5", ["sensitivity", "--threshold", "5"], ["--threshold", "5", "< 1"]),
    ("sensitivity-threshold-negative", ["sensitivity", "--threshold", "-0.1"], ["--threshold", "negative"]),
    ("sensitivity-rel-step-0", ["sensitivity", "--rel-step", "0"], ["--rel-step", "positive"]),
    ("sensitivity-rel-step-nan", ["sensitivity", "--rel-step", "nan"], ["--rel-step", "finite"]),
    ("sensitivity-dt-negative", ["sensitivity", "--dt", "-1"], ["--dt", "positive"]),
    ("sensitivity-l-mtc-0.5", ["sensitivity", "--l-mtc", "0.5"], ["--l-mtc", "0.5 m"]),
    ("sensitivity-output-file", ["sensitivity", "--output", __file__], ["--output", "not a directory"]),
    # emd
    ("emd-replicates-negative", ["emd", PIGLET, "--replicates", "-1"], ["--replicates", "at least 1"]),
    ("emd-replicates-huge", ["emd", PIGLET, "--replicates", "10000000"], ["--replicates", "at most"]),
    ("emd-bootstrap-negative", ["emd", PIGLET, "--bootstrap", "-2"], ["--bootstrap", "at least 0"]),
    ("emd-fit-result-missing", ["emd", PIGLET, "--fit-result", "/nonexistent.json"], ["--fit-result", "no such file"]),
    ("emd-missing-dataset", ["emd", "/nonexistent/ds"], ["PATH", "no such file"]),
    ("emd-fit-and-fit-result", ["emd", PIGLET, "--fit", "--fit-result", __file__],
     ["--fit and --fit-result", "give one"]),
    # design
    ("design-noise-nan", ["design", "--noise", "nan"], ["--noise", "finite"]),
    ("design-noise-zero", ["design", "--noise", "0"], ["--noise", "positive"]),
    ("design-verify-negative", ["design", "--verify", "-1"], ["--verify", "at least 0"]),
    ("design-trials-0", ["design", "--trials", "0"], ["--trials", "at least 1"]),
    ("design-dt-inf", ["design", "--dt", "inf"], ["--dt", "finite"]),
    ("design-durations-garbage", ["design", "--durations", "a,b"], ["--durations", "not a number"]),
    ("design-lengths-negative", ["design", "--lengths", "-0.05"], ["--lengths", "positive"]),
    ("design-tails-huge", ["design", "--tails", "5000", "--dt", "0.1"], ["--durations/--tails", "exceeds"]),
    # velocities
    ("velocities-t-end-1e5", ["velocities", "--t-end", "1e5"], ["--t-end", "1,000,000,001 samples", "GiB"]),
    ("velocities-dt-tiny", ["velocities", "--dt", "1e-12"], ["--dt", "samples", "limit"]),
    ("velocities-v-max-negative", ["velocities", "--v-max", "-1"], ["--v-max", "positive"]),
    ("velocities-t-on-nan", ["velocities", "--t-on", "nan"], ["--t-on", "finite"]),
    # name lists that name nothing
    ("sensitivity-parameters-comma", ["sensitivity", "--parameters", ","], ["--parameters", "names nothing"]),
    ("velocities-activation-commas", ["velocities", "--activation", ",,"], ["--activation", "names nothing"]),
    ("velocities-l-mtc-commas", ["velocities", "--l-mtc", ",,"], ["--l-mtc", "names nothing"]),
    ("design-nuisance-comma", ["design", "--nuisance", ","], ["--nuisance", "names nothing"]),
    ("compare-series-commas", ["compare", PIGLET, "--series", ","], ["--series", "names nothing"]),
    # datasets
    ("plot-output-dir", ["datasets", "plot", PIGLET, "--output", str(ROOT)], ["--output", "is a directory"]),
    ("plot-output-bad-suffix", ["datasets", "plot", PIGLET, "-o", "x.jpg"], ["--output", "unsupported format"]),
    ("generate-dest-is-file", ["datasets", "generate-piglet", __file__], ["DEST", "not a directory"]),
    ("generate-seed-negative", ["datasets", "generate-piglet", "/tmp/x-mb", "--seed", "-1"], ["--seed", "non-negative"]),
    ("import-t-end-nan", ["datasets", "import-herzog", "/nonexistent", "/tmp/x-mb", "--t-end", "nan"], ["--t-end", "finite"]),
]


@pytest.mark.parametrize("name, argv, words", CASES, ids=[c[0] for c in CASES])
def test_option_refused_before_work(name, argv, words, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written here
    t0 = time.perf_counter()
    code = main(argv)
    elapsed = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert code == 2, (code, err)
    assert err.startswith("musclebench: error:"), err
    assert "Traceback" not in err
    for w in words:
        assert w in err, (w, err)
    assert out == ""
    assert elapsed < 15, f"{name} took {elapsed:.1f} s: work started before the refusal"
    assert not list(tmp_path.iterdir()), "something was written"


def test_corpus_size():
    assert len(CASES) >= 60


# -- the validation must not refuse what is valid -------------------------------------------------
@pytest.fixture(scope="module")
def small(tmp_path_factory):
    from musclebench.data import load_dataset, write_dataset

    d = tmp_path_factory.mktemp("small") / "ds"
    write_dataset(load_dataset(PIGLET).subset(["h100", "h110"]), d)
    return str(d)


@pytest.mark.parametrize("extra", [
    ["--window", "0", "0", "--switching", "fixed"],
    ["--fit-timeout", "0", "--jobs", "1"],
    ["--fit", "ce.A_rel0", "switch.h100.t_on", "--window", "0.01", "0.02"],
    ["--switching", "shared", "--fit", "ce.A_rel0", "switch.t_on"],
], ids=["window-0-fixed", "no-time-limit", "fit-per-trial-switch", "fit-shared-switch"])
def test_valid_boundaries_are_accepted(extra, small, capsys):
    code = main(["compare", small, "--activation", "hatze", "--eccentric", "haeufle2014",
                 "--series", "haeufle2014", "--starts", "1", "--max-nfev", "3", *extra])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "hatze/haeufle2014/haeufle2014  ok" in out


def test_small_set_values_are_accepted(capsys):
    assert main(["simulate", "--l-mtc", "0.06", "--dt", "0.01", "--set", "activation.c=1e-4",
                 "--set", "activation.m=12"]) == 0
    assert capsys.readouterr().out.startswith("time,F_MTC")


def test_enormous_compare_warns_with_an_estimate_before_fitting(capsys, monkeypatch):
    import musclebench.comparison as comparison

    def no_fit(*a, **k):
        import signal

        signal.raise_signal(signal.SIGINT)  # Ctrl-C where the fitting would begin

    monkeypatch.setattr(comparison, "compare", no_fit)
    code = main(["compare", PIGLET, "--starts", "1000", "--max-nfev", "5000", "--jobs", "2"])
    err = capsys.readouterr().err
    assert code == 130
    assert "warning: up to 480,000,000 ICE simulations" in err and " h on 2 worker(s)" in err


# -- refused before any fit: what every fit would fail on, or accept and ignore ------------------
@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """Small datasets each case needs: from the piglet data, with one thing changed."""
    from musclebench.data import Trial, load_dataset, write_dataset

    root = tmp_path_factory.mktemp("ds")
    pig = load_dataset(PIGLET)
    meta = pig.metadata.to_toml_dict()
    meta.pop("truth")
    small = pig.subset(["h100", "h110"])
    out = {"small": write_dataset(small, root / "small")}
    out["one-trial"] = write_dataset(pig.subset(["h100"]), root / "one-trial")
    a, b = small.trials
    out["one-length"] = write_dataset((meta, [a, Trial("h100b", a.l_mtc, b.time, b.force)]),
                                      root / "one-length")
    out["own-protocol"] = write_dataset(({**meta, "trial_protocols": {"h110": {"t_off": 0.6}}},
                                         small.trials), root / "own-protocol")
    few = {"ce.F_max": 30.0, "series.l_SEE0": 0.045}  # l_opt etc. only the preset's
    out["few-fixed"] = write_dataset(({**meta, "fixed_parameters": few}, small.trials),
                                     root / "few-fixed")
    out["range-not-fitted"] = write_dataset(({**meta, "fixed_parameters": few,
                                              "fit_bounds": {"ce.l_opt": [0.02, 0.03]}},
                                             small.trials), root / "range-not-fitted")
    from musclebench.files import dumps
    from musclebench.fit.optimise import FitResult

    values = {"switch.h085.t_on": 0.105, "switch.h085.t_off": 1.105}
    res = FitResult("hatze/haeufle2014/haeufle2014", ("hatze", "haeufle2014", "haeufle2014"),
                    "ok", values=values, free=list(values), sse=1.0, n_points=100)
    (root / "other-fit.json").write_text(dumps({"fingerprint": "-", "result": res.to_dict()}))
    return {k: str(v.path) if hasattr(v, "path") else v for k, v in out.items()} | {
        "other-fit": str(root / "other-fit.json")}


HZE = ["--activation", "hatze", "--eccentric", "haeufle2014", "--series", "haeufle2014"]
PROF = ["--combination", "hatze/haeufle2014/haeufle2014"]
DATASET_CASES = [
    # ranges that cannot take effect
    ("bounds-dataset-fixed", ["compare", "small", *HZE, "--bounds", "ce.F_max=10,40"],
     ["--bounds ce.F_max=10,40", "held fixed by dataset.toml [fixed_parameters] (= 30)",
      "--fit ce.F_max ce.A_rel0 ce.B_rel0 activation.m", "docs/fitting.md"]),
    ("bounds-switching-time", ["compare", "small", *HZE, "--bounds", "switch.h100.t_on=0.09,0.11"],
     ["--bounds switch.h100.t_on", "--window BEFORE AFTER"]),
    ("bounds-held-by-fix", ["compare", "small", *HZE, "--bounds", "ce.A_rel0=0.1,0.5", "--fix",
                            "ce.A_rel0=0.2"], ["--bounds ce.A_rel0=0.1,0.5", "held by --fix"]),
    ("bounds-not-in-fit", ["compare", "small", *HZE, "--fit", "ce.A_rel0", "--bounds",
                           "activation.m=5,20"], ["activation.m is not among the --fit"]),
    ("bounds-not-fitted-by-default", ["compare", "few-fixed", *HZE, "--bounds",
                                      "ce.l_opt=0.02,0.03"],
     ["--bounds ce.l_opt=0.02,0.03", "no compared combination fits ce.l_opt by default",
      "--fit ce.l_opt ce.A_rel0"]),
    ("dataset-range-not-fitted", ["compare", "range-not-fitted", *HZE],
     ["dataset.toml [fit_bounds] ce.l_opt = [0.02, 0.03]", "fits ce.l_opt by default",
      "remove the range"]),
    ("profile-bounds-dataset-fixed", ["profile", "small", *PROF, "--bounds", "ce.F_max=10,40"],
     ["--bounds ce.F_max=10,40", "held fixed"]),
    # --fit that every fit would fail on or ignore
    ("fit-and-fix", ["compare", "small", *HZE, "--fit", "ce.A_rel0", "--fix", "ce.A_rel0=0.2"],
     ["--fit ce.A_rel0", "also held by --fix", "not both"]),
    ("fit-product-pair", ["compare", "small", *HZE, "--fit", "activation.c", "activation.eta"],
     ["activation.c and activation.eta", "only as a product"]),
    ("shared-with-own-protocol", ["compare", "own-protocol", *HZE, "--switching", "shared"],
     ["--switching shared", "trial 'h110' has a stimulation protocol of its own"]),
    # impossible with the dataset
    ("cv-one-trial", ["compare", "one-trial", *HZE, "--cv"],
     ["--cv", "two MTC lengths", "1 trial(s)"]),
    ("cv-one-length", ["compare", "one-length", *HZE, "--cv"],
     ["--cv", "two MTC lengths", "2 trial(s) at one MTC length (61.5 mm)"]),
    # names checked before the comparison
    ("profile-unknown-parameter", ["profile", "small", *PROF, "--parameter", "activation.mm"],
     ["--parameter: activation.mm not a free model parameter", "free: ce.A_rel0"]),
    ("profile-fixed-parameter", ["profile", "small", *PROF, "--parameter", "ce.F_max"],
     ["--parameter: ce.F_max", "held fixed", "--fit"]),
    ("profile-level-2", ["profile", "small", *PROF, "--level", "2"], ["--level 2", "< 1"]),
    ("recover-unknown-generator", ["recover", "small", *HZE, "--generator",
                                   "zajac/haeufle2014/haeufle2014"],
     ["--generator: zajac/haeufle2014/haeufle2014 not among the compared combinations"]),
    ("recover-generator-not-a-combination", ["recover", "small", *HZE, "--generator", "hatze"],
     ["--generator: hatze", "ACTIVATION/ECCENTRIC/SERIES"]),
    ("sensitivity-set-misspelt", ["sensitivity", "--set", "activation.mm=3"],
     ["--set: no selected combination", "activation.mm"]),
    ("velocities-set-misspelt", ["velocities", "--set", "activation.mm=3"],
     ["--set: no selected combination", "activation.mm"]),
    ("velocities-set-other-model", ["velocities", "--activation", "zajac", "--set",
                                    "activation.m=12"], ["--set", "zajac", "activation.m"]),
    ("design-set-misspelt", ["design", "--set", "activation.mm=1"], ["--set", "activation.mm"]),
    ("velocities-fit-of-other-trials", ["velocities", "--dataset", "small", "--fit-result",
                                        "other-fit"],
     ["--fit-result", "no fitted switching times for trial(s) h100, h110", "h085"]),
]


@pytest.mark.parametrize("name, argv, words", DATASET_CASES, ids=[c[0] for c in DATASET_CASES])
def test_refused_before_any_fit(name, argv, words, datasets, capsys, tmp_path, monkeypatch):
    import musclebench.comparison as comparison

    def no_fit(*a, **k):
        raise AssertionError("the comparison's fits started before the refusal")

    monkeypatch.setattr(comparison, "run_tasks", no_fit)
    monkeypatch.chdir(tmp_path)
    argv = [datasets.get(a, a) for a in argv]
    t0 = time.perf_counter()
    code = main(argv)
    elapsed = time.perf_counter() - t0
    out, err = capsys.readouterr()
    assert code == 2, (code, err)
    assert err.startswith("musclebench: error:") and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert out == "" and not list(tmp_path.iterdir())
    assert elapsed < 15, f"{name} took {elapsed:.1f} s: work started before the refusal"


def test_fitting_a_parameter_the_dataset_holds_fixed(datasets, capsys):
    """The documented way (docs/fitting.md): name it in --fit; then a range for it applies."""
    code = main(["compare", datasets["small"], *HZE, "--fit", "ce.F_max", "ce.A_rel0",
                 "--bounds", "ce.F_max=25,35", "--switching", "fixed", "--starts", "1",
                 "--max-starts", "1", "--max-nfev", "3", "--format", "json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    import json

    fit = json.loads(out)["fits"]["hatze/haeufle2014/haeufle2014"]
    assert fit["free"] == ["ce.F_max", "ce.A_rel0"]
    assert 25 <= fit["values"]["ce.F_max"] <= 35


def test_failed_bootstrap_keeps_the_ranking(datasets, capsys, tmp_path, monkeypatch):
    """A bootstrap that cannot run after the comparison (here: the generating fit's curves
    cannot be simulated) keeps, prints and writes the ranking, reports the failure, and
    decides no role."""
    import json

    import musclebench.bootstrap as bootstrap
    from musclebench.errors import SimulationError

    def fail(*a, **k):
        raise SimulationError("no equilibrium at t = 0 s (injected)")

    monkeypatch.setattr(bootstrap, "fitted_curves", fail)
    out_dir = tmp_path / "out"
    code = main(["compare", datasets["small"], "--activation", "hatze,zajac", "--eccentric",
                 "haeufle2014", "--series", "haeufle2014", "--starts", "1", "--max-starts",
                 "1", "--max-nfev", "3", "--bootstrap", "3", "--output", str(out_dir)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "hatze/haeufle2014/haeufle2014  ok" in out
    assert "failed: bootstrap: no equilibrium at t = 0 s (injected)" in out
    assert "warning: the bootstrap failed" in err and "ranking is kept" in err
    doc = json.loads((out_dir / "ranking.json").read_text())
    assert [r["combination"] for r in doc["ranking"]] and doc["bootstrap"]["failures"] == [
        "bootstrap: no equilibrium at t = 0 s (injected)"]
    assert not any(r["decided"] for r in doc["verdict"]["roles"].values())
    assert "Not run: bootstrap: no equilibrium" in (out_dir / "report.md").read_text()
