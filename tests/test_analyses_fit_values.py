"""load_fit_values: the layouts musclebench writes, through FitResult.from_dict; others refused."""
import json

import pytest

from musclebench.analyses import load_fit_values
from musclebench.comparison import CompareSettings, Ranking
from musclebench.errors import MusclebenchError, ParameterError
from musclebench.fit.optimise import FitResult
from musclebench.files import dumps

HATZE = "hatze/haeufle2014/haeufle2014"
ZAJAC = "zajac/haeufle2014/haeufle2014"


def fit(name=HATZE, status="ok", values=None, sse=10.0):
    values = {"activation.m": 12.0, "switch.h085.t_on": 0.105} if values is None else values
    return FitResult(name, tuple(name.split("/")), status, values=values, free=list(values),
                     sse=sse, n_points=1000, k=len(values), n_starts=1)


def write(path, doc):
    path.write_text(dumps(doc))
    return path


def test_fits_file_of_compare_output(tmp_path):
    f = write(tmp_path / "fits.json", {"fingerprint": "abc", "dataset_sha256": "0",
                                       "dataset_name": "d", "result": fit().to_dict()})
    fv = load_fit_values(f)
    assert fv.values == {"activation.m": 12.0, "switch.h085.t_on": 0.105}
    assert fv.parameters() == {"activation.m": 12.0}
    assert fv.combination == HATZE and fv.source == str(f)
    assert isinstance(fv.result, FitResult) and fv.result.sse == 10.0


def test_ranking_json_and_its_directory_give_the_best_successful_fit(tmp_path):
    # the failed fit first and the best second, so neither file order nor status is ignored
    results = {"hatze/exponential/haeufle2014": fit("hatze/exponential/haeufle2014",
                                                    status="failed", values={}),
               HATZE: fit(HATZE, values={"activation.m": 11.0}, sse=50.0),
               ZAJAC: fit(ZAJAC, values={"activation.tau": 0.03}, sse=5.0)}
    ranking = Ranking("d", "0", CompareSettings(), results)
    ranking.to_json(tmp_path / "ranking.json")
    best = ranking.best.combination
    assert best == ZAJAC
    for p in (tmp_path, tmp_path / "ranking.json"):
        fv = load_fit_values(p)
        assert fv.combination == best
        assert fv.values == dict(results[best].values)
        assert fv.source == str(tmp_path / "ranking.json")


def test_profile_json_and_a_bare_fit_result(tmp_path):
    prof = write(tmp_path / "profile.json", {"analysis": "profile likelihood",
                                             "combination": HATZE, "fit": fit().to_dict(),
                                             "profiles": {}})
    assert load_fit_values(prof).values["activation.m"] == 12.0
    bare = write(tmp_path / "fit.json", fit(ZAJAC, values={"activation.tau": 0.03}).to_dict())
    fv = load_fit_values(bare)
    assert fv.combination == ZAJAC and fv.values == {"activation.tau": 0.03}


@pytest.mark.parametrize("doc", [
    {"values": {"ce.A_rel0": 0.2}},                              # values without a FitResult
    {"best": {"combination": HATZE, "values": {"ce.A_rel0": 0.2}}},
    {"ranking": [{"combination": HATZE, "values": {"ce.A_rel0": 0.2}}]},  # rows, no "fits"
    {"ce.A_rel0": 0.2},                                          # a flat mapping
    [{"values": {"ce.A_rel0": 0.2}}],
])
def test_unknown_layouts_are_refused_naming_the_file(tmp_path, doc):
    f = write(tmp_path / "odd.json", doc)
    with pytest.raises(MusclebenchError, match="odd.json: not a layout musclebench writes"):
        load_fit_values(f)


def test_a_result_that_is_not_a_fit_result_is_refused(tmp_path):
    f = write(tmp_path / "r.json", {"result": {"combination": HATZE, "values": {"a.b": 1.0}}})
    with pytest.raises(MusclebenchError, match=r"r.json\[\"result\"\]: not a FitResult"):
        load_fit_values(f)
    g = write(tmp_path / "s.json", {"result": dict(fit().to_dict(), colour="red")})
    with pytest.raises(MusclebenchError, match=r"s.json\[\"result\"\]: not a FitResult.*colour"):
        load_fit_values(g)


def test_failed_fits_and_missing_rankings_are_refused(tmp_path):
    f = write(tmp_path / "failed.json", {"result": fit(status="failed").to_dict()})
    with pytest.raises(MusclebenchError, match="failed.json.*failed"):
        load_fit_values(f)
    r = write(tmp_path / "ranking.json", {"ranking": [{"combination": HATZE, "status": "failed"}],
                                          "fits": {HATZE: fit(status="failed").to_dict()}})
    with pytest.raises(MusclebenchError, match="ranking.json: the ranking has no successful"):
        load_fit_values(r)
    (tmp_path / "empty").mkdir()
    with pytest.raises(MusclebenchError, match="empty: a directory without ranking.json"):
        load_fit_values(tmp_path / "empty")


def test_unreadable_and_non_finite(tmp_path):
    c = tmp_path / "c.json"
    c.write_text("{not json")
    with pytest.raises(MusclebenchError, match="c.json: not readable JSON"):
        load_fit_values(c)
    d = write(tmp_path / "d.json", {"result": fit(values={"activation.m": None}).to_dict()})
    with pytest.raises(ParameterError, match="d.json: activation.m = None is not a number"):
        load_fit_values(d)
    e = tmp_path / "e.json"
    e.write_text(json.dumps({"result": fit(values={"activation.m": float("inf")}).to_dict()}))
    with pytest.raises(ParameterError, match="not finite"):
        load_fit_values(e)
