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


def save(fig, path) -> None:
    """Save a figure atomically (format from the suffix)."""
    import io

    from .files import atomic_write

    buf = io.BytesIO()
    fmt = str(path).rsplit(".", 1)[-1]
    fig.savefig(buf, format=fmt, dpi=120)
    _plt().close(fig)
    atomic_write(path, buf.getvalue())
