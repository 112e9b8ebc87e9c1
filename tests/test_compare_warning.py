"""The CLI warns when few starts of a leading fit agree (a multimodal objective)."""
from musclebench.cli.compare import _warn_unconverged
from musclebench.comparison import CompareSettings, Ranking
from musclebench.fit.optimise import FitResult


def _result(name, sse, n_best, n_starts):
    return FitResult(name, tuple(name.split("/")), "ok", sse=sse, n_points=100, k=3,
                     n_starts=n_starts, n_best=n_best, start_sse=[sse] * n_starts)


def _ranking(*results):
    return Ranking("d", "0" * 64, CompareSettings(), {r.combination: r for r in results})


def test_warns_for_a_leading_fit_with_few_agreeing_starts(capsys):
    _warn_unconverged(_ranking(_result("a/b/c", 1.0, 1, 4), _result("d/e/f", 2.0, 4, 4)))
    err = capsys.readouterr().err
    assert "warning" in err and "a/b/c" in err and "d/e/f" not in err


def test_silent_when_starts_agree(capsys):
    _warn_unconverged(_ranking(_result("a/b/c", 1.0, 3, 4), _result("d/e/f", 2.0, 4, 4)))
    assert capsys.readouterr().err == ""
