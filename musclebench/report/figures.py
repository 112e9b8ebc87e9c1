"""Figures of a comparison: data and model per trial with residuals, and the ranking."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def fit_figure(dataset, curves: Sequence[np.ndarray], title: str):
    """Data and model force per trial (top) and residuals (bottom), one column per trial."""
    plt = _plt()
    n = len(dataset.trials)
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(2 * rows, cols, figsize=(3.2 * cols, 3.4 * rows), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1] * rows}, sharex=True)
    for i, (trial, model) in enumerate(zip(dataset.trials, curves)):
        r, c = divmod(i, cols)
        ax, axr = axes[2 * r, c], axes[2 * r + 1, c]
        ax.plot(trial.time, trial.force, ".", ms=1.5, color="0.5", label="data")
        if model is not None:
            ax.plot(trial.time, model, "-", lw=1.2, color="C3", label="model")
            axr.plot(trial.time, model - trial.force, ".", ms=1, color="C0")
        axr.axhline(0, color="k", lw=0.5)
        ax.set_title(f"{trial.id}  l_MTC = {trial.l_mtc * 1e3:.1f} mm", fontsize=8)
        ax.tick_params(labelsize=7)
        axr.tick_params(labelsize=7)
        if c == 0:
            ax.set_ylabel("F_MTC [N]", fontsize=8)
            axr.set_ylabel("resid. [N]", fontsize=8)
        axr.set_xlabel("t [s]", fontsize=8)
    for j in range(n, rows * cols):
        r, c = divmod(j, cols)
        axes[2 * r, c].set_visible(False)
        axes[2 * r + 1, c].set_visible(False)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def ranking_figure(rows: Sequence[dict]):
    """ΔAIC (log scale) and Akaike weight of every successful combination."""
    plt = _plt()
    ok = [r for r in rows if r["status"] == "ok"]
    names = [r["combination"] for r in ok]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 0.35 * max(len(ok), 3) + 1.2), sharey=True)
    y = np.arange(len(ok))
    a1.barh(y, [max(r["delta_aic"], 1e-3) for r in ok], color="C0")
    a1.set_xscale("log")
    a1.set_xlabel("ΔAIC (log scale; best = 0 drawn at 1e-3)")
    a1.set_yticks(y, names, fontsize=8)
    a1.invert_yaxis()
    a2.barh(y, [r["akaike_weight"] for r in ok], color="C2")
    a2.set_xlabel("Akaike weight")
    a2.set_xlim(0, 1)
    fig.tight_layout()
    return fig


def waterfall_figure(results: Sequence) -> "object":
    """Waterfall of every successful fit: the final SSE of each start, sorted, relative to the
    fit's best (log scale), marked by why the start stopped; failed starts drawn at the top."""
    plt = _plt()
    from matplotlib.ticker import MaxNLocator

    from ..fit.optimise import SAME_OPTIMUM_RTOL

    ok = [r for r in results if r.ok and r.start_sse]
    cols = min(4, max(len(ok), 1))
    rows = max(1, math.ceil(len(ok) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.4 * rows), squeeze=False,
                             sharey=True)
    styles = {"converged": dict(marker="o", color="C2"),
              "abandoned": dict(marker="v", color="0.4", mfc="none"),
              "budget": dict(marker="s", color="C1", mfc="none"),
              "failed": dict(marker="x", color="C3")}
    top = 10.0
    for ax, res in zip(axes.flat, ok):
        order = sorted(range(len(res.start_sse)), key=lambda i: res.start_sse[i])
        rel = [res.start_sse[i] / res.sse - 1.0 for i in order]
        y = [min(max(v, 1e-7), top) if math.isfinite(v) else top for v in rel]
        ax.plot(range(1, len(y) + 1), y, "-", color="0.7", lw=0.8)
        for stop, style in styles.items():
            pts = [(j + 1, y[j]) for j, i in enumerate(order) if res.start_stops[i] == stop]
            if pts:
                ax.plot(*zip(*pts), ls="none", ms=4, label=stop, **style)
        ax.axhline(SAME_OPTIMUM_RTOL, color="k", lw=0.6, ls="--")
        ax.set_yscale("log")
        ax.set_ylim(5e-8, top * 2)
        ax.set_title(res.combination, fontsize=7)
        ax.tick_params(labelsize=7)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    for ax in list(axes.flat)[len(ok):]:
        ax.set_visible(False)
    for ax in axes[:, 0]:
        ax.set_ylabel("SSE / best − 1", fontsize=8)
    for ax in axes[-1, :]:
        ax.set_xlabel("start (sorted)", fontsize=8)
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        fig.legend(handles, labels, fontsize=7, loc="upper right")
    fig.suptitle(f"Final SSE of every start (dashed: same optimum, {SAME_OPTIMUM_RTOL:g})",
                 fontsize=9)
    fig.tight_layout()
    return fig


def save(fig, path) -> None:
    """Save a figure atomically (format from the suffix)."""
    import io

    from .files import atomic_write

    buf = io.BytesIO()
    fmt = str(path).rsplit(".", 1)[-1]
    fig.savefig(buf, format=fmt, dpi=120)
    _plt().close(fig)
    atomic_write(path, buf.getvalue())
