"""Figures of a comparison, and the house style of every musclebench figure.

The style lives here, in one place: colours (``COLOURS``, ``SERIES``: the Okabe–Ito palette,
distinguishable in colour-blind vision and in grey print), line widths (``LINES``), marker
sizes and fonts (``STYLE``, matplotlib rcParams: 7 pt text, readable when a figure of
``PAGE_WIDTH`` or ``COLUMN_WIDTH`` is printed at a journal's two- or one-column width).
:func:`pyplot` applies it, :func:`save` writes a figure as PNG, SVG or PDF (text kept as text in
vector output, no time stamp, so a rerun writes the same file).

Figures of a comparison: per combination the data with the model on a dense grid, rise and
relaxation zooms and the residuals (:func:`fit_figure`); the top combinations overlaid on the
same data (:func:`overlay_figure`); the ranking (:func:`ranking_figure`) and the multi-start
waterfall (:func:`waterfall_figure`). On a synthetic dataset the truth's curve is drawn too.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

#: Figure widths [in]: a journal's two-column (page) and one-column width.
PAGE_WIDTH = 7.0
COLUMN_WIDTH = 3.5
#: Height of one trial's row in the trial figures [in].
TRIAL_ROW_HEIGHT = 1.75
#: Colours by role; ``SERIES`` for several models on one axes (Okabe–Ito).
COLOURS = {"data": "0.55", "model": "#D55E00", "truth": "black", "residual": "#0072B2",
           "switch": "0.45", "zero": "black", "bar": "#0072B2", "weight": "#009E73"}
SERIES = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9")
#: Line widths [pt] by role, and the data markers' size [pt].
LINES = {"model": 1.1, "truth": 0.9, "switch": 0.6, "zero": 0.5, "guide": 0.6}
DATA_MARKER = 2.0
#: matplotlib rcParams of every musclebench figure.
STYLE = {
    "font.family": "DejaVu Sans",
    "font.size": 7.0,
    "axes.titlesize": 7.0,
    "axes.labelsize": 7.0,
    "xtick.labelsize": 6.5,
    "ytick.labelsize": 6.5,
    "legend.fontsize": 6.5,
    "figure.titlesize": 8.0,
    "axes.linewidth": 0.6,
    "xtick.major.width": 0.6,
    "ytick.major.width": 0.6,
    "xtick.major.size": 2.5,
    "ytick.major.size": 2.5,
    "lines.linewidth": LINES["model"],
    "lines.markersize": DATA_MARKER,
    "legend.frameon": False,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "svg.fonttype": "none",      # text stays text (editable, searchable) in SVG
    "pdf.fonttype": 42,          # TrueType fonts embedded in PDF
    "ps.fonttype": 42,
    "svg.hashsalt": "musclebench",  # the same ids on every run
}
#: Output formats of :func:`save` (``compare --figure-format``), and the raster resolution.
FORMATS = ("png", "svg", "pdf")
DPI = 200


def pyplot():
    """``matplotlib.pyplot`` on the non-interactive Agg backend, with the house style
    (``STYLE``) applied; every musclebench figure is made through it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from cycler import cycler

    plt.rcParams.update(STYLE)
    plt.rcParams["axes.prop_cycle"] = cycler(color=list(SERIES))
    return plt


def check_format(fmt: str) -> str:
    """``fmt`` if it is one of ``FORMATS`` (a leading dot and case ignored), else ValueError."""
    f = str(fmt).lower().lstrip(".")
    if f not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    return f


def _trial_title(trial) -> str:
    return f"{trial.id}  l_MTC = {trial.l_mtc * 1e3:.1f} mm"


def _ylim(ax, window, series) -> None:
    """y-limits of a zoom panel: the range of every (t, y) series within the window, padded."""
    lo, hi = math.inf, -math.inf
    for t, y in series:
        t, y = np.asarray(t, float), np.asarray(y, float)
        m = (t >= window[0]) & (t <= window[1]) & np.isfinite(y)
        if m.any():
            lo, hi = min(lo, float(y[m].min())), max(hi, float(y[m].max()))
    if math.isfinite(lo) and math.isfinite(hi):
        pad = 0.06 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.05
        ax.set_ylim(lo - pad, hi + pad)


