"""Every command parses and documents itself (guards against broken help strings)."""
import pytest

from musclebench.cli import COMMANDS, build_parser, main


def test_top_level_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("command", COMMANDS)
def test_command_help(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    assert "usage: musclebench " + command in capsys.readouterr().out


def test_every_listed_command_is_registered():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)


def sub_help(parser, command):
    sub = next(a for a in parser._actions if a.dest == "command")
    return sub.choices[command].format_help()


def test_compare_cli_defaults_are_the_librarys():
    """The fit commands' defaults come from musclebench.fit.defaults, like CompareSettings'
    (one home per number): parsing no options gives the library's default settings."""
    from musclebench.cli._fit_options import fit_kwargs
    from musclebench.comparison import CompareSettings

    parser = build_parser()
    default = CompareSettings()
    for command in ("compare", "profile", "recover"):
        argv = [command, "datasets/piglet"] + (["--combination", "hatze/haeufle2014/haeufle2014"]
                                               if command == "profile" else [])
        kw = fit_kwargs(parser.parse_args(argv))
        assert kw["starts"] == default.starts and kw["max_nfev"] == default.max_nfev
        assert kw["window"] == default.window and kw["switching"] == default.switching
        assert kw["weighting"] == default.weighting and kw["extend"] == default.extend
        assert kw["max_starts"] is None  # compare() then uses MAX_STARTS_FACTOR x starts
        help_text = " ".join(sub_help(parser, command).split())
        assert f"default {default.window[0]:g} {default.window[1]:g}" in help_text
        assert f"(default {default.max_nfev})" in help_text
