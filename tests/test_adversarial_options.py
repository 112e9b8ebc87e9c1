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
