"""EMD from force alone: change points, calibration and model-based switching times."""
import json

import numpy as np
import pytest

from musclebench.analyses import switching_from_values
from musclebench.analyses.emd import (
    change_point, emd, fit_switching, noise_level,
)
from musclebench.cli import main
from musclebench.data.dataset import Dataset, Trial
from musclebench.data.synthetic import piglet_synthetic
from musclebench.errors import MusclebenchError
from musclebench.fit.optimise import FitResult
from musclebench.files import dumps


@pytest.fixture(scope="module")
def piglet():
    return piglet_synthetic()


def test_noise_level_regular_and_irregular():
    rng = np.random.default_rng(3)
    t = np.arange(1500) * 1e-3
    f = 5 * np.sin(3 * t) + rng.normal(0, 0.05, t.size)
    assert noise_level(t, f) == pytest.approx(0.05, rel=0.1)
    ti = np.sort(rng.uniform(0, 1.5, 800))
    fi = 5 * np.sin(3 * ti) + rng.normal(0, 0.2, ti.size)
    assert noise_level(ti, fi) == pytest.approx(0.2, rel=0.15)


@pytest.mark.parametrize("tau,p,amp", [(0.1123, 2.0, 20.0), (0.1071, 3.0, 40.0),
                                       (0.1150, 1.5, 5.0)])
def test_change_point_recovers_known_onset(tau, p, amp):
    # baseline + a (t - tau)^p at 1 kHz with the embedded dataset's noise (0.05 N)
    rng = np.random.default_rng(11)
    t = np.arange(0, 0.3, 1e-3)
    f = 1.0 + amp * np.clip(t - tau, 0, None) ** p / 0.1**p + rng.normal(0, 0.05, t.size)
    cp = change_point(t, f, (0.02, 0.16), (0.07, 0.16), 0.05, +1)
    assert abs(cp.tau - tau) < 2e-3, cp
    assert cp.ci[0] <= cp.tau <= cp.ci[1]
    assert abs(cp.p - p) <= 1.0
    # a fall of the same shape
    cp2 = change_point(t, -f, (0.02, 0.16), (0.07, 0.16), 0.05, -1)
    assert abs(cp2.tau - tau) < 2e-3


def test_change_point_bootstrap():
    rng = np.random.default_rng(5)
    t = np.arange(0, 0.2, 1e-3)
    f = 2.0 + 300 * np.clip(t - 0.1, 0, None) ** 2 + rng.normal(0, 0.05, t.size)
    cp = change_point(t, f, (0.02, 0.18), (0.05, 0.18), 0.05, +1, bootstrap=20)
    assert cp.bootstrap_sd is not None and 0 < cp.bootstrap_sd < 5e-3


@pytest.mark.parametrize("fitter", ["local", "project"])
def test_model_based_recovers_switching_within_2ms(piglet, fitter):
    if fitter == "project":
        pytest.importorskip("musclebench.fit.optimise")
    ds = piglet.subset(["h085", "h100", "h110"])
    vals = fit_switching(ds, fitter=fitter)
    for tid in ds.trial_ids:
        sw = switching_from_values(vals, tid)
        truth = ds.truth.switching[tid]
        assert abs(sw["t_on"] - truth.t_on) < 2e-3, tid
        assert abs(sw["t_off"] - truth.t_off) < 2e-3, tid


def test_emd_calibrated_recovers_switching_within_2ms(piglet):
    # the embedded dataset's truth: on-delays 3-8 ms, off-delays 2-10 ms, sd 0.05 N, 1 kHz
    res = emd(piglet)
    rows = {r["trial"]: r for r in res.rows()}
    for tid, sw in piglet.truth.switching.items():
        r = rows[tid]
        true_on, true_off = (sw.t_on - 0.1) * 1e3, (sw.t_off - 1.1) * 1e3
        assert abs(r["calibrated_on_emd_ms"] - true_on) < 2.0, tid
        assert abs(r["calibrated_off_emd_ms"] - true_off) < 2.0, tid
        # the observable force onset is late: it lags the switch (by 2-21 ms here)
        assert r["onset_emd_ms"] > true_on
        assert r["onset_lag_ms"] > 1.0
    # and the lag is longest at the shortest length (small, slow rise)
    assert rows["h085"]["onset_lag_ms"] > rows["h110"]["onset_lag_ms"]
    assert res.to_dict()["trials"][0]["force_onset"]["ci68"] is not None


def test_emd_with_fit_values_side_by_side(piglet):
    sw = piglet.truth.switching
    values = {f"switch.{k}.t_on": v.t_on for k, v in sw.items()}
    values.update({f"switch.{k}.t_off": v.t_off for k, v in sw.items()})

    class FakeFitResult:  # anything with .values (a FitResult) is accepted
        pass
    fr = FakeFitResult()
    fr.values = values
    res = emd(piglet, fr, calibrate=False)
    for r in res.rows():
        assert r["model_on_emd_ms"] == pytest.approx((sw[r["trial"]].t_on - 0.1) * 1e3)
        assert r["calibrated_on_emd_ms"] is None


def test_recording_starting_after_rise_is_reported():
    t = np.arange(0.15, 1.5, 1e-3)
    f = np.where(t < 1.1, 20.0, 20.0 - 100 * (t - 1.1) ** 2).clip(0)
    meta = piglet_synthetic().metadata
    ds = Dataset(None, meta, (Trial("late", 0.06, t, f + 0.01 * np.sin(t * 999)),))
    r = emd(ds, calibrate=False).rows()[0]
    assert r["onset_emd_ms"] is None and "baseline" in r["notes"]


def test_cli_emd(tmp_path, capsys, piglet):
    from musclebench.data.dataset import write_dataset
    d = tmp_path / "ds"
    write_dataset(piglet.subset(["h100", "h110"]), d)
    # a fits/<combination>.json of `musclebench compare --output` (load_fit_values' layouts
    # are tested in test_analyses_fit_values.py)
    values = {"switch.h100.t_on": 0.1065, "switch.h100.t_off": 1.1071}
    result = FitResult("hatze/haeufle2014/haeufle2014", ("hatze", "haeufle2014", "haeufle2014"),
                       "ok", values=values, free=list(values), sse=1.0, n_points=100)
    fit = tmp_path / "fit.json"
    fit.write_text(dumps({"fingerprint": "-", "result": result.to_dict()}))
    rc = main(["emd", str(d), "--fit-result", str(fit), "--replicates", "2", "--format",
               "json", "--output", str(tmp_path / "out")])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    h100 = next(t for t in doc["trials"] if t["trial"] == "h100")
    assert h100["model_on_emd_ms"] == pytest.approx(6.5)
    assert (tmp_path / "out" / "emd.png").exists()
    assert main(["emd", str(tmp_path / "missing")]) != 0


def test_figure_is_a_function_of_the_result_and_needs_the_samples(piglet):
    from musclebench.analyses.emd import TrialEMD, emd_figure

    res = emd(piglet.subset(["h100"]), calibrate=False)
    tr = res.trials[0]
    assert tr.time is not None and tr.force is not None
    assert len(emd_figure(res).axes) == 2
    bare = TrialEMD(tr.trial, tr.l_mtc, tr.noise_sd, tr.onset, tr.fall, tr.nominal)
    res.trials = [bare]
    with pytest.raises(MusclebenchError, match="needs each trial's samples"):
        emd_figure(res)
