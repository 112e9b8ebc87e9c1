"""One command-line vocabulary: ``--set NAME=VALUE`` for values, ``--fit``/``--fix NAMES`` for
what is free or held, every list option as repeated flags or comma lists (one parser action),
``--version`` and ``--quiet``."""
from __future__ import annotations

import csv

import pytest

import musclebench as mb
from musclebench.cli import _common, build_parser, main
from musclebench.cli._fit_options import fit_kwargs, held_values

from conftest import ROOT, run_cli

PIGLET = str(ROOT / "datasets" / "piglet")
HATZE = ["--activation", "hatze", "--eccentric", "haeufle2014", "--series", "haeufle2014"]
TRUTH = "zajac/haeufle2014/haeufle2014"
ZAJAC = ["--activation", "zajac", "--eccentric", "haeufle2014", "--series", "haeufle2014"]
#: the cheapest fit: one start, no adaptive starts, nominal switching times, two parameters
TINY = ["--starts", "1", "--max-starts", "1", "--switching", "fixed", "--max-nfev", "15",
        "--jobs", "1", "--fit", "activation.tau,activation.beta"]


def parse(argv):
    return build_parser().parse_args(argv)


def fields(ns, *names):
    return {n: getattr(ns, n) for n in names}


# -- the same parsed result from every spelling ------------------------------------------------
FIT_COMMANDS = {
    "compare": ["compare", PIGLET],
    "profile": ["profile", PIGLET, "--combination", "hatze/haeufle2014/haeufle2014"],
    "recover": ["recover", PIGLET],
}

SPELLINGS = {  # option: (repeated flags, comma list, several values after one flag)
    "fit": (["--fit", "activation.m", "--fit", "ce.A_rel0"], ["--fit", "activation.m,ce.A_rel0"],
            ["--fit", "activation.m", "ce.A_rel0"]),
    "set": (["--set", "activation.m=12", "--set", "ce.A_rel0=0.2"],
            ["--set", "activation.m=12,ce.A_rel0=0.2"], ["--set", "activation.m=12", "ce.A_rel0=0.2"]),
    "fix": (["--fix", "activation.m", "--fix", "ce.A_rel0=0.2"],
            ["--fix", "activation.m,ce.A_rel0=0.2"], ["--fix", "activation.m", "ce.A_rel0=0.2"]),
    "bounds": (["--bounds", "ce.A_rel0=0.05,0.5", "--bounds", "activation.m=5,20"],
               ["--bounds", "ce.A_rel0=0.05,0.5,activation.m=5,20"],
               ["--bounds", "ce.A_rel0=0.05,0.5", "activation.m=5,20"]),
}


@pytest.mark.parametrize("command", sorted(FIT_COMMANDS))
@pytest.mark.parametrize("option", sorted(SPELLINGS))
def test_fit_command_list_spellings_parse_the_same(command, option):
    results = [getattr(parse(FIT_COMMANDS[command] + argv), option) for argv in SPELLINGS[option]]
    assert results[0] == results[1] == results[2]
    assert len(results[0]) == 2


@pytest.mark.parametrize("command", ["compare", "recover"])
def test_role_options_repeat_or_comma(command):
    a = parse(FIT_COMMANDS[command] + ["--activation", "hatze", "--activation", "zajac",
                                       "--series", "haeufle2014,undamped"])
    b = parse(FIT_COMMANDS[command] + ["--activation", "hatze,zajac", "--series", "haeufle2014",
                                       "--series", "undamped"])
    assert fields(a, "activation", "series") == fields(b, "activation", "series") == {
        "activation": ["hatze", "zajac"], "series": ["haeufle2014", "undamped"]}


def test_command_specific_lists_repeat_or_comma():
    gens = ["hatze/haeufle2014/haeufle2014", "zajac/haeufle2014/haeufle2014"]
    assert parse(["recover", PIGLET, "--generator", gens[0], "--generator", gens[1]]).generator \
        == parse(["recover", PIGLET, "--generator", ",".join(gens)]).generator == gens
    prof = FIT_COMMANDS["profile"]
    assert parse(prof + ["--parameter", "activation.m", "--parameter", "ce.A_rel0"]).parameter \
        == parse(prof + ["--parameter", "activation.m,ce.A_rel0"]).parameter


