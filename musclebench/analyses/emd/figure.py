"""Figure of an EMD result: the force around both switches with the estimates marked."""
from __future__ import annotations

from ...errors import MusclebenchError

__all__ = ["emd_figure"]


def emd_figure(result):
    """One row per trial, switch-on left and switch-off right: the samples within −60 … +120 ms
    of the nominal time, the nominal time, the force change point with its 68 % interval, the
    calibrated and the fitted switching time (a matplotlib Figure, Agg)."""
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    if any(tr.time is None or tr.force is None for tr in result.trials):
        raise MusclebenchError("EMD figure needs each trial's samples (use the result of emd())")
    n = len(result.trials)
    fig = Figure(figsize=(8, 1.9 * max(n, 1)), constrained_layout=True)
    axes = fig.subplots(max(n, 1), 2, squeeze=False)
    for i, tr in enumerate(result.trials):
        t, f = tr.time, tr.force
        for j, (nom, cp, which) in enumerate(((result.protocol.t_on, tr.onset, "on"),
                                              (result.protocol.t_off, tr.fall, "off"))):
            ax = axes[i][j]
            w = (t > nom - 0.06) & (t < nom + 0.12)
            ax.plot(t[w], f[w], ".", ms=2, color="0.3")
            ax.axvline(nom, color="k", lw=0.8, ls=":", label="nominal")
            if cp.tau is not None:
                ax.axvline(cp.tau, color="C0", lw=1, label="force change point")
                if cp.ci:
                    ax.axvspan(*cp.ci, color="C0", alpha=0.2)
                cal = tr.calibrated(which)
                if cal is not None:
                    ax.axvline(cal, color="C2", lw=1, ls="--", label="calibrated switch")
            key = f"t_{which}"
            if key in tr.fitted_switching:
                ax.axvline(tr.fitted_switching[key], color="C3", lw=1, ls="-.",
                           label="fitted switch")
            ax.set_title(f"{tr.trial} {which}", fontsize=8)
            ax.tick_params(labelsize=7)
    axes[0][0].legend(fontsize=6)
    return fig
