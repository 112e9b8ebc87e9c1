"""Analyses built on the simulator (docs/model.md §8 and issue 5).

- :mod:`~musclebench.analyses.sensitivity`: relative local sensitivities S_p(t) of F_MTC.
- :mod:`~musclebench.analyses.emd`: electromechanical delay from force alone and from fits.
- :mod:`~musclebench.analyses.design`: isometric protocols that carry most information about
  one parameter (expected standard errors from the Fisher information).
- :mod:`~musclebench.analyses.velocities`: peak CE velocities as % of v_max.

Shared helpers here: the eight piglet MTC lengths, reading a dataset into (lengths, protocol,
parameters) and reading fitted values from a JSON file.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

from ..errors import MusclebenchError, ParameterError

#: MTC lengths [m] of the eight piglet ICEs (docs/model.md §7).
PIGLET_LENGTHS = (0.0523, 0.0541, 0.0560, 0.0578, 0.0615, 0.0633, 0.0664, 0.0677)

#: The combination of the paper's reference results (docs/model.md §8).
DEFAULT_COMBINATION = ("hatze", "haeufle2014", "haeufle2014")

__all__ = ["PIGLET_LENGTHS", "DEFAULT_COMBINATION", "FitValues", "load_fit_values",
           "switching_from_values", "trial_label"]


def trial_label(l_mtc: float) -> str:
    """A short trial label from an MTC length: ``"L52.3"`` (mm)."""
    return f"L{l_mtc * 1e3:.1f}"


@dataclass(frozen=True)
class FitValues:
    """Fitted values read from a JSON file.

    Attributes
    ----------
    values
        Qualified parameter names (``ce.A_rel0``) and switching times
        (``switch.<trial_id>.t_on`` / ``.t_off``) to values.
    combination
        ``activation/eccentric/series`` if the file names it, else ``None``.
    source
        The file.
    """

    values: Mapping[str, float]
    combination: Optional[str] = None
    source: Optional[str] = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def parameters(self) -> dict[str, float]:
        """The model parameters only (no switching times)."""
        return {k: v for k, v in self.values.items() if not k.startswith("switch.")}


def _combination_name(obj: Any) -> Optional[str]:
    if not isinstance(obj, Mapping):
        return None
    c = obj.get("combination")
    if isinstance(c, str):
        return c
    if isinstance(c, Mapping):
        parts = [c.get(r) for r in ("activation", "eccentric", "series")]
        if all(isinstance(p, str) for p in parts):
            return "/".join(parts)  # type: ignore[arg-type]
        if isinstance(c.get("name"), str):
            return c["name"]
    if isinstance(c, (list, tuple)) and len(c) == 3 and all(isinstance(p, str) for p in c):
        return "/".join(c)
    return None


def load_fit_values(path: str | Path) -> FitValues:
    """Read fitted values from a JSON file.

    Accepted layouts (first match wins): a FitResult-like object ``{"values": {...}}`` (e.g.
    ``compare --output DIR``'s ``fits/<combination>.json``); the comparison's
    ``ranking.json`` (``{"ranking": [...], "fits": {name: FitResult}}``: the best-ranked
    successful fit), or its directory; ``{"best": {"values": {...}}}`` or
    ``{"ranking"|"rows"|"results": [{...}, ...]}`` (the first entry with values); or a flat
    ``{qualified name: value}`` mapping. The combination is read from a ``"combination"`` key
    next to the values when present.
    """
    path = Path(path)
    if path.is_dir() and (path / "ranking.json").is_file():
        path = path / "ranking.json"
    from ..data.dataset import read_input

    try:
        doc = json.loads(read_input(path, f"fit result {path}").decode("utf-8"))
    except FileNotFoundError:
        raise MusclebenchError(f"fit result {path}: no such file") from None
    except RecursionError:
        raise MusclebenchError(f"fit result {path}: JSON nested too deeply") from None
    except (OSError, ValueError) as exc:
        msg = str(exc) if str(exc).startswith("fit result") else f"fit result {path}: not " \
            f"readable JSON ({exc})"
        raise MusclebenchError(msg) from None

    candidates: list[Any] = []
    if isinstance(doc, Mapping):
        candidates.append(doc)
        # musclebench compare --output: ranking.json {"ranking": [...], "fits": {name: FitResult}}
        fits, ranking = doc.get("fits"), doc.get("ranking")
        if isinstance(fits, Mapping) and fits:
            best = None
            if isinstance(ranking, list):
                for row in ranking:
                    if isinstance(row, Mapping) and row.get("status", "ok") == "ok" \
                            and row.get("combination") in fits:
                        best = row["combination"]
                        break
            if best is None:
                best = next(iter(fits))
            if isinstance(fits[best], Mapping):
                candidates.append({"combination": best, **fits[best]})
        for key in ("best", "fit", "result"):
            if isinstance(doc.get(key), Mapping):
                candidates.append(doc[key])
        for key in ("ranking", "rows", "results", "fits"):
            seq = doc.get(key)
            if isinstance(seq, list) and seq and isinstance(seq[0], Mapping):
                candidates.append(seq[0])
                if isinstance(seq[0].get("fit"), Mapping):
                    candidates.append(seq[0]["fit"])
    for cand in candidates:
        vals = cand.get("values")
        if isinstance(vals, Mapping) and vals:
            out = _numeric(vals, path)
            name = _combination_name(cand) or _combination_name(doc)
            return FitValues(out, name, str(path), {k: v for k, v in cand.items()
                                                    if k != "values"})
    if isinstance(doc, Mapping) and doc and all(
            isinstance(k, str) and "." in k and isinstance(v, (int, float))
            for k, v in doc.items()):
        return FitValues(_numeric(doc, path), None, str(path))
    raise MusclebenchError(
        f"fit result {path}: found no fitted values (expected a 'values' mapping of qualified "
        "names, as written by 'musclebench compare --output')"
    )


def _numeric(vals: Mapping[str, Any], path: Path) -> dict[str, float]:
    out = {}
    for k, v in vals.items():
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise ParameterError(f"fit result {path}: {k} = {v!r} is not a number") from None
        if not math.isfinite(f):
            raise ParameterError(f"fit result {path}: {k} = {v!r} is not finite")
        out[str(k)] = f
    return out


def switching_from_values(values: Mapping[str, float], trial_id: str) -> dict[str, float]:
    """``{"t_on": ..., "t_off": ...}`` fitted for one trial (keys missing if not fitted).

    Accepts per-trial names ``switch.<trial_id>.t_on`` and shared names ``switch.t_on``.
    """
    out = {}
    for which in ("t_on", "t_off"):
        for key in (f"switch.{trial_id}.{which}", f"switch.{which}"):
            if key in values:
                out[which] = float(values[key])
                break
    return out


def dataset_setup(dataset: Any) -> dict[str, Any]:
    """What an analysis needs from a :class:`musclebench.Dataset`.

    Returns ``{"lengths": [...], "trial_ids": [...], "protocol": Protocol, "preset": name,
    "fixed": {qualified: value}}``.
    """
    trials = list(dataset.trials)
    return {
        "lengths": [float(t.l_mtc) for t in trials],
        "trial_ids": [str(t.id) for t in trials],
        "protocol": dataset.protocol,
        "preset": getattr(dataset, "preset", None),
        "fixed": dict(getattr(dataset, "fixed_parameters", None) or {}),
    }


def resolve_parameters(comb: Any, preset: Any, values: Optional[Mapping[str, float]] = None,
                       fixed: Optional[Mapping[str, float]] = None):
    """Preset, then dataset-fixed values, then given values, keeping only names the
    combination has (a fit of another combination may carry other names)."""
    known = set(comb.specs())
    merged: dict[str, float] = {}
    for src in (fixed or {}, values or {}):
        merged.update({k: float(v) for k, v in src.items() if k in known})
    return comb.parameters(preset, merged)


def parse_lengths(text: Optional[Sequence[str] | str]) -> Optional[list[float]]:
    """``"0.0523,0.0541"`` or a list of such strings → lengths in metres."""
    if text is None:
        return None
    items = [text] if isinstance(text, str) else list(text)
    out: list[float] = []
    for item in items:
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            try:
                v = float(part)
            except ValueError:
                raise ParameterError(f"--l-mtc {part!r} is not a length in metres") from None
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"--l-mtc {part!r} must be a positive length in metres")
            out.append(v)
    return out or None
