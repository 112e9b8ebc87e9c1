"""Result files of a model recovery: ``recovery.json`` (everything, with provenance),
``confusion.csv`` (the matrix, one row per generating combination) and
``figures/confusion.png``."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from ..recovery import RecoveryResult
from .figures import pyplot, save
from ..files import atomic_write, format_csv, write_json
from ..provenance import provenance


def confusion_rows(result: RecoveryResult) -> list[dict[str, Any]]:
    m = result.matrix()
    return [dict({"generating": g}, **{c: int(m[i, j]) for j, c in enumerate(result.combinations)})
            for i, g in enumerate(result.generators)]


def confusion_figure(result: RecoveryResult):
    """The confusion matrix: fraction of each generator's replicates won by each combination."""
    plt = pyplot()
    m = result.matrix().astype(float)
    frac = m / m.sum(axis=1, keepdims=True).clip(min=1)
    n_g, n_c = m.shape
    fig, ax = plt.subplots(figsize=(1.0 + 0.55 * n_c, 1.2 + 0.4 * n_g))
    im = ax.imshow(frac, vmin=0, vmax=1, cmap="Blues")
    ax.set_xticks(range(n_c), result.combinations, rotation=60, ha="right")
    ax.set_yticks(range(n_g), result.generators)
    for i in range(n_g):
        for j in range(n_c):
            if m[i, j]:
                ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center", fontsize=7,
                        color="white" if frac[i, j] > 0.5 else "black")
    ax.set_xlabel("winner (corrected AIC)")
    ax.set_ylabel("generating combination")
    fig.colorbar(im, ax=ax, fraction=0.04, label="fraction of replicates")
    fig.tight_layout()
    return fig


def write_recovery_outputs(result: RecoveryResult, output, settings: dict) -> Path:
    """Write the result files to ``output``; returns the JSON path."""
    out = Path(output)
    path = out / "recovery.json"
    write_json(path, dict(result.to_dict(), provenance=provenance(settings)))
    atomic_write(out / "confusion.csv", format_csv(confusion_rows(result)))
    save(confusion_figure(result), out / "figures" / "confusion.png")
    return path
