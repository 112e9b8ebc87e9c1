"""Analyses built on the simulator (docs/analyses.md; reference values in docs/model.md §8).

- :mod:`~musclebench.analyses.sensitivity`: relative local sensitivities S_p(t) of F_MTC.
- :mod:`~musclebench.analyses.emd`: electromechanical delay from force alone and from fits.
- :mod:`~musclebench.analyses.design`: isometric protocols that carry most information about
  one parameter (expected standard errors from the Fisher information).
- :mod:`~musclebench.analyses.velocities`: peak CE velocities as % of v_max.
- :mod:`~musclebench.analyses.refit`: the comparison's fitter on in-memory trials from a given
  point (design verification, EMD's model-based switching times).

Shared helpers here: the eight piglet MTC lengths, reading a dataset into (lengths, protocol,
parameters) and reading fitted values from a JSON file.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

from ..data.literature import PIGLET_SIM_LENGTHS as PIGLET_LENGTHS
from ..data.literature import REFERENCE_COMBINATION as DEFAULT_COMBINATION
from ..errors import MusclebenchError, ParameterError

__all__ = ["PIGLET_LENGTHS", "DEFAULT_COMBINATION", "FitValues", "load_fit_values",
           "switching_from_values", "trial_label"]


def trial_label(l_mtc: float) -> str:
    """A short trial label from an MTC length: ``"L52.3"`` (mm)."""
    return f"L{l_mtc * 1e3:.1f}"


@dataclass(frozen=True)
class FitValues:
    """Fitted values read from a JSON file by :func:`load_fit_values`.

    Attributes
    ----------
    values
        Qualified parameter names (``ce.A_rel0``) and switching times
        (``switch.<trial_id>.t_on`` / ``.t_off``) to values.
    combination
        ``activation/eccentric/series`` of the fit.
    source
        The file.
    result
        The :class:`~musclebench.fit.optimise.FitResult` the values come from.
    """

    values: Mapping[str, float]
    combination: Optional[str] = None
    source: Optional[str] = None
    result: Any = None

    def parameters(self) -> dict[str, float]:
        """The model parameters only (no switching times)."""
        return {k: v for k, v in self.values.items() if not k.startswith("switch.")}


#: The layouts :func:`load_fit_values` reads, for its error message.
FIT_LAYOUTS = ("fits/<combination>.json of 'musclebench compare --output' (a \"result\")",
               "its ranking.json (\"ranking\" and \"fits\"), or the output directory",
               "profile.json of 'musclebench profile --output' (a \"fit\")",
               "a FitResult.to_dict()")


def load_fit_values(path: str | Path) -> FitValues:
    """Read the values of one successful fit from a JSON file musclebench wrote.

    The layout is told by its keys, and the fit in it is read by the strict
    :meth:`musclebench.fit.optimise.FitResult.from_dict`:

    - ``{"result": FitResult, "fingerprint": ...}``: a ``fits/<combination>.json`` of
      ``musclebench compare --output DIR`` (``musclebench profile --output`` saves its fit the
      same way);
    - ``{"ranking": [rows], "fits": {name: FitResult}, ...}``: ``DIR/ranking.json``, or ``DIR``
      itself: the best-ranked successful fit (as :attr:`musclebench.comparison.Ranking.best`);
    - ``{"analysis": "profile likelihood", "fit": FitResult, ...}``: ``profile.json`` of
      ``musclebench profile --output``;
    - a ``FitResult.to_dict()`` itself.

    Raises
    ------
    MusclebenchError
        Naming the file: not readable JSON, another layout, a fit that is not a FitResult, or
        a failed fit.
    ParameterError
        If a fitted value is not a finite number.
    """
    path = Path(path)
    if path.is_dir():
        if not (path / "ranking.json").is_file():
            raise MusclebenchError(f"fit result {path}: a directory without ranking.json "
                                   "(expected the output directory of 'musclebench compare')")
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

    if not isinstance(doc, Mapping):
        blob, where = None, ""
    elif isinstance(doc.get("ranking"), list) and isinstance(doc.get("fits"), Mapping):
        blob, where = _best_ranked(doc, path)
    elif "result" in doc:
        blob, where = doc["result"], "[\"result\"]"
    elif doc.get("analysis") == "profile likelihood" and "fit" in doc:
        blob, where = doc["fit"], "[\"fit\"]"
    elif {"combination", "key", "status"} <= set(doc):
        blob, where = doc, ""
    else:
        blob, where = None, ""
    if blob is None:
        raise MusclebenchError(f"fit result {path}: not a layout musclebench writes (expected "
                               + "; ".join(FIT_LAYOUTS) + ")")
    result = _fit_result(blob, f"{path}{where}")
    if not result.ok:
        raise MusclebenchError(f"fit result {path}{where}: the fit of {result.combination} "
                               f"failed ({result.message or 'no message'})")
    values = _numeric(result.values, path)
    _check_switching_order(values, f"fit result {path}{where}")
    return FitValues(values, result.combination, str(path), result)


def _check_switching_order(values: Mapping[str, float], where: str) -> None:
    """Refuse fitted switching times that cross (t_on after t_off of the same trial): no
    stimulation has them, and an analysis reading them would report a meaningless delay."""
    for key, on in values.items():
        if not (key.startswith("switch.") and key.endswith(".t_on")):
            continue
        off_key = key[: -len(".t_on")] + ".t_off"
        if off_key in values and on > values[off_key]:
            raise ParameterError(f"{where}: {key} = {on:.6g} s is after {off_key} = "
                                 f"{values[off_key]:.6g} s (switching times that cross; a "
                                 "fit of this musclebench keeps t_on <= t_off, refit it)")


def _best_ranked(doc: Mapping[str, Any], path: Path) -> tuple[Any, str]:
    """The fit of the best successful row of a ranking.json by the ranking's criterion: the
    lowest ``aic_eff`` when every successful row has one (also in a file of an earlier version
    that ordered its rows by the naive AIC), else the first successful row."""
    fits = doc["fits"]
    ok = [r for r in doc["ranking"] if isinstance(r, Mapping) and r.get("status") == "ok"]
    if not ok:
        raise MusclebenchError(f"fit result {path}: the ranking has no successful fit")
    row = ok[0]
    if all(isinstance(r.get("aic_eff"), (int, float)) for r in ok):
        row = min(ok, key=lambda r: r["aic_eff"])  # ties: the first (min keeps it)
    name = row.get("combination")
    if name not in fits:
        raise MusclebenchError(f"fit result {path}: the ranking names {name!r}, which "
                               "is not among its \"fits\"")
    return fits[name], f"[\"fits\"][{name!r}]"


def _fit_result(blob: Any, where: str):
    """``FitResult.from_dict(blob)``, its errors naming ``where``."""
    from ..fit.optimise import FitResult

    if not isinstance(blob, Mapping):
        raise MusclebenchError(f"fit result {where}: expected a FitResult object, got "
                               f"{type(blob).__name__}")
    try:
        result = FitResult.from_dict(dict(blob))
    except KeyError as exc:
        raise MusclebenchError(f"fit result {where}: not a FitResult (no {exc})") from None
    except (TypeError, ValueError) as exc:
        raise MusclebenchError(f"fit result {where}: not a FitResult ({exc})") from None
    if not isinstance(result.values, Mapping):
        raise MusclebenchError(f"fit result {where}: \"values\" is not a mapping")
    return result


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