def _trial_grid(plt, n: int, residuals: bool, height: float = TRIAL_ROW_HEIGHT):
    """Figure and per-trial axes: the whole trial (with a residual strip below it if
    ``residuals``), then the rise and the relaxation zooms, one row per trial."""
    fig = plt.figure(figsize=(PAGE_WIDTH, height * n + 0.6))
    outer = fig.add_gridspec(n, 3, width_ratios=[1.7, 1, 1], hspace=0.5 if residuals else 0.65,
                             wspace=0.3)
    rows = []
    for i in range(n):
        if residuals:
            inner = outer[i, 0].subgridspec(2, 1, height_ratios=[3, 1], hspace=0.08)
            full = fig.add_subplot(inner[0])
            res = fig.add_subplot(inner[1], sharex=full)
        else:
            full, res = fig.add_subplot(outer[i, 0]), None
        rows.append((full, res, fig.add_subplot(outer[i, 1]), fig.add_subplot(outer[i, 2])))
    return fig, rows


def _label_axes(trial, full, res, rise, relax, windows, first: bool, last: bool) -> None:
    full.set_title(_trial_title(trial), loc="left")
    full.set_ylabel("F_MTC [N]")
    full.set_label(f"{trial.id} full")
    rise.set_label(f"{trial.id} rise")
    relax.set_label(f"{trial.id} relaxation")
    for ax, name in ((rise, "rise"), (relax, "relaxation")):
        ax.set_xlim(*windows[name])
        ax.set_title(f"{name} (t_{'on' if name == 'rise' else 'off'} dotted)" if first else name)
    if res is not None:
        res.set_label(f"{trial.id} residuals")
        res.set_ylabel("resid. [N]")
        res.axhline(0, color=COLOURS["zero"], lw=LINES["zero"])
        full.tick_params(labelbottom=False)
    if last:
        for ax in (res if res is not None else full, rise, relax):
            ax.set_xlabel("t [s]")


def _switch_lines(ax, protocol) -> None:
    for t in (protocol.t_on, protocol.t_off):
        ax.axvline(t, color=COLOURS["switch"], lw=LINES["switch"], ls=":", zorder=0)


def _trial_row(dataset, trial, lead, tc, axes, truth_zorder: float):
    """The protocol and zoom windows of one trial's row — from its (leading) model curve, else
    the truth, else the dataset — with the data and the truth drawn on each of ``axes``."""
    from .curves import zoom_windows

    prot = lead.protocol if lead is not None else (
        tc.protocol if tc is not None else dataset.trial_protocol(trial.id))
    for ax in axes:
        ax.plot(trial.time, trial.force, ".", ms=DATA_MARKER, color=COLOURS["data"],
                label="data", zorder=1)
        if tc is not None:
            ax.plot(tc.time, tc.force, "--", lw=LINES["truth"], color=COLOURS["truth"],
                    label="truth", zorder=truth_zorder)
    return prot, zoom_windows(prot, trial.t_range)


def _finish_zooms(rise, relax, prot, windows, series) -> None:
    """Switching-time lines and y-limits (of everything drawn, within each window)."""
    for ax in (rise, relax):
        _switch_lines(ax, prot)
    _ylim(rise, windows["rise"], series)
    _ylim(relax, windows["relaxation"], series)


def fit_figure(dataset, curves: Sequence, title: str, truth: Optional[Sequence] = None):
    """One fitted combination: per trial (one row each) the data and the model on its dense
    grid (``curves``: :class:`~musclebench.report.curves.TrialCurve` per trial, ``None`` for a
    trial that could not be simulated) with the residuals below, and zooms of the rise and the
    relaxation around the trial's fitted t_on and t_off
    (:func:`~musclebench.report.curves.zoom_windows`; dotted lines: the fitted switching
    times). ``truth``: the truth's curves of a synthetic dataset, drawn dashed, and the fit's
    difference from it in the residual strip."""
    from .curves import at_samples

    plt = pyplot()
    n = len(dataset.trials)
    fig, rows = _trial_grid(plt, n, residuals=True)
    for i, (trial, curve) in enumerate(zip(dataset.trials, curves)):
        full, res, rise, relax = rows[i]
        tc = truth[i] if truth is not None else None
        prot, windows = _trial_row(dataset, trial, curve, tc, (full, rise, relax), 3)
        series = [(trial.time, trial.force)]
        if curve is not None:
            for ax in (full, rise, relax):
                ax.plot(curve.time, curve.force, "-", lw=LINES["model"], color=COLOURS["model"],
                        label="model", zorder=2)
        if tc is not None:
            series.append((tc.time, tc.force))
        if curve is not None:
            series.append((curve.time, curve.force))
            res.plot(trial.time, at_samples(curve, trial.time) - trial.force, ".", ms=1.2,
                     color=COLOURS["residual"], label="model − data")
            if tc is not None:  # both grids hold the sample times: exact there
                res.plot(trial.time, at_samples(curve, trial.time) - at_samples(tc, trial.time),
                         "-", lw=LINES["truth"], color=COLOURS["truth"], label="model − truth")
        else:
            full.text(0.5, 0.5, "model could not be simulated", transform=full.transAxes,
                      ha="center", color=COLOURS["model"])
        _finish_zooms(rise, relax, prot, windows, series)
        _label_axes(trial, full, res, rise, relax, windows, first=i == 0, last=i == n - 1)
    handles, labels = _legend_entries(rows[0][0], rows[0][1])
    fig.legend(handles, labels, loc="upper right", ncol=len(labels))
    fig.suptitle(title, x=0.01, ha="left")
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.5 / fig.get_figheight() + 0.02,
                        top=1 - 0.45 / fig.get_figheight())
    return fig


