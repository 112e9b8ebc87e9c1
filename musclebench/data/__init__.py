"""ICE datasets: format, loading with validation, importers, synthetic data, listing, plots.

Modules, one job each:

- :mod:`~musclebench.data.schema`: the ``dataset.toml`` metadata models and plausibility limits
- :mod:`~musclebench.data.trials_csv`: reading, checking and writing ``trials.csv``
- :mod:`~musclebench.data.tomlwriter`: the tiny TOML writer
- :mod:`~musclebench.data.dataset`: :class:`Trial`, :class:`Dataset`, :func:`load_dataset`,
  :func:`write_dataset`
- :mod:`~musclebench.data.importers`: Günther et al. 2007 piglet and Herzog & Leonard 2002 cat
- :mod:`~musclebench.data.synthetic`: simulated datasets with known truth (the embedded default)
- :mod:`~musclebench.data.summary`: one row per trial for listings
- :mod:`~musclebench.data.plot`: figures of the trials
"""
from __future__ import annotations

from .dataset import Dataset, Trial, load_dataset, write_dataset
from .schema import DatasetMetadata, Truth

__all__ = ["Dataset", "Trial", "DatasetMetadata", "Truth", "load_dataset", "write_dataset",
           "default_dataset_path"]


def default_dataset_path():
    """Path of the embedded default dataset ``datasets/piglet`` in a source checkout.

    Returns ``None`` if it is not there (e.g. an installed wheel without the data directory).
    """
    from pathlib import Path

    p = Path(__file__).resolve().parents[2] / "datasets" / "piglet"
    return p if (p / "dataset.toml").is_file() else None
