"""Information criteria against hand-computed values, and the ranking order (failed last)."""
from __future__ import annotations

import math

import pytest

from musclebench.comparison import Ranking, rank_rows
from musclebench.fit import criteria
from musclebench.fit.optimise import FitResult


def test_aic_aicc_bic_by_hand():
    # SSE = 2.5 N^2, N = 100 points, k = 4: N ln(SSE/N) = 100 ln(0.025) = -368.887945...
    nll = 100 * math.log(0.025)
    assert nll == pytest.approx(-368.88794541139363, rel=1e-14)
    assert criteria.aic(2.5, 100, 4) == pytest.approx(-360.88794541139363, rel=1e-14)
    # AICc = AIC + 2*4*5/(100-4-1) = AIC + 40/95
    assert criteria.aicc(2.5, 100, 4) == pytest.approx(-360.88794541139363 + 40 / 95, rel=1e-14)
    # BIC = N ln(SSE/N) + k ln N = -368.8879... + 4 * 4.605170186 = -350.467264667...
    assert criteria.bic(2.5, 100, 4) == pytest.approx(-350.46726466744127, rel=1e-13)
    # too few points for AICc: infinite, not an exception
    assert criteria.aicc(1.0, 5, 4) == math.inf


def test_akaike_weights_by_hand():
    # ΔAIC = 0, 2, 4: weights ∝ 1, e^-1, e^-2
    w = criteria.akaike_weights([10.0, 12.0, 14.0])
    z = 1 + math.exp(-1) + math.exp(-2)
    assert w == pytest.approx([1 / z, math.exp(-1) / z, math.exp(-2) / z], rel=1e-14)
    assert sum(w) == pytest.approx(1.0, rel=1e-15)
    # non-finite criteria get weight 0; all non-finite: all 0
    assert criteria.akaike_weights([5.0, math.inf, 5.0]) == [0.5, 0.0, 0.5]
    assert criteria.akaike_weights([math.nan]) == [0.0]
    # large differences underflow to 0 without error
    assert criteria.akaike_weights([0.0, 5000.0]) == [1.0, 0.0]


def _res(name, status="ok", sse=1.0, k=3, n=50, message=""):
    return FitResult(name, tuple(name.split("/")), status, message=message, sse=sse, k=k,
                     n_points=n, n_starts=2, n_best=1 if status == "ok" else 0)


def test_rank_rows_order_and_columns():
    results = [
        _res("z/e/s", "failed", message="boom"),
        _res("b/e/s", sse=2.0, k=3),
        _res("a/e/s", "failed", message="ill-posed"),
        _res("c/e/s", sse=1.0, k=5),
        _res("d/e/s", sse=2.0, k=3),  # same AIC as b/e/s: ties broken by name
    ]
    rows = rank_rows(results)
    assert [r["combination"] for r in rows] == ["c/e/s", "b/e/s", "d/e/s", "a/e/s", "z/e/s"]
    assert [r["rank"] for r in rows] == [1, 2, 3, None, None]
    aic_c = 50 * math.log(1.0 / 50) + 10
    aic_b = 50 * math.log(2.0 / 50) + 6
    assert rows[0]["aic"] == pytest.approx(aic_c, rel=1e-14)
    assert rows[1]["delta_aic"] == pytest.approx(aic_b - aic_c, rel=1e-12)
    assert rows[0]["delta_aic"] == 0.0
    w = criteria.akaike_weights([aic_c, aic_b, aic_b])
    assert [r["akaike_weight"] for r in rows[:3]] == pytest.approx(w, rel=1e-14)
    assert rows[0]["rmse_N"] == pytest.approx(math.sqrt(1.0 / 50), rel=1e-14)
    assert rows[0]["bic"] == pytest.approx(50 * math.log(1 / 50) + 5 * math.log(50), rel=1e-14)
    for r in rows[3:]:
        assert r["status"] == "failed" and r["akaike_weight"] == 0.0
        assert r["aic"] is None and r["sse"] is None and r["message"]
    assert rows[3]["message"] == "ill-posed"
    assert rows[0]["starts_at_best"] == "1/2"


def test_ranking_best_skips_failed_and_all_failed_has_no_best():
    from musclebench.comparison import CompareSettings

    ok = Ranking("d", "h", CompareSettings(), {"a/e/s": _res("a/e/s", "failed", message="x"),
                                              "b/e/s": _res("b/e/s")})
    assert ok.best.combination == "b/e/s"
    none = Ranking("d", "h", CompareSettings(), {"a/e/s": _res("a/e/s", "failed", message="x")})
    assert none.best is None and none.best_parameters == {}
    assert none.rows[0]["rank"] is None


def test_fitresult_json_round_trip_is_exact():
    r = _res("a/e/s", sse=0.1 + 0.2)
    r.values = {"ce.A_rel0": 0.1 / 3}
    r.correlated = [("a", "b", 0.97)]
    back = FitResult.from_dict(r.to_dict())
    assert back == r
