"""Checks around the comparison engine (kept apart from :mod:`musclebench.comparison`).

- :func:`code_identity`: the code of a combination's sub-models (class, distribution, version,
  source hash), part of the fingerprint of a saved fit;
- :func:`origin`: which third-party plugins a failing combination uses;
- :func:`well_formed`: whether a fit read back from ``fits/`` has the right field types;
- :func:`switch_names`: the switching-time parameters ``--fit`` may name;
- :func:`check_fit_setup`: refuse, before any fit, what every fit would fail on or ignore:
  ``--fit`` of a product pair or of a held parameter, ``--switching shared`` with trials of
  their own protocol, a ``--bounds``/``[fit_bounds]`` range on a parameter no fit varies;
- :func:`check_foreign`: refuse or clear another dataset's results in an output directory.
"""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence

from .errors import FitError
from .fit.optimise import CRITERIA, STOPS

if TYPE_CHECKING:
    from .fit.optimise import FitResult
    from .model.combination import Combination


def origin(comb: Combination) -> str:
    """`` (sub-models from: eccentric 'x' of dist 1.0, ...)`` for the non-built-in roles."""
    try:
        parts = []
        for role in ("activation", "eccentric", "series"):
            sub = comb.submodel(role)
            _, dist, version, _ = class_identity(type(sub))
            if dist != "musclebench":
                parts.append(f"{role} {sub.name!r} from {dist or type(sub).__module__}"
                             + (f" {version}" if version else ""))
        return f" (third-party sub-models: {', '.join(parts)})" if parts else ""
    except Exception:  # noqa: BLE001 - a best-effort hint
        return ""


_CODE_IDS: dict[type, list[Any]] = {}


def class_identity(cls: type) -> list[Any]:
    """[module.qualname, distribution, version, sha256 of the defining module's source]."""
    if cls in _CODE_IDS:
        return _CODE_IDS[cls]
    import importlib.metadata as md
    import inspect
    import sys

    module = sys.modules.get(cls.__module__)
    digest = None
    try:
        src = inspect.getsourcefile(cls) or (module.__file__ if module else None)
        if src:
            digest = hashlib.sha256(Path(src).read_bytes()).hexdigest()
    except (OSError, TypeError):
        pass
    if digest is None:
        try:
            digest = hashlib.sha256(inspect.getsource(cls).encode()).hexdigest()
        except (OSError, TypeError):
            digest = None
    dist = version = None
    try:
        top = cls.__module__.split(".")[0]
        names = md.packages_distributions().get(top) or []
        if names:
            dist = names[0]
            version = md.version(dist)
    except Exception:  # noqa: BLE001 - metadata is best effort
        pass
    ident = [f"{cls.__module__}.{cls.__qualname__}", dist, version, digest]
    _CODE_IDS[cls] = ident
    return ident


def code_identity(comb: Combination) -> dict[str, list[Any]]:
    """Per role: the sub-model's class, distribution, version and source hash, so that a
    changed plugin law invalidates fits saved with the old one."""
    out: dict[str, list[Any]] = {}
    for role in ("activation", "eccentric", "series"):
        sub = comb.submodel(role)
        out[role] = class_identity(type(sub))
        params = getattr(sub, "Parameters", None)
        if isinstance(params, type):
            out[role + ".parameters"] = class_identity(params)
    return out


def _is_num(x: Any, allow_nan: bool = True) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and (
        allow_nan or math.isfinite(x))


