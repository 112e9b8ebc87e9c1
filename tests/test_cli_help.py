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


def test_compare_cli_defaults_match_the_library():
    """cli/_fit_options.py restates two defaults to avoid importing lmfit/numba at parse
    time."""
    from musclebench.cli import _fit_options as cli_compare
    from musclebench.fit.optimise import DEFAULT_STARTS
    from musclebench.fit.problem import DEFAULT_WINDOW

    assert cli_compare.DEFAULT_STARTS == DEFAULT_STARTS
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for command in ("compare", "profile"):
        help_text = sub.choices[command].format_help()
        assert f"default {DEFAULT_WINDOW[0]} {DEFAULT_WINDOW[1]}" in " ".join(help_text.split())
