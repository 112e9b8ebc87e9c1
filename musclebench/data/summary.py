"""One row per trial, for listings (``musclebench datasets list``) and reports."""
from __future__ import annotations

from typing import Any

from .dataset import Dataset, Trial

#: Columns of :func:`trial_rows`, with units.
COLUMNS = ("trial", "l_mtc_m", "l_mtc_mm", "points", "t_first_s", "t_last_s", "peak_force_N")


def trial_row(trial: Trial) -> dict[str, Any]:
    """``{"trial", "l_mtc_m", "l_mtc_mm", "points", "t_first_s", "t_last_s", "peak_force_N"}``."""
    t0, t1 = trial.t_range
    return {
        "trial": trial.id,
        "l_mtc_m": trial.l_mtc,
        "l_mtc_mm": round(trial.l_mtc * 1000.0, 9),
        "points": trial.n_points,
        "t_first_s": t0,
        "t_last_s": t1,
        "peak_force_N": trial.peak_force,
    }


def trial_rows(dataset: Dataset) -> list[dict[str, Any]]:
    """One :func:`trial_row` per trial, in dataset order."""
    return [trial_row(t) for t in dataset.trials]


def summary(dataset: Dataset) -> dict[str, Any]:
    """Dataset-level facts: name, synthetic, trials, points, protocol, preset, sha256."""
    p = dataset.protocol
    return {
        "name": dataset.name,
        "path": str(dataset.path) if dataset.path else None,
        "synthetic": dataset.synthetic,
        "trials": len(dataset.trials),
        "points": dataset.n_points,
        "protocol": {"t_on": p.t_on, "t_off": p.t_off, "t_end": p.t_end},
        "trial_protocols": len(dataset.metadata.trial_protocols),
        "preset": dataset.preset,
        "fixed_parameters": len(dataset.fixed_parameters),
        "truth": dataset.truth.combination if dataset.truth else None,
        "sha256": dataset.sha256(),
    }


def summary_line(dataset: Dataset) -> str:
    """``OK <name>: 8 trials, 12008 points, l_MTC 52.3..67.7 mm, ...`` (one line)."""
    ls = [t.l_mtc * 1000 for t in dataset.trials]
    p = dataset.protocol
    kind = "synthetic" if dataset.synthetic else "measured"
    return (f"OK {dataset.name} ({kind}): {len(ls)} trials, {dataset.n_points} points, "
            f"l_MTC {min(ls):.5g}..{max(ls):.5g} mm, protocol on {p.t_on:g} s / off "
            f"{p.t_off:g} s / end {p.t_end:g} s"
            + (f" ({len(dataset.metadata.trial_protocols)} trials with their own)"
               if dataset.metadata.trial_protocols else "")
            + f", preset {dataset.preset or '-'}, "
            f"{len(dataset.fixed_parameters)} fixed parameters, sha256 {dataset.sha256()[:12]}")