@pytest.mark.parametrize("command", ["sensitivity", "velocities"])
def test_analysis_lists_repeat_or_comma(command):
    a = parse([command, "--activation", "hatze", "--activation", "zajac", "--set",
               "activation.q0=0.01", "--set", "ce.A_rel0=0.2", "--l-mtc", "0.0560",
               "--l-mtc", "0.0615"])
    b = parse([command, "--activation", "hatze,zajac", "--set", "activation.q0=0.01,ce.A_rel0=0.2",
               "--l-mtc", "0.0560,0.0615"])
    names = ("activation", "set", "l_mtc")
    assert fields(a, *names) == fields(b, *names)
    assert a.activation == ["hatze", "zajac"] and a.l_mtc == ["0.0560", "0.0615"]


def test_sensitivity_parameters_and_design_lists():
    assert parse(["sensitivity", "--parameters", "activation.m", "--parameters", "ce.A_rel0"]) \
        .parameters == parse(["sensitivity", "--parameters", "activation.m,ce.A_rel0"]).parameters
    d1 = parse(["design", "--nuisance", "ce.A_rel0", "--nuisance", "ce.B_rel0", "--durations",
                "0.1", "--durations", "0.2"])
    d2 = parse(["design", "--nuisance", "ce.A_rel0,ce.B_rel0", "--durations", "0.1,0.2"])
    assert fields(d1, "nuisance", "durations") == fields(d2, "nuisance", "durations")
    assert d1.durations == ["0.1", "0.2"]  # given: replaces the default, not appended to it
    assert parse(["design"]).durations == ["0.05", "0.1", "0.2", "0.4", "1.0"]


def test_simulate_set_repeat_or_comma():
    a = parse(["simulate", "--l-mtc", "0.06", "--set", "activation.m=12", "--set", "ce.A_rel0=0.2"])
    b = parse(["simulate", "--l-mtc", "0.06", "--set", "activation.m=12,ce.A_rel0=0.2"])
    assert a.set == b.set == ["activation.m=12", "ce.A_rel0=0.2"]


def test_empty_list_value_is_refused(capsys):
    assert main(["compare", PIGLET, "--fit", ","]) == 2
    assert "--fit ',': names nothing" in capsys.readouterr().err


# -- --set and --fix in the fit commands --------------------------------------------------------
@pytest.mark.parametrize("command", sorted(FIT_COMMANDS))
def test_set_and_fix_value_hold_the_same(command):
    base = FIT_COMMANDS[command] + (HATZE if command != "profile" else [])
    by_set = held_values(parse(base + ["--set", "activation.m=12", "--set", "ce.A_rel0=0.2"]))
    by_fix = held_values(parse(base + ["--fix", "activation.m=12,ce.A_rel0=0.2"]))
    assert by_set == by_fix == {"activation.m": 12.0, "ce.A_rel0": 0.2}


def test_bare_fix_holds_at_the_preset_or_dataset_value():
    ds = mb.load_dataset(PIGLET)
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    fixed = {k: v for k, v in ds.fixed_parameters.items() if k in comb.specs()}
    preset = comb.parameters(ds.preset, fixed).flat()
    args = parse(["compare", PIGLET, *HATZE, "--fix", "activation.m,ce.A_rel0",
                  "--set", "eccentric.S_e=2"])
    got = fit_kwargs(args, ds, [comb])["fix"]
    assert got == {"activation.m": preset["activation.m"], "ce.A_rel0": preset["ce.A_rel0"],
                   "eccentric.S_e": 2.0}
    # a value given with --set wins over the preset for a name also given bare
    args = parse(["compare", PIGLET, *HATZE, "--fix", "activation.m", "--set", "activation.m=12"])
    assert fit_kwargs(args, ds, [comb])["fix"] == {"activation.m": 12.0}


