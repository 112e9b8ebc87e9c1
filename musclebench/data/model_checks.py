"""Checks of a dataset against the registered sub-models: where a dataset meets the model.

:func:`musclebench.data.load_dataset` checks the format only and needs no plugins. What needs
them is checked here, by :func:`check_dataset`, which ``musclebench datasets check``,
``datasets new`` and every comparison (:func:`musclebench.comparison.compare`, so also
``profile`` and ``recover``) run before they use a dataset:

- every name in ``[fixed_parameters]``, ``[truth.parameters]`` and ``[fit_bounds]`` is a
  parameter of some registered combination, and its value (range) lies within that
  parameter's bounds;
- ``preset`` names a registered parameter preset, ``truth.combination`` registered sub-models;
- the lengths and forces are plausible for the reference model
  (:mod:`musclebench.data.plausibility`: forces in mN, lengths in mm, ...).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

from ..errors import DatasetError, DatasetWarning, MusclebenchError
from .schema import TOML_NAME, is_number

__all__ = ["DatasetCheck", "check_dataset", "require_consistent", "load_checked",
           "name_problems", "known_parameters", "unfitted_ranges"]


@dataclass
class DatasetCheck:
    """The problems :func:`check_dataset` found (each names its file and field)."""

    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors


def known_parameters(registry=None, combos: Sequence = ()) -> dict[str, list[tuple[float, float]]]:
    """Qualified names of every parameter of every combination of ``registry`` (the installed
    plugins by default) and of ``combos`` → the bounds they have there."""
    from ..registry import combinations

    out: dict[str, list[tuple[float, float]]] = {}
    for comb in list(combinations(registry)) + list(combos):
        for name, sp in comb.specs().items():
            b = (sp.lower, sp.upper)
            if b not in out.setdefault(name, []):
                out[name].append(b)
    return out


def name_problems(raw: Mapping[str, Any], registry=None, combos: Sequence = (),
                  where: str = TOML_NAME) -> list[str]:
    """Problems of the parameter names and values, the preset and ``truth.combination`` of
    ``dataset.toml`` content (a parsed mapping, valid or not: each well-formed part is checked)
    against the sub-models of ``registry`` and ``combos``."""
    problems: list[str] = []
    known = known_parameters(registry, combos)
    truth = raw.get("truth") if isinstance(raw.get("truth"), Mapping) else {}
    for fld, values in (("fixed_parameters", raw.get("fixed_parameters")),
                        ("truth.parameters", truth.get("parameters"))):
        if not isinstance(values, Mapping):
            continue
        for name, v in values.items():
            if name not in known:
                problems.append(
                    f"{where} field '{fld}': unknown parameter {name!r} (qualified names like "
                    f"'ce.F_max', 'series.l_SEE0'; known: {', '.join(sorted(known))})")
            elif is_number(v) and not any(lo <= v <= hi for lo, hi in known[name]):
                lo, hi = known[name][0]
                problems.append(f"{where} field '{fld}': {name} = {v!r} is outside its "
                                f"bounds [{lo:g}, {hi:g}]")
    ranges = raw.get("fit_bounds")
    if isinstance(ranges, Mapping):
        for name, v in ranges.items():
            if name not in known:
                problems.append(f"{where} field 'fit_bounds': unknown parameter {name!r}")
            elif (isinstance(v, (list, tuple)) and len(v) == 2 and all(is_number(x) for x in v)
                  and not any(lo <= v[0] < v[1] <= hi for lo, hi in known[name])):
                lo, hi = known[name][0]
                problems.append(f"{where} field 'fit_bounds': {name} = [{v[0]:g}, {v[1]:g}] "
                                f"is not within its bounds [{lo:g}, {hi:g}]")
    preset = raw.get("preset")
    if isinstance(preset, str):
        from ..registry import get_registry

        presets = (registry or get_registry()).presets
        if preset not in presets:
            problems.append(f"{where} field 'preset': no registered parameter preset "
                            f"{preset!r} (available: {', '.join(sorted(presets)) or 'none'})")
    comb = truth.get("combination")
    if isinstance(comb, str) and comb not in {c.name for c in combos}:
        parts = comb.split("/")
        if len(parts) != 3:
            problems.append(f"{where} field 'truth.combination': {comb!r} is not "
                            "'activation/eccentric/series'")
        else:
            from ..registry import combination

            try:
                combination(*parts, registry=registry)
            except MusclebenchError as exc:
                problems.append(f"{where} field 'truth.combination': {exc}")
    return problems


def check_dataset(dataset, registry=None, combos: Sequence = ()) -> DatasetCheck:
    """Check a loaded ``dataset`` against the sub-models of ``registry`` (and ``combos``, e.g.
    those of a run built from another registry); see the module docstring."""
    from .plausibility import model_plausibility, reference_model

    meta = dataset.metadata
    out = DatasetCheck(name_problems(meta.to_toml_dict(), registry, combos))
    if not out.errors:  # the model checks need valid names
        out.errors, out.warnings = model_plausibility(meta, dataset.trials,
                                                      reference_model(meta, registry))
    return out


def unfitted_ranges(meta, registry=None, combos: Sequence = ()) -> list[str]:
    """Warnings for the dataset's author (``datasets check``, ``datasets new``): ``[fit_bounds]``
    ranges on parameters no sub-model fits by default apply only in a run that fits them
    (``--fit``); a run fitting the defaults refuses them."""
    from ..registry import combinations

    if not meta.fit_bounds:
        return []
    fitted = {n for c in list(combinations(registry)) + list(combos)
              for n in c.fitted_by_default()}
    return [f"{TOML_NAME} field 'fit_bounds': no sub-model fits {name} by default; the range "
            "applies only in a run that names it in --fit (a run fitting the defaults refuses "
            "it)" for name in meta.fit_bounds if name not in fitted]


def load_checked(path, registry=None):
    """:func:`~musclebench.data.load_dataset` and :func:`check_dataset` at once, every problem
    of both in one :class:`~musclebench.errors.DatasetError` (what ``musclebench datasets
    check`` runs): when the files cannot be loaded, the names in ``dataset.toml`` are still
    checked, as far as it can be parsed."""
    import tomllib
    from pathlib import Path

    from .dataset import load_dataset

    try:
        dataset = load_dataset(path)
    except DatasetError as exc:
        toml = Path(path) if Path(path).name == TOML_NAME else Path(path) / TOML_NAME
        try:
            raw = tomllib.loads(toml.read_text(encoding="utf-8-sig"))
        except (OSError, ValueError, RecursionError):
            raise exc from None
        extra = [p for p in name_problems(raw, registry) if p not in exc.problems]
        if not extra:
            raise
        raise DatasetError(list(exc.problems) + extra, exc.path) from None
    require_consistent(dataset, registry, path=dataset.path)
    for w in unfitted_ranges(dataset.metadata, registry):
        warnings.warn(f"dataset {dataset.path}: {w}", DatasetWarning, stacklevel=2)
    return dataset


def require_consistent(dataset, registry=None, combos: Sequence = (),
                       path: Optional[object] = None) -> None:
    """:func:`check_dataset`; raise :class:`~musclebench.errors.DatasetError` with every error,
    issue the warnings as :class:`~musclebench.errors.DatasetWarning`."""
    found = check_dataset(dataset, registry, combos)
    where = path if path is not None else (dataset.path or dataset.name)
    for w in found.warnings:
        warnings.warn(f"dataset {where}: {w}", DatasetWarning, stacklevel=3)
    if found.errors:
        raise DatasetError(found.errors, where)