def well_formed(res: FitResult, comb: Combination) -> bool:
    """Whether a fit read back from a file has the right field types (else it is refitted)."""
    try:
        ok = (res.combination == comb.name and tuple(res.key) == tuple(comb.key)
              and res.status in ("ok", "failed") and isinstance(res.message, str)
              and isinstance(res.values, dict) and isinstance(res.free, list)
              and isinstance(res.stderr, dict)
              and all(isinstance(k, str) and _is_num(v) for k, v in res.values.items())
              and all(isinstance(n, str) and n in res.values for n in res.free)
              and all(v is None or _is_num(v) for v in res.stderr.values())
              and isinstance(res.stderr_naive, dict)
              and all(v is None or _is_num(v) for v in res.stderr_naive.values())
              and _is_num(res.stderr_n_eff)
              and all(isinstance(c, tuple) and len(c) == 3 and _is_num(c[2])
                      for c in res.correlated)
              and _is_num(res.sse) and all(_is_num(x) for x in res.start_sse)
              and all(isinstance(getattr(res, f), int) and not isinstance(getattr(res, f), bool)
                      and getattr(res, f) >= 0
                      for f in ("n_points", "k", "n_starts", "n_best", "n_rejected", "n_extra_drawn",
                                "nfev"))
              and isinstance(res.start_stops, list)
              and all(x in STOPS for x in res.start_stops)
              and len(res.start_stops) in (0, len(res.start_sse))
              and isinstance(res.start_criteria, list)
              and all(x in CRITERIA for x in res.start_criteria)
              and len(res.start_criteria) in (0, len(res.start_sse))
              and isinstance(res.at_bound, dict)
              and all(n in res.free and b in ("lower", "upper") for n, b in res.at_bound.items())
              and isinstance(res.residual_rho, dict)
              and all(isinstance(k, str) and _is_num(v) for k, v in res.residual_rho.items())
              and _is_num(res.n_eff)
              and _is_num(res.seconds))
        if ok and res.status == "ok":
            ok = math.isfinite(res.sse) and res.sse >= 0 and res.n_points > 0
        return bool(ok)
    except Exception:  # noqa: BLE001
        return False


def switch_names(dataset, switching: str) -> set[str]:
    """Qualified names of the switching-time parameters ``--fit`` may name."""
    if switching == "shared":
        return {"switch.t_on", "switch.t_off"}
    if switching == "per-trial":
        return {f"switch.{t.id}.{k}" for t in dataset.trials for k in ("t_on", "t_off")}
    return set()


def check_fit_setup(dataset, combos: Sequence[Combination], fit: Optional[Sequence[str]],
                    fix: Optional[Mapping[str, float]],
                    bounds: Optional[Mapping[str, tuple[float, float]]],
                    switching: str = "per-trial", weighting: str = "trial",
                    window: tuple[float, float] = (0.05, 0.05)) -> None:
    """Refuse, before any fit, what would fail every fit or be accepted and ignored:

    - a ``--fit`` name also held by ``--fix``/``--set``, or two ``--fit`` names that enter a
      combination only as a product (its exclusive groups);
    - an unknown ``switching`` or ``weighting``, a ``window`` that is not two finite
      numbers ≥ 0 (> 0 unless switching is ``"fixed"``), ``--switching shared`` when trials
      have stimulation protocols of their own;
    - a ``--bounds`` range on a switching time (their range is ``--window``), on an unknown
      name, outside the parameter's bounds, or on a parameter none of ``combos`` varies (held
      fixed by the dataset or by ``--fix``, or fitted neither by default nor by ``--fit``);
    - the same for a range of the dataset's ``[fit_bounds]`` when the run fits the defaults.

    Raises :class:`FitError` saying why and what to do."""
    from .fit.problem import SWITCHING_MODES, WEIGHTINGS, fitted_model_names

    if switching not in SWITCHING_MODES:
        raise FitError(f"--switching {switching!r}: expected one of {', '.join(SWITCHING_MODES)}")
    if weighting not in WEIGHTINGS:
        raise FitError(f"--weighting {weighting!r}: expected one of {', '.join(WEIGHTINGS)}")
    if not (len(window) == 2 and all(math.isfinite(w) and w >= 0 for w in window)
            and (switching == "fixed" or all(w > 0 for w in window))):
        raise FitError(f"--window {' '.join(map(str, window))}: two finite times [s] >= 0, "
                       "both > 0 when switching times are fitted")
    fix = dict(fix or {})
    fixed = dict(getattr(dataset, "fixed_parameters", None) or {})
    both = [n for n in fit or () if n in fix]
    if both:
        raise FitError(f"--fit {both[0]}: {both[0]} is also held by --fix/--set (= "
                       f"{fix[both[0]]:g}); a parameter is fitted or held, not both: drop one")
    if fit is not None:
        for c in combos:
            names = fitted_model_names(c, fixed, fit, fix)
            for group in c.exclusive_groups():
                pair = [n for n in group if n in names]
                if len(pair) > 1:
                    raise FitError(f"--fit: {' and '.join(pair)} enter the model only as a "
                                   "product and cannot be fitted together; fit one of them")
    if switching == "shared" and dataset.trials:
        from .forward import TrialSetup, switching_parameters

        setups = [TrialSetup(t.id, t.l_mtc, t.time, dataset.trial_protocol(t.id))
                  for t in dataset.trials]
        switching_parameters(setups, "shared", window)  # raises if protocols differ
    bounds = dict(bounds or {})
    switch = [n for n in bounds if n.startswith("switch.")]
    if switch:
        raise FitError(f"--bounds {switch[0]}: switching times are not bounded by --bounds: "
                       "each is fitted within --window BEFORE AFTER [s] around its nominal "
                       "time (docs/fitting.md, Switching times)")
    known = set().union(*(c.specs() for c in combos))
    unknown = [n for n in bounds if n not in known]
    if unknown:
        raise FitError(f"--bounds: no combination has parameter(s) {', '.join(unknown)}")
    for c in combos:  # a range outside the bounds: one clear error, not every fit failed
        specs = c.specs()
        for n, (lo, hi) in bounds.items():
            if n in specs and not (specs[n].lower <= lo < hi <= specs[n].upper):
                raise FitError(f"--bounds {n}={lo:g},{hi:g}: must satisfy "
                               f"{specs[n].lower:g} <= lower < upper <= {specs[n].upper:g}")
    free = set().union(*(fitted_model_names(c, fixed, fit, fix) for c in combos))

    def why(name: str) -> str:
        defaults = list(dict.fromkeys(n for c in combos
                                      for n in fitted_model_names(c, fixed, None, fix)))
        to_fit = (f"to fit it, name it in --fit together with the other parameters to fit "
                  f"(--fit replaces the defaults): --fit {' '.join([name] + defaults)} "
                  "(docs/fitting.md)")
        if name in fix:
            return (f"{name} is held by --fix/--set (= {fix[name]:g}); a fit range applies "
                    "only to a fitted parameter: drop one of them")
        if name in fixed and (fit is None or name not in fit):
            return (f"{name} is held fixed by dataset.toml [fixed_parameters] (= "
                    f"{fixed[name]:g}), so no fit varies it; {to_fit}")
        if fit is not None:
            return f"{name} is not among the --fit parameters; to fit it, add it to --fit"
        return f"no compared combination fits {name} by default; {to_fit}"

    for name, (lo, hi) in bounds.items():
        if name not in free:
            raise FitError(f"--bounds {name}={lo:g},{hi:g}: {why(name)}")
    for name, (lo, hi) in (getattr(dataset, "fit_bounds", None) or {}).items():
        if (name in bounds or name in free or name not in known or fit is not None
                or name in fix):  # the run's range wins; another sub-model's; the run's choice
            continue
        raise FitError(f"dataset.toml [fit_bounds] {name} = [{lo:g}, {hi:g}]: {why(name)}, or "
                       "remove the range")