def _legend_entries(*axes):
    handles, labels = [], []
    for ax in axes:
        if ax is None:
            continue
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels and not lab.startswith("_"):
                handles.append(h)
                labels.append(lab)
    return handles, labels


def overlay_figure(dataset, entries: Sequence[tuple[str, str, Sequence]],
                   truth: Optional[Sequence] = None, title: str = ""):
    """Several fitted combinations on the same data: ``entries`` = (combination, legend label,
    curves per trial) in rank order, each drawn in its ``SERIES`` colour, per trial the whole
    trial and the rise and relaxation zooms (windows around the first entry's fitted switching
    times). ``truth``: the truth's curves of a synthetic dataset, dashed. Every model line
    carries its combination's name as its matplotlib label (the legend text is ``label``)."""
    plt = pyplot()
    n = len(dataset.trials)
    fig, rows = _trial_grid(plt, n, residuals=False, height=TRIAL_ROW_HEIGHT * 0.85)
    widths = [LINES["model"] * w for w in (1.3, 1.0, 0.8, 0.8, 0.8, 0.8)]
    styles = ["-", "-", "-.", ":", "-", "-"]
    for i, trial in enumerate(dataset.trials):
        full, _, rise, relax = rows[i]
        tc = truth[i] if truth is not None else None
        lead = next((c[i] for _, _, c in entries if c is not None and c[i] is not None), None)
        prot, windows = _trial_row(dataset, trial, lead, tc, (full, rise, relax), 4)
        series = [(trial.time, trial.force)]
        for ax in (full, rise, relax):
            for k, (name, _, curves) in enumerate(entries):
                c = curves[i] if curves is not None else None
                if c is None:
                    continue
                ax.plot(c.time, c.force, styles[k % len(styles)], lw=widths[k % len(widths)],
                        color=SERIES[k % len(SERIES)], label=name, zorder=3 - 0.1 * k)
        for name, _, curves in entries:
            if curves is not None and curves[i] is not None:
                series.append((curves[i].time, curves[i].force))
        if tc is not None:
            series.append((tc.time, tc.force))
        _finish_zooms(rise, relax, prot, windows, series)
        _label_axes(trial, full, None, rise, relax, windows, first=i == 0,
                    last=i == n - 1)
    legend = {name: label for name, label, _ in entries}
    handles, names = _legend_entries(rows[0][0])
    fig.legend(handles, [legend.get(x, x) for x in names], loc="upper right",
               bbox_to_anchor=(0.995, 1.0), borderaxespad=0.2, labelspacing=0.25)
    if title:
        fig.suptitle(title, x=0.01, ha="left")
    top_in = 0.14 * len(names) + 0.2  # room for the legend, one entry per line
    fig.subplots_adjust(left=0.08, right=0.985, bottom=0.5 / fig.get_figheight() + 0.02,
                        top=1 - top_in / fig.get_figheight())
    return fig


