"""Figures for a paper: model curves on a dense grid (the same forward model as the fit, the
fitted switching times per trial), rise and relaxation zooms around the fitted switching
times, the top three combinations overlaid, a synthetic dataset's truth, vector output and the
report's links."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

import musclebench as mb
import musclebench.report.compare_report as compare_report
from musclebench.cli import main
from musclebench.comparison import compare, fitted_curves
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.report.curves import (DENSE_POINTS, ZOOM, at_samples, dense_curves,
                                       truth_curves, zoom_windows)
from musclebench.report.figures import fit_figure, pyplot
from musclebench.simulate import Protocol, simulate_ice

TRUTH = "hatze/haeufle2014/haeufle2014"
LENGTHS = {"a": 0.0560, "b": 0.0640}
FOUR = ("hatze/haeufle2014/haeufle2014", "hatze/haeufle2014/undamped",
        "zajac/haeufle2014/haeufle2014", "zajac/haeufle2014/undamped")
FAST = dict(starts=1, max_starts=1, max_nfev=5)


def _dataset(dt: float, name: str):
    meta = dict(name=name, description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    # switching delays of 3..8 ms (on) and 2..10 ms (off): truth and fit differ from nominal
    return synthetic_dataset(TRUTH, LENGTHS, meta, preset="piglet", dt=dt, noise_sd=0.05,
                             seed=3)


def _combos(names):
    return [mb.combination(*n.split("/")) for n in names]


@pytest.fixture(scope="module")
def sparse():
    """A sparse trial (every 50 ms: 31 samples over 1.5 s) fitted with per-trial switching."""
    ds = _dataset(0.05, "sparse")
    comb = _combos([TRUTH])[0]
    ranking = compare(ds, combos=[comb], switching="per-trial", **FAST)
    assert ranking.best is not None
    return ds, comb, ranking


@pytest.fixture(scope="module")
def four():
    """Four combinations fitted to a 5 ms dataset with per-trial switching."""
    ds = _dataset(5e-3, "four")
    combos = _combos(FOUR)
    ranking = compare(ds, combos=combos, switching="per-trial", **FAST)
    assert all(r["status"] == "ok" for r in ranking.rows)
    return ds, combos, ranking


# -- dense curves ------------------------------------------------------------------------------

def test_dense_curves_are_dense_and_agree_with_the_model_at_the_samples(sparse):
    ds, comb, ranking = sparse
    res = ranking.best
    dense = dense_curves(ds, comb, ranking.settings, res)
    at_data = fitted_curves(ds, comb, ranking.settings, res)  # the fit's forces at the samples
    for trial, curve, f in zip(ds.trials, dense, at_data):
        assert trial.n_points == 31
        assert curve.n_points >= 2000 and curve.n_points >= 50 * trial.n_points
        assert np.all(np.diff(curve.time) > 0)
        assert curve.time[0] == trial.time[0] and curve.time[-1] == trial.time[-1]
        # the grid between the samples alone, interpolated to the samples: the model there
        between = ~np.isin(curve.time, trial.time)
        spline = CubicSpline(curve.time[between], curve.force[between])
        assert np.max(np.abs(spline(trial.time) - f)) < 1e-3
        assert np.max(np.abs(at_samples(curve, trial.time) - f)) < 1e-9
        # and it is no straight line between the samples: the rise is resolved
        chord = np.interp(curve.time, trial.time, f)
        assert np.max(np.abs(curve.force - chord)) > 0.2


def test_dense_curves_use_each_trials_fitted_switching_times(sparse):
    ds, comb, ranking = sparse
    res = ranking.best
    for trial, curve in zip(ds.trials, dense_curves(ds, comb, ranking.settings, res)):
        t_on, t_off = res.values[f"switch.{trial.id}.t_on"], res.values[f"switch.{trial.id}.t_off"]
        assert (curve.protocol.t_on, curve.protocol.t_off) == pytest.approx((t_on, t_off))
        assert np.any(np.isclose(curve.time, t_on, rtol=0, atol=1e-12))   # the kink is a point
        assert np.any(np.isclose(curve.time, t_off, rtol=0, atol=1e-12))
    nominal = ds.trial_protocol("a")
    assert abs(res.values["switch.a.t_on"] - nominal.t_on) > 1e-4  # the fit moved it


def test_zoom_windows_are_anchored_at_the_fitted_switching_times(four):
    ds, combos, ranking = four
    res = ranking.best
    comb = next(c for c in combos if c.name == res.combination)
    curves = dense_curves(ds, comb, ranking.settings, res)
    fig = fit_figure(ds, curves, "t", truth=truth_curves(ds))
    axes = {ax.get_label(): ax for ax in fig.axes}
    for trial in ds.trials:
        t_on, t_off = res.values[f"switch.{trial.id}.t_on"], res.values[f"switch.{trial.id}.t_off"]
        assert t_on != pytest.approx(ds.trial_protocol(trial.id).t_on, abs=1e-4)
        assert axes[f"{trial.id} rise"].get_xlim() == pytest.approx(
            (t_on - ZOOM[0], t_on + ZOOM[1]))
        assert axes[f"{trial.id} relaxation"].get_xlim() == pytest.approx(
            (t_off - ZOOM[0], t_off + ZOOM[1]))
        # the zoom's y-range is that of the window, not of the whole trial
        lo, hi = axes[f"{trial.id} rise"].get_ylim()
        assert hi - lo < 0.9 * (trial.force.max() - trial.force.min())
    # clipped to the trial's range
    assert zoom_windows(Protocol(0.01, 1.45, 1.5), (0.0, 1.5)) == {
        "rise": (0.0, pytest.approx(0.16)), "relaxation": (pytest.approx(1.43), 1.5)}
    pyplot().close(fig)


# -- the overlay and the truth ----------------------------------------------------------------

@pytest.fixture(scope="module")
def written(four, tmp_path_factory):
    """write_compare_outputs of the four fits, keeping every figure it saves."""
    ds, combos, ranking = four
    saved = {}
    real = compare_report.save

    def keep(fig, path):
        saved[path.name] = fig
        fig.canvas.draw()  # lay out before save closes it
        real(fig, path)

    mp = pytest.MonkeyPatch()
    mp.setattr(compare_report, "save", keep)
    try:
        out = tmp_path_factory.mktemp("written")
        report = compare_report.write_compare_outputs(ranking, ds, {c.name: c for c in combos},
                                                      out)
    finally:
        mp.undo()
    return ds, ranking, saved, out, report


def test_overlay_has_the_top_three_combinations(written):
    ds, ranking, saved, out, report = written
    top = [r["combination"] for r in ranking.rows[:3]]
    fourth = ranking.rows[3]["combination"]
    fig = saved["overlay.png"]
    axes = {ax.get_label(): ax for ax in fig.axes}
    for trial in ds.trials:
        for panel in ("full", "rise", "relaxation"):
            labels = [ln.get_label() for ln in axes[f"{trial.id} {panel}"].get_lines()]
            assert all(labels.count(name) == 1 for name in top), labels
            assert fourth not in labels
            assert "truth" in labels and "data" in labels
    legend = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    for row in ranking.rows[:3]:
        assert f"{row['combination']}  ΔAIC_eff = {row['delta_aic_eff']:.1f}" in legend
    assert "ΔAIC_eff = 0.0" in legend[legend.index("data") + 2]  # the best comes first
    assert (out / "figures" / "overlay.png").stat().st_size > 5000
    text = report.read_text()
    assert "![top combinations](figures/overlay.png)" in text


def test_overlay_lines_are_the_dense_curves(written, four):
    ds, combos, ranking = four
    _, _, saved, _, _ = written
    best = ranking.rows[0]["combination"]
    comb = next(c for c in combos if c.name == best)
    curves = dense_curves(ds, comb, ranking.settings, ranking.results[best])
    axes = {ax.get_label(): ax for ax in saved["overlay.png"].axes}
    line = next(ln for ln in axes["a full"].get_lines() if ln.get_label() == best)
    assert np.array_equal(line.get_xdata(), curves[0].time)
    assert np.array_equal(line.get_ydata(), curves[0].force)


def test_truth_curve_matches_the_noise_free_simulation(four):
    ds = four[0]
    truth = ds.truth
    comb = mb.combination(*truth.combination.split("/"))
    params = comb.parameters(None, truth.parameters)
    curves = truth_curves(ds)
    assert curves is not None and len(curves) == len(ds.trials)
    for trial, curve in zip(ds.trials, curves):
        sw = truth.switching[trial.id]
        assert (curve.protocol.t_on, curve.protocol.t_off) == (sw.t_on, sw.t_off)
        assert sw.t_on != pytest.approx(ds.trial_protocol(trial.id).t_on, abs=1e-4)
        clean = simulate_ice(comb, params, trial.l_mtc,
                             Protocol(sw.t_on, sw.t_off, ds.trial_protocol(trial.id).t_end),
                             times=trial.time, rtol=truth.rtol).F_MTC
        assert np.max(np.abs(at_samples(curve, trial.time) - clean)) < 1e-6
        assert curve.n_points >= DENSE_POINTS
        # and the data are that curve plus the recorded noise
        assert np.std(trial.force - at_samples(curve, trial.time)) == pytest.approx(
            truth.noise_sd, rel=0.2)


def test_truth_is_drawn_in_every_combination_figure(written):
    ds, ranking, saved, _, report = written
    for row in ranking.rows:
        fig = saved[row["combination"].replace("/", "__") + ".png"]
        axes = {ax.get_label(): ax for ax in fig.axes}
        for panel in ("full", "rise", "relaxation"):
            assert "truth" in [ln.get_label() for ln in axes[f"a {panel}"].get_lines()]
        assert "model − truth" in [ln.get_label() for ln in axes["a residuals"].get_lines()]
    assert "its truth" in report.read_text()


def test_no_truth_for_a_measured_dataset(four):
    ds = four[0]
    measured = mb.data.dataset.Dataset(
        None, ds.metadata.model_copy(update={"synthetic": False, "truth": None}), ds.trials)
    assert truth_curves(measured) is None


# -- formats and the report --------------------------------------------------------------------

def _cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return code, out, err


def test_svg_output_and_png_default(tmp_path, capsys):
    src = tmp_path / "ds"
    mb.data.write_dataset(_dataset(5e-3, "cli"), src)
    out = tmp_path / "out"
    two = ["--activation", "hatze,zajac", "--eccentric", "haeufle2014", "--series",
           "haeufle2014", "--starts", "1", "--max-starts", "1", "--max-nfev", "3",
           "--switching", "fixed", "--jobs", "1", "--output", str(out)]
    code, _, err = _cli(["compare", str(src), *two, "--figure-format", "svg"], capsys)
    assert code == 0, err
    names = {"hatze__haeufle2014__haeufle2014", "zajac__haeufle2014__haeufle2014", "overlay",
             "ranking", "waterfall"}
    figs = out / "figures"
    assert {p.name for p in figs.iterdir()} == {f"{n}.svg" for n in names}
    for p in figs.iterdir():
        text = p.read_text()
        assert text.startswith("<?xml") and "<svg" in text
    assert "<text" in (figs / "overlay.svg").read_text()  # text kept as text
    report = (out / "report.md").read_text()
    for n in names:
        assert f"(figures/{n}.svg)" in report
    assert ".png" not in report
    # the default is PNG; the SVGs of the earlier run are removed
    code, _, err = _cli(["compare", str(src), *two], capsys)
    assert code == 0, err
    assert {p.name for p in figs.iterdir()} == {f"{n}.png" for n in names}
    for p in figs.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out / "report.md").read_text()
    assert all(f"(figures/{n}.png)" in report for n in names) and ".svg" not in report


def test_unknown_figure_format_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["compare", str(tmp_path), "--figure-format", "jpg"])
    assert exc.value.code == 2
    assert "--figure-format" in capsys.readouterr().err
