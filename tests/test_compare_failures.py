"""Failures stay in the ranking with their reason; the rest of the ranking is complete.

- a broken third-party eccentric branch whose force law raises RuntimeError("boom");
- an ill-posed combination: the undamped series element with the ill-posed parameter set of
  tests/test_simulate.py (no PEE, steep descending limb) at the longest piglet length, where no
  finite CE velocity balances the forces (MODEL.md §5). Only A_rel0 and B_rel0 are fitted and the
  switching times are fixed, so no start can move out of the ill-posed region (the initial static
  equilibrium does not depend on A_rel0 or B_rel0).
"""
from __future__ import annotations

import json
import math

import pytest

import musclebench as mb
from musclebench import EccentricBranch, hookimpl
from musclebench.comparison import compare
from musclebench.errors import FitError, PluginError
from musclebench.registry import build_registry
from musclebench_plugins.eccentric.haeufle2014 import EccentricParameters

ILL_POSED_SET = {"ce.F_PEE": 0.0, "ce.dW_des": 0.1}


class Boom(EccentricBranch):
    name = "boom"
    Parameters = EccentricParameters
    fitted_by_default = ("S_e", "F_e")
    description = "test plugin whose force law raises"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        raise RuntimeError("boom")


class BoomPlugin:
    __name__ = "boom-plugin"

    @hookimpl
    def register_submodels(self, register):
        register(Boom())


@pytest.fixture(scope="module")
def registry():
    reg = build_registry(extra_plugins=[BoomPlugin()])
    assert not reg.problems and "boom" in reg.names("eccentric")
    return reg


@pytest.fixture(scope="module")
def ranking(registry):
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100", "h110"])
    return compare(ds, activation=["hatze"], eccentric=["haeufle2014", "boom"],
                   series=["haeufle2014", "constant-damping", "undamped"], registry=registry,
                   fix=ILL_POSED_SET, fit=["ce.A_rel0", "ce.B_rel0"], switching="fixed",
                   starts=2, max_nfev=8, jobs=1)


def test_broken_plugin_fails_with_the_exception(ranking):
    rows = {r["combination"]: r for r in ranking.rows}
    for series in ("haeufle2014", "constant-damping", "undamped"):
        row = rows[f"hatze/boom/{series}"]
        assert row["status"] == "failed"
        assert "RuntimeError" in row["message"] and "boom" in row["message"], row["message"]
        assert row["rank"] is None and row["akaike_weight"] == 0.0


def test_ill_posed_combination_fails_with_reason(ranking):
    row = {r["combination"]: r for r in ranking.rows}["hatze/haeufle2014/undamped"]
    assert row["status"] == "failed"
    msg = row["message"]
    assert "ill-posed" in msg or "no finite CE velocity" in msg, msg
    res = ranking.results["hatze/haeufle2014/undamped"]
    # ill-posed at every start point: the 2 starts and all 2 x 10 replacements are rejected
    assert res.n_starts == 0 and res.start_sse == [] and res.n_rejected == 22
    assert "likewise at every one of the 22 start points" in msg, msg


def test_rest_of_ranking_is_complete(ranking):
    rows = ranking.rows
    assert len(rows) == 6
    ok = [r for r in rows if r["status"] == "ok"]
    assert [r["combination"] for r in ok] == [r["combination"] for r in rows[:2]]
    assert {r["combination"] for r in ok} == {"hatze/haeufle2014/haeufle2014",
                                             "hatze/haeufle2014/constant-damping"}
    assert [r["rank"] for r in rows] == [1, 2, None, None, None, None]
    for r in ok:
        assert math.isfinite(r["aic"]) and r["message"] == ""
    assert sum(r["akaike_weight"] for r in ok) == pytest.approx(1.0)
    # the best fit is the one of lowest AIC = N ln(SSE/N) + 2k (docs/fitting.md), recomputed
    # here from each fit's SSE and its two fitted parameters, not read off the sorted rows
    def aic(res):
        return res.n_points * math.log(res.sse / res.n_points) + 2 * len(res.free)

    fits = [ranking.results[r["combination"]] for r in ok]
    assert all(sorted(res.free) == ["ce.A_rel0", "ce.B_rel0"] for res in fits)
    for r, res in zip(ok, fits):
        assert r["aic"] == pytest.approx(aic(res), rel=1e-12, abs=1e-9), r
    assert ranking.best is min(fits, key=aic)
    assert aic(ranking.best) < max(aic(res) for res in fits)  # a real choice: they differ
    # the serialised ranking keeps the failures and their reasons
    blob = json.loads(ranking.to_json())
    assert [r["combination"] for r in blob["ranking"]] == [r["combination"] for r in rows]
    assert "boom" in blob["fits"]["hatze/boom/undamped"]["message"]
    assert "hatze/haeufle2014/undamped" in ranking.to_csv()


def test_setup_errors_are_clear(registry):
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100"])
    with pytest.raises(PluginError, match="no eccentric sub-model named 'nope'"):
        compare(ds, eccentric=["nope"], registry=registry)
    with pytest.raises(FitError, match="no combination has parameter"):
        compare(ds, activation=["zajac"], eccentric=["haeufle2014"], series=["undamped"],
                fit=["activation.m"], starts=1)
    with pytest.raises(FitError, match="at least 1"):
        compare(ds, starts=0)


def test_ranking_json_is_strict_json(ranking):
    def reject(name):
        raise ValueError(f"non-standard JSON constant {name}")

    json.loads(ranking.to_json(), parse_constant=reject)


def test_infeasible_start_points_are_replaced():
    # zajac/exponential/undamped at the piglet preset reaches the eccentric asymptote after
    # switch-off at 52.3 mm (docs/model.md section 5; the independent solve_ivp baseline fails
    # there too, tests/test_oracle_baseline.py); other start points can be simulated.
    from musclebench.fit.optimise import fit_problem, replacement_points, start_points
    from musclebench.fit.problem import FitProblem

    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h085"])
    comb = mb.combination("zajac", "exponential", "undamped")
    problem = FitProblem(ds, comb)
    with pytest.raises(mb.errors.SimulationError) as info:
        problem.residuals(problem.x0)
    assert info.value.infeasible
    res = fit_problem(problem, starts=2, seed=0, max_nfev=6)
    assert res.status == "ok", res.message
    assert res.n_starts == 2 and len(res.start_sse) == 2 and res.n_rejected >= 1
    assert f"{res.n_rejected} start point" in res.message and "integrator steps" in res.message
    # the reported optimum is simulable and its SSE is what the data give
    x = [res.values[n] for n in problem.names]
    r = problem.residuals(x)
    assert float(r @ r) == pytest.approx(res.sse, rel=1e-12)
    # replacements are their own seeded sequence, inside the bounds, none a start point
    a = start_points(problem, 3, 7)
    b = replacement_points(problem, 5, 7)
    assert b.shape == (5, len(problem.names))
    assert (b > problem.lower).all() and (b < problem.upper).all()
    assert not any((row == a).all(axis=1).any() for row in b)
    assert (replacement_points(problem, 5, 7) == b).all()