def ranking_figure(rows: Sequence[dict], criterion: str = "aic_eff"):
    """The ranking's criterion of every successful combination, in rank order: ΔAIC_eff (log
    scale) and its Akaike weight as bars, the naive ΔAIC and weight marked beside them
    (hollow diamonds); with ``criterion == "aic"`` (no effective sample size) the naive ones as
    bars."""
    plt = pyplot()
    ok = [r for r in rows if r["status"] == "ok"]
    names = [r["combination"] for r in ok]
    corrected = criterion == "aic_eff" and all(r.get("delta_aic_eff") is not None for r in ok)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(PAGE_WIDTH, 0.16 * max(len(ok), 3) + 1.0),
                                 sharey=True)
    y = np.arange(len(ok))
    delta, weight = ("delta_aic_eff", "weight_eff") if corrected else \
        ("delta_aic", "akaike_weight")
    label = "ΔAIC_eff" if corrected else "ΔAIC (naive; no N_eff)"
    a1.barh(y, [max(r[delta], 1e-3) for r in ok], color=COLOURS["bar"], label=label)
    a2.barh(y, [r[weight] for r in ok], color=COLOURS["weight"],
            label="weight_eff" if corrected else "Akaike weight (naive)")
    if corrected:  # the naive criteria, marked
        marks = dict(ls="none", marker="D", ms=3.0, mfc="none", color="black")
        a1.plot([max(r["delta_aic"], 1e-3) for r in ok], y, label="ΔAIC (naive)", **marks)
        a2.plot([r["akaike_weight"] for r in ok], y, label="Akaike weight (naive)", **marks)
    a1.set_xscale("log")
    a1.set_xlabel(f"{label} (log scale; best = 0 drawn at 1e-3)")
    a1.set_yticks(y, names)
    a1.invert_yaxis()
    a2.set_xlabel("weight_eff" if corrected else "Akaike weight (naive)")
    a2.set_xlim(0, 1)
    for ax in (a1, a2):  # above the panels, clear of the bars
        ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, borderaxespad=0.2)
    fig.tight_layout()
    return fig


def waterfall_figure(results: Sequence) -> "object":
    """Waterfall of every successful fit: the final SSE of each start, sorted, relative to the
    fit's best (log scale), marked by why the start stopped; failed starts drawn at the top."""
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator

    from ..fit.optimise import SAME_OPTIMUM_RTOL

    ok = [r for r in results if r.ok and r.start_sse]
    cols = min(4, max(len(ok), 1))
    rows = max(1, math.ceil(len(ok) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(PAGE_WIDTH, 1.7 * rows + 0.4), squeeze=False,
                             sharey=True)
    styles = {"converged": dict(marker="o", color=SERIES[2]),
              "abandoned": dict(marker="v", color="0.4", mfc="none"),
              "budget": dict(marker="s", color=SERIES[4], mfc="none"),
              "failed": dict(marker="x", color=SERIES[1])}
    top = 10.0
    for ax, res in zip(axes.flat, ok):
        order = sorted(range(len(res.start_sse)), key=lambda i: res.start_sse[i])
        rel = [res.start_sse[i] / res.sse - 1.0 for i in order]
        y = [min(max(v, 1e-7), top) if math.isfinite(v) else top for v in rel]
        ax.plot(range(1, len(y) + 1), y, "-", color="0.7", lw=0.8)
        for stop, style in styles.items():
            pts = [(j + 1, y[j]) for j, i in enumerate(order) if res.start_stops[i] == stop]
            if pts:
                ax.plot(*zip(*pts), ls="none", ms=3, label=stop, **style)
        ax.axhline(SAME_OPTIMUM_RTOL, color=COLOURS["zero"], lw=LINES["guide"], ls="--")
        ax.set_yscale("log")
        ax.set_ylim(5e-8, top * 2)
        ax.set_title(res.combination, fontsize=6)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlim(0.5, len(y) + 0.5)
    for ax in list(axes.flat)[len(ok):]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("SSE / best − 1")
    for ax in axes[-1, :]:
        ax.set_xlabel("start (sorted)")
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, loc="upper right")
    fig.suptitle(f"Final SSE of every start (dashed: same optimum, {SAME_OPTIMUM_RTOL:g})")
    fig.tight_layout()
    return fig


def save(fig, path) -> None:
    """Save a figure atomically, in the format of the path's suffix (one of ``FORMATS``), and
    close it. Vector formats keep their text as text and carry no time stamp."""
    import io

    from ..files import atomic_write

    plt = pyplot()
    buf = io.BytesIO()
    fmt = check_format(str(path).rsplit(".", 1)[-1])
    metadata = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None}}[fmt]
    fig.savefig(buf, format=fmt, dpi=DPI, metadata=metadata)
    plt.close(fig)
    atomic_write(path, buf.getvalue())
