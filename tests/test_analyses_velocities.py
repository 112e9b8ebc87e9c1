"""CE velocity report: reproduces MODEL.md §8 at its printed precision.

REFERENCE is the full table of MODEL.md §8 (../shared/MODEL.md; docs/model.md §8 quotes its
first and last entries, Hatze 13.6/7.4 … 10.0/9.9, Zajac 23.5/7.1 … 5.7/13.4)."""
import json

import pytest

from musclebench import combination
from musclebench.analyses import PIGLET_LENGTHS
from musclebench.analyses.velocities import velocities
from musclebench.cli import main
from musclebench.fit.optimise import FitResult

REFERENCE = {
    "hatze": [(13.6, 7.4), (23.2, 9.8), (32.9, 12.6), (40.3, 15.4), (29.0, 20.0), (21.2, 21.0),
              (13.8, 11.9), (10.0, 9.9)],
    "zajac": [(23.5, 7.1), (35.0, 9.6), (42.7, 12.9), (45.8, 16.7), (21.8, 25.3), (14.6, 27.7),
              (8.4, 15.5), (5.7, 13.4)],
}


@pytest.mark.parametrize("activation", ["hatze", "zajac"])
def test_reproduces_model_md(activation):
    comb = combination(activation, "haeufle2014", "haeufle2014")
    res = velocities(comb, comb.parameters("piglet"), PIGLET_LENGTHS)
    assert res.v_max == pytest.approx(0.15)
    for row, (short, long_) in zip(res.trials, REFERENCE[activation]):
        assert abs(row["shortening_pct"] - short) <= 0.05 + 1e-9, row
        assert abs(row["lengthening_pct"] - long_) <= 0.05 + 1e-9, row
        assert row["t_on"] <= row["t_shortening"] < row["t_off"] <= row["t_lengthening"]
    lo, hi = res.ranges()["shortening_pct"]
    assert lo == pytest.approx(min(s for s, _ in REFERENCE[activation]), abs=0.05)


def test_failed_trial_reported_not_raised():
    # undamped, without PEE and with a steep descending limb: no finite CE velocity at long
    # lengths (the ill-posed set of tests/test_simulate.py)
    comb = combination("hatze", "haeufle2014", "undamped")
    res = velocities(comb, comb.parameters("piglet", {"ce.F_PEE": 0.0, "ce.dW_des": 0.1}),
                     [0.0523, 0.0677])
    assert res.trials[0]["error"] is None
    assert res.trials[1]["error"] and res.trials[1]["shortening_pct"] is None
    assert res.ranges()["shortening_pct"][0] == res.trials[0]["shortening_pct"]


def test_cli_fit_result(tmp_path, capsys):
    fit = tmp_path / "fit.json"
    values = {"ce.A_rel0": 0.2, "ce.B_rel0": 2.0}
    result = FitResult("hatze/haeufle2014/haeufle2014", ("hatze", "haeufle2014", "haeufle2014"),
                       "ok", values=values, free=list(values), sse=1.0, n_points=100)
    fit.write_text(json.dumps(result.to_dict()))
    rc = main(["velocities", "--fit-result", str(fit), "--format", "json",
               "--output", str(tmp_path / "v")])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)["results"][0]
    assert doc["v_max"] == pytest.approx(0.15)  # l_opt B/A unchanged by a 2x/2x fit
    assert doc["values"]["ce.A_rel0"] == 0.2
    assert (tmp_path / "v" / "velocities.png").exists()


def _table_row(out: str, trial: str) -> dict[str, str]:
    """The cells of the printed table's row for ``trial``, by column header."""
    lines = out.splitlines()
    header = lines[0].split()
    rows = [ln.split() for ln in lines[2:] if trial in ln.split()]
    assert len(rows) == 1, out
    return dict(zip(header, rows[0]))


def test_cli_table(capsys):
    """The printed table's cells at 57.8 mm, read by column, equal MODEL.md §8 (Zajac 45.8/16.7,
    the fourth length) at its printed precision of 0.1 % of v_max, i.e. within its rounding of
    ±0.05 (a substring such as "45.7" would match any cell, and the wrong one here)."""
    assert main(["velocities", "--activation", "zajac", "--l-mtc", "0.0578"]) == 0
    out = capsys.readouterr().out
    row = _table_row(out, "L57.8")
    short, long_ = REFERENCE["zajac"][3]
    assert (short, long_) == (45.8, 16.7)  # the MODEL.md §8 entry for 57.8 mm
    assert abs(float(row["shortening_pct"]) - short) <= 0.05 + 1e-9, row
    assert abs(float(row["lengthening_pct"]) - long_) <= 0.05 + 1e-9, row
    assert float(row["l_mtc"]) == 0.0578
    assert 0.1 <= float(row["t_shortening"]) < 1.1 <= float(row["t_lengthening"]), row
    assert "v_max = 0.15 m/s" in out
    assert "shortening 45.8-45.8 %, lengthening 16.7-16.7 %" in out


def test_reference_speed_override():
    comb = combination("hatze", "haeufle2014", "haeufle2014")
    p = comb.parameters("piglet")
    a = velocities(comb, p, [0.0578])
    b = velocities(comb, p, [0.0578], v_ref=0.30)
    assert b.v_max == 0.30
    assert b.trials[0]["shortening_pct"] == pytest.approx(a.trials[0]["shortening_pct"] / 2)
