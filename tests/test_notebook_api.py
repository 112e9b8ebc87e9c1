"""The notebook path: a ranking as a DataFrame, as HTML, as CSV with the role columns, and a
progress bar from ``compare(progress=True)``."""
import csv
import io
import sys

import pytest

import musclebench as mb
from musclebench.comparison import ROW_COLUMNS
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.errors import MusclebenchError

TRUTH = "zajac/haeufle2014/haeufle2014"
SETTINGS = dict(starts=1, max_starts=1, switching="fixed", fit=["activation.tau"])


@pytest.fixture(scope="module")
def ranking():
    meta = dict(name="note<book>", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    ds = synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0664}, meta, preset="piglet", dt=5e-3,
                           values={"activation.tau": 0.03}, seed=4,
                           on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))
    return mb.compare(ds, activation=["zajac"], eccentric=["haeufle2014", "exponential"],
                      series=["haeufle2014"], **SETTINGS)


def test_to_dataframe_holds_every_row_and_column(ranking):
    df = ranking.to_dataframe()
    assert list(df.columns) == list(ROW_COLUMNS)
    assert len(df) == 2 == len(ranking.rows)
    assert list(df["combination"]) == [r["combination"] for r in ranking.rows]
    assert df["sse"].tolist() == pytest.approx([r["sse"] for r in ranking.rows])
    assert df.loc[0, "combination"] == TRUTH and df.loc[0, "eccentric"] == "haeufle2014"
    assert df["sse"].is_monotonic_increasing  # ranked best first, and the truth fits best
    params = ranking.parameters_dataframe()
    tau = params[(params.combination == TRUTH) & (params.parameter == "activation.tau")]
    assert tau["value"].item() == pytest.approx(0.03, rel=0.02) and bool(tau["fitted"].item())


def test_to_dataframe_without_pandas_names_the_extra(ranking, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(MusclebenchError, match=r"musclebench\[notebook\]"):
        ranking.to_dataframe()


def test_csv_rows_carry_the_role_columns(ranking):
    rows = list(csv.DictReader(io.StringIO(ranking.to_csv())))
    for row in rows:
        assert "/".join((row["activation"], row["eccentric"], row["series"])) == \
            row["combination"]


def test_html_shows_verdict_and_rows_escaped(ranking):
    text = ranking._repr_html_()
    assert "note&lt;book&gt;" in text and "note<book>" not in text
    assert text.count("<tr>") == 1 + len(ranking.rows)
    assert ranking.verdict().sentences()[0].split(":")[0] in text
    fit = ranking.best._repr_html_()
    assert "activation.tau" in fit and TRUTH in fit and "starts converged" in fit


def test_progress_true_is_a_bar_or_one_line_per_fit(monkeypatch, capsys):
    from musclebench import progress as progress_module

    meta = dict(name="p", description="t", citation="n", provenance="t", species="pig",
                muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    ds = synthetic_dataset(TRUTH, {"a": 0.0560}, meta, preset="piglet", dt=5e-3,
                           on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))
    assert isinstance(progress_module.resolve(True), progress_module.TqdmProgress)
    monkeypatch.setattr(progress_module.importlib.util, "find_spec", lambda name: None)
    assert isinstance(progress_module.resolve(True), progress_module.TextProgress)
    mb.compare(ds, activation=["zajac"], eccentric=["haeufle2014"], series=["haeufle2014"],
               progress=True, **SETTINGS)
    assert f"[1/1] {TRUTH} ok (" in capsys.readouterr().err
    assert progress_module.resolve(None) is None and progress_module.resolve(print) is print