#: What ``compare --output DIR`` writes; only these are cleared for another dataset.
OUTPUT_FILES = ("ranking.csv", "ranking.json", "parameters.csv", "report.md")


def check_foreign(out: Path, dataset, dataset_hash: str, resume: bool) -> None:
    """Results of another dataset in ``out``: refuse to resume there, else clear them."""
    import sys

    owner = None
    for probe in [out / "ranking.json"] + sorted((out / "fits").glob("*.json"))[:1]:
        try:
            blob = json.loads(probe.read_text())
        except (OSError, ValueError, RecursionError):
            continue
        if isinstance(blob, dict) and isinstance(blob.get("dataset"), dict):
            owner = blob["dataset"]
            break
        if isinstance(blob, dict) and isinstance(blob.get("dataset_sha256"), str):
            owner = {"sha256": blob["dataset_sha256"], "name": blob.get("dataset_name")}
            break
    if owner is None or owner.get("sha256") == dataset_hash:
        return
    from .files import printable

    other = printable(owner.get("name") or "?")
    if resume:
        raise FitError(
            f"--output {out}: holds results of another dataset ({other}, sha256 "
            f"{str(owner.get('sha256'))[:12]}), not of {printable(dataset.name)} "
            f"({dataset_hash[:12]}); --resume would mix them. Use another directory, or run "
            "without --resume to replace them")
    removed = 0
    for name in OUTPUT_FILES:
        try:
            (out / name).unlink()
            removed += 1
        except FileNotFoundError:
            pass
    for sub, pattern in (("fits", "*.json"), ("figures", "*.png")):
        for f in (out / sub).glob(pattern):
            f.unlink()
            removed += 1
    print(f"musclebench: warning: --output {out}: removed {removed} result files of another "
          f"dataset ({other}, sha256 {str(owner.get('sha256'))[:12]})", file=sys.stderr)
