"""A comparison on the measured piglet ICEs of Günther et al. (2007), imported from ../shared.

The digitised curves carry no licence, so they are never copied into the project: the test
imports them into a temporary directory (skipped if ../shared is absent). Reduced setting: all 12
built-in combinations with one start (about 10-20 s of CPU; 575 points). The full default
comparison is in docs/fitting.md.
"""
from __future__ import annotations

import math
from pathlib import Path

import pytest

import musclebench as mb
from musclebench.comparison import compare

from conftest import run_cli

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
SOURCE = SHARED / "research-data" / "guenther2007-piglet" / "isometric"


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    if not SOURCE.is_dir():
        pytest.skip(f"measured piglet curves not available at {SOURCE}")
    dest = tmp_path_factory.mktemp("measured") / "guenther2007"
    proc = run_cli(["datasets", "import-digitized", str(SOURCE), str(dest)], timeout=120)
    assert proc.returncode == 0, proc.stderr
    return mb.load_dataset(dest)


def test_measured_comparison(measured):
    assert not measured.synthetic and len(measured.trials) == 8
    ranking = compare(measured, starts=1, jobs=2)
    assert len(ranking.rows) == 12
    # no built-in combination fails on the measured curves (start points that cannot be
    # simulated are replaced, and the row says so)
    for row in ranking.rows:
        assert row["status"] == "ok", row
        assert math.isfinite(row["aic"]), row
        res = ranking.results[row["combination"]]
        assert 1 <= res.n_starts <= 4  # adaptive further starts near the lead
        if res.n_rejected:
            assert row["message"].startswith(f"{res.n_rejected} start point"), row
        else:
            assert row["message"] == "", row
    fits = list(ranking.results.values())
    assert min(math.sqrt(res.sse / res.n_points) for res in fits) < 1.5
    # the best is the fit of lowest AIC = N ln(SSE/N) + 2k (docs/fitting.md), recomputed here
    # from every fit's SSE and number of fitted values (switching times included), not read off
    # the sorted rows
    def aic(res):
        return res.n_points * math.log(res.sse / res.n_points) + 2 * res.k

    assert all(res.k >= len(res.free) > 0 for res in fits)
    assert ranking.best is min(fits, key=aic)
    # and its SSE is what its parameters give on the data: simulated again
    from musclebench.fit.problem import FitProblem

    best = ranking.best
    problem = FitProblem(measured, mb.combination(*best.key))
    assert sorted(problem.names) == sorted(best.free)
    r = problem.residuals([best.values[n] for n in problem.names])
    assert float(r @ r) == pytest.approx(best.sse, rel=1e-9)