def test_bare_fix_with_different_preset_values_is_refused(capsys):
    code = main(["compare", PIGLET, "--activation", "hatze,zajac", "--eccentric", "haeufle2014",
                 "--series", "haeufle2014", "--fix", "activation.q0"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "--fix activation.q0" in err and "--set activation.q0=VALUE" in err


def test_conflicting_values_are_refused(capsys):
    assert main(["compare", PIGLET, *HATZE, "--set", "activation.m=12",
                 "--fix", "activation.m=13"]) == 2
    assert "already held at 12" in capsys.readouterr().err


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    """Two synthetic Zajac ICEs at 200 Hz, nominal switching times."""
    from musclebench.data.dataset import write_dataset
    from musclebench.data.literature import fixed_parameters
    from musclebench.data.synthetic import synthetic_dataset

    meta = dict(name="tiny", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    ds = synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0640}, meta, preset="piglet", dt=5e-3,
                           noise_sd=0.05, seed=3, on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))
    path = tmp_path_factory.mktemp("tiny") / "tiny"
    write_dataset(ds, path)
    return path


def test_bare_fix_is_not_fitted_and_stays_at_the_preset(tiny_dataset, tmp_path, capsys):
    # --fit tau,beta with --fix tau was "tau held"; a --fit name that a --fix holds is refused
    # now (it could not take effect), so --fix holds a parameter fitted by default here
    assert main(["--quiet", "compare", str(tiny_dataset), *ZAJAC, *TINY,
                 "--fix", "activation.tau"]) == 2
    assert "--fit activation.tau: activation.tau is also held by --fix" in \
        capsys.readouterr().err
    out = tmp_path / "out"
    no_fit = TINY[:TINY.index("--fit")]
    assert main(["--quiet", "compare", str(tiny_dataset), *ZAJAC, *no_fit,
                 "--fix", "activation.tau", "--output", str(out), "--format", "csv"]) == 0
    capsys.readouterr()
    rows = {r["parameter"]: r for r in csv.DictReader((out / "parameters.csv").open())}
    preset = mb.combination("zajac", "haeufle2014", "haeufle2014").parameters(
        mb.load_dataset(tiny_dataset).preset).flat()
    assert rows["activation.tau"]["fitted"] == "False"
    assert float(rows["activation.tau"]["value"]) == preset["activation.tau"]
    assert rows["activation.beta"]["fitted"] == "True"


# -- --version ----------------------------------------------------------------------------------
def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"musclebench {mb.__version__}"


def test_version_of_the_installed_command():
    proc = run_cli(["--version"])
    assert proc.returncode == 0 and mb.__version__ in proc.stdout


# -- --quiet ------------------------------------------------------------------------------------
PROFILE = ["--combination", TRUTH, "--parameter", "activation.beta", "--points", "1"]


@pytest.mark.parametrize("where", ["none", "global", "command"])
def test_quiet_silences_progress_of_profile(where, tiny_dataset, tmp_path, capsys):
    argv = ["profile", str(tiny_dataset), *PROFILE, *TINY, "--output", str(tmp_path / "p")]
    if where == "global":
        argv = ["--quiet"] + argv
    elif where == "command":
        argv = argv + ["-q"]
    assert main(argv) == 0
    err = capsys.readouterr().err
    if where == "none":
        assert "[1/1] activation.beta" in err and "musclebench: wrote" in err
    else:
        assert err == "", err
    assert not _common.is_quiet()  # reset after the command


def test_quiet_compare(tiny_dataset, capsys):
    """compare's progress and information go through the one --quiet switch."""
    argv = ["compare", str(tiny_dataset), *ZAJAC, *TINY, "--format", "csv"]
    assert main(argv) == 0
    assert "[1/1] zajac/haeufle2014/haeufle2014 ok" in capsys.readouterr().err
    assert main(["--quiet"] + argv) == 0
    out, err = capsys.readouterr()
    assert "[1/1]" not in err and "rank" in out


def test_quiet_keeps_warnings_and_errors(capsys):
    _common.set_quiet(True)
    try:
        _common.info("musclebench: wrote somewhere")
    finally:
        _common.set_quiet(False)
    assert capsys.readouterr().err == ""
    assert main(["--quiet", "compare", PIGLET, "--starts", "0"]) == 2
    assert "musclebench: error: --starts" in capsys.readouterr().err


@pytest.mark.parametrize("option, value", [("--set", "activation.mm=3"), ("--fix", "activation.mm"),
                                           ("--fix", "activation.mm=3")])
def test_misspelt_held_name_names_its_option(option, value, capsys):
    assert main(["compare", PIGLET, *HATZE, option, value]) == 2
    assert f"{option}: no combination has parameter(s) activation.mm" in capsys.readouterr().err
