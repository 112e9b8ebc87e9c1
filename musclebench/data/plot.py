"""Figures of a dataset's trials (matplotlib, non-interactive Agg backend)."""
from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Optional, Sequence

from ..errors import MusclebenchError
from .dataset import Dataset, PathLike

FORMATS = ("png", "svg", "pdf")


def plot_dataset(dataset: Dataset, overlay: bool = False, trials: Optional[Sequence[str]] = None,
                 show_protocol: bool = True):
    """Force over time of every trial: one panel per trial (MTC length), or all overlaid.

    Parameters
    ----------
    dataset
        The dataset.
    overlay
        One axes with every trial, coloured by MTC length.
    trials
        Trial ids to show (default all).
    show_protocol
        Shade the nominal stimulation interval [t_on, t_off).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    chosen = [dataset.trial(i) for i in trials] if trials else list(dataset.trials)
    kind = "synthetic" if dataset.synthetic else "measured"
    if overlay:
        fig = Figure(figsize=(7, 4.5), layout="constrained")
        axes = [fig.add_subplot(1, 1, 1)] * len(chosen)
    else:
        n = len(chosen)
        ncol = min(4, n)
        nrow = math.ceil(n / ncol)
        fig = Figure(figsize=(3.2 * ncol, 2.4 * nrow + 0.4), layout="constrained")
        grid = fig.subplots(nrow, ncol, sharex=True, squeeze=False)
        axes = [a for row in grid for a in row]
        for a in axes[n:]:
            a.set_visible(False)
    cmap = matplotlib.colormaps["viridis"]
    ls = [t.l_mtc for t in chosen]
    lo, hi = min(ls), max(ls)
    for k, (ax, tr) in enumerate(zip(axes, chosen)):
        colour = cmap(0.0 if hi == lo else 0.9 * (tr.l_mtc - lo) / (hi - lo))
        style = dict(lw=1.0) if tr.n_points > 200 else dict(lw=0.8, marker=".", ms=4)
        ax.plot(tr.time, tr.force, color=colour,
                label=f"{tr.id}  {tr.l_mtc * 1000:.4g} mm", **style)
        p = dataset.trial_protocol(tr.id)
        if show_protocol and (not overlay or k == 0 or tr.id in dataset.metadata.trial_protocols):
            ax.axvspan(p.t_on, p.t_off, color="0.9", zorder=0)
        if not overlay:
            ax.set_title(f"{tr.id}: l_MTC = {tr.l_mtc * 1000:.4g} mm", fontsize=9)
            ax.set_xlabel("time [s]")
            ax.set_ylabel("F_MTC [N]")
    if overlay:
        ax = axes[0]
        ax.set_xlabel("time [s]")
        ax.set_ylabel("F_MTC [N]")
        ax.legend(fontsize=8, title="trial, l_MTC")
    fig.suptitle(f"{dataset.name} ({kind}); grey: nominal stimulation", fontsize=10)
    return fig


def save_plot(dataset: Dataset, output: PathLike, overlay: bool = False,
              trials: Optional[Sequence[str]] = None) -> Path:
    """Plot and write atomically to ``output`` (format from the suffix: .png, .svg or .pdf)."""
    from ..files import atomic_write

    out = Path(output)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise MusclebenchError(f"--output {out}: unsupported format {out.suffix!r} "
                               f"(use {', '.join('.' + f for f in FORMATS)})")
    fig = plot_dataset(dataset, overlay=overlay, trials=trials)
    buf = io.BytesIO()
    meta = {"Creator": "musclebench"} if fmt in ("svg", "pdf") else None
    fig.savefig(buf, format=fmt, dpi=150, metadata=meta)
    atomic_write(out, buf.getvalue())
    return out
