"""The dataset format: metadata models of ``dataset.toml`` and the plausibility limits.

A dataset is a directory holding two plain-text files (see ``docs/datasets.md``):

- ``dataset.toml``: metadata, validated by :class:`DatasetMetadata` (extra fields forbidden);
- ``trials.csv``: long format, header exactly ``trial,l_mtc,time,force`` in m, s, N.

Both files are readable with the Python standard library alone (``tomllib``, ``csv``); this
module adds the checks of the format itself: types, units, protocols, switching times. What
needs the registered sub-models (parameter names and bounds, the preset, ``truth.combination``,
lengths and forces against the model) is checked where a dataset meets them:
:mod:`musclebench.data.model_checks`.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Optional

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

#: Format identifier written to (and accepted in) ``dataset.toml``.
FORMAT = "musclebench-dataset/1"
TOML_NAME = "dataset.toml"
CSV_NAME = "trials.csv"
CSV_HEADER = ("trial", "l_mtc", "time", "force")

#: Plausible MTC lengths [m]: 1 mm … 2 m.
L_MTC_MIN, L_MTC_MAX = 1e-3, 2.0
#: Plausible forces [N]: above 1e5 N is implausible for any single muscle.
FORCE_MAX = 1e5
#: Forces below −max(FORCE_NEG_ABS, FORCE_NEG_REL × peak force of the trial) are implausible
#: (a transducer offset or noise may dip a little below zero, a sign error does not).
FORCE_NEG_ABS, FORCE_NEG_REL = 1.0, 0.05
#: Fewest samples per trial.
MIN_POINTS = 10
#: Required units.
UNITS = {"time": "s", "force": "N", "length": "m"}


def _finite_values(v: dict[str, float]) -> dict[str, float]:
    """Reject NaN and infinite parameter values, naming the parameter."""
    for k, x in v.items():
        if not math.isfinite(x):
            raise ValueError(f"{k} = {x!r} is not a finite number")
    return v


class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)


class Units(_Strict):
    """Units of ``trials.csv``: SI only (s, N, m)."""

    time: str = "s"
    force: str = "N"
    length: str = "m"


class ProtocolSpec(_Strict):
    """Nominal stimulation protocol [s]: σ = 1 for t_on ≤ t < t_off; the trials end by t_end."""

    t_on: float = Field(allow_inf_nan=False)
    t_off: float = Field(allow_inf_nan=False)
    t_end: float = Field(allow_inf_nan=False)


class TrialProtocol(_Strict):
    """One trial's own protocol [s]: any of t_on, t_off, t_end in place of the dataset's."""

    t_on: Optional[float] = Field(default=None, allow_inf_nan=False)
    t_off: Optional[float] = Field(default=None, allow_inf_nan=False)
    t_end: Optional[float] = Field(default=None, allow_inf_nan=False)


class Switching(_Strict):
    """Switching times of one trial [s]."""

    t_on: float = Field(allow_inf_nan=False)
    t_off: float = Field(allow_inf_nan=False)


class Truth(_Strict):
    """What generated a synthetic dataset."""

    combination: str = Field(description="activation/eccentric/series, e.g. hatze/haeufle2014/haeufle2014")
    parameters: dict[str, float] = Field(description="every parameter value, qualified names")
    switching: dict[str, Switching] = Field(default_factory=dict,
                                            description="per-trial switching times")
    noise_sd: float = Field(ge=0, allow_inf_nan=False, description="Gaussian noise sd [N]")
    seed: Optional[int] = None
    musclebench_version: Optional[str] = None
    sample_rate: Optional[float] = Field(default=None, gt=0, allow_inf_nan=False,
                                         description="sampling rate [Hz]")
    rtol: Optional[float] = Field(default=None, gt=0, allow_inf_nan=False,
                                  description="relative tolerance of the simulator")

    @field_validator("parameters")
    @classmethod
    def _finite(cls, v: dict[str, float]) -> dict[str, float]:
        return _finite_values(v)


class DatasetMetadata(_Strict):
    """The contents of ``dataset.toml``."""

    format: str = FORMAT
    name: str = Field(min_length=1)
    description: str
    synthetic: bool
    citation: str
    licence: Optional[str] = None
    provenance: str
    species: str
    muscle: str
    units: Units
    protocol: ProtocolSpec
    trial_protocols: dict[str, TrialProtocol] = Field(
        default_factory=dict,
        description="trials whose protocol differs from [protocol] (trial id → any of t_on, "
                    "t_off, t_end)")
    preset: Optional[str] = None
    fixed_parameters: dict[str, float] = Field(default_factory=dict)
    fit_bounds: dict[str, list[float]] = Field(
        default_factory=dict,
        description="narrower fit ranges (qualified name → [lower, upper]), e.g. physiological "
                    "ones; they must lie within the parameter's own bounds")
    notes: dict[str, str] = Field(default_factory=dict,
                                  description="per-trial remarks (trial id → text)")
    truth: Optional[Truth] = None

    @field_validator("fixed_parameters")
    @classmethod
    def _finite(cls, v: dict[str, float]) -> dict[str, float]:
        return _finite_values(v)

    @field_validator("fit_bounds")
    @classmethod
    def _ranges(cls, v: dict[str, list[float]]) -> dict[str, list[float]]:
        for name, pair in v.items():
            if len(pair) != 2:
                raise ValueError(f"{name}: {pair!r} must be [lower, upper]")
            lo, hi = pair
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"{name}: [{lo!r}, {hi!r}] must be two finite numbers, "
                                 "lower < upper")
        return v

    def trial_protocol(self, trial_id: str) -> ProtocolSpec:
        """The protocol of trial ``trial_id``: its ``[trial_protocols]`` entry over
        ``[protocol]``."""
        own = self.trial_protocols.get(trial_id)
        if own is None:
            return self.protocol
        return ProtocolSpec(**{k: getattr(own, k) if getattr(own, k) is not None
                               else getattr(self.protocol, k) for k in ("t_on", "t_off", "t_end")})

    def to_toml_dict(self) -> dict[str, Any]:
        """A plain mapping in file order, for :func:`musclebench.data.tomlwriter.dumps`."""
        d = self.model_dump(exclude_none=True)
        if not d.get("notes"):
            d.pop("notes", None)
        if not d.get("trial_protocols"):
            d.pop("trial_protocols", None)
        if not d.get("fit_bounds"):
            d.pop("fit_bounds", None)
        else:
            d["fit_bounds"] = {k: list(v) for k, v in d["fit_bounds"].items()}
        order = ["format", "name", "description", "synthetic", "citation", "licence", "provenance",
                 "species", "muscle", "preset", "units", "protocol", "trial_protocols",
                 "fixed_parameters", "fit_bounds", "notes", "truth"]
        return {k: d[k] for k in order if k in d}


# -- checks ------------------------------------------------------------------------------------
def _loc(loc: tuple) -> str:
    return ".".join(str(x) for x in loc)


def metadata_problems(raw: Mapping[str, Any], where: str = TOML_NAME
                      ) -> tuple[Optional[DatasetMetadata], list[str]]:
    """Validate parsed ``dataset.toml`` content; return the model (or None) and every problem.

    Each problem names the file and the field, e.g.
    ``dataset.toml field 'units.force': is 'kN', must be 'N'``.
    """
    problems: list[str] = []
    units = raw.get("units")
    if isinstance(units, Mapping):
        for f, want in UNITS.items():
            got = units.get(f, want)
            if got != want:
                problems.append(f"{where} field 'units.{f}': is {got!r}, must be {want!r} "
                                "(trials.csv is in SI units: time s, force N, length m)")
    fmt = raw.get("format", FORMAT)
    if fmt != FORMAT:
        problems.append(f"{where} field 'format': is {fmt!r}, this musclebench reads {FORMAT!r}")
    meta: Optional[DatasetMetadata] = None
    try:
        meta = DatasetMetadata.model_validate(dict(raw))
    except ValidationError as exc:
        for err in exc.errors():
            loc = _loc(err["loc"])
            if loc.startswith("units.") and err["type"] != "extra_forbidden":
                continue  # reported above with the expected unit
            if err["type"] == "missing":
                problems.append(f"{where}: missing required field '{loc}'")
            elif err["type"] == "extra_forbidden":
                problems.append(f"{where}: unknown field '{loc}' (not part of {FORMAT})")
            else:
                problems.append(f"{where} field '{loc}': {err['msg']} (got {err.get('input')!r})")
    problems += _semantic_problems(raw, where)
    return (meta if not problems else None), problems


def is_number(x: Any) -> bool:
    """A finite int or float (not a bool): a usable parsed TOML number."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _semantic_problems(raw: Mapping[str, Any], where: str) -> list[str]:
    """Checks beyond types, run on whatever parts of the raw metadata are well-formed."""
    from ..errors import MusclebenchError
    from ..protocol import Protocol

    problems: list[str] = []
    p = raw.get("protocol")
    t_end = None
    if isinstance(p, Mapping) and all(is_number(p.get(k)) for k in ("t_on", "t_off", "t_end")):
        t_end = float(p["t_end"])
        try:
            Protocol(float(p["t_on"]), float(p["t_off"]), t_end)
        except MusclebenchError as exc:
            problems.append(f"{where} field 'protocol': {exc}")
        own = raw.get("trial_protocols")
        if isinstance(own, Mapping):
            for tid, q in own.items():
                if not isinstance(q, Mapping):
                    continue
                merged = {k: q.get(k, p[k]) for k in ("t_on", "t_off", "t_end")}
                if all(is_number(v) for v in merged.values()):
                    try:
                        Protocol(*(float(merged[k]) for k in ("t_on", "t_off", "t_end")))
                    except MusclebenchError as exc:
                        problems.append(f"{where} field 'trial_protocols.{tid}': {exc}")
    fixed, ranges = raw.get("fixed_parameters"), raw.get("fit_bounds")
    if isinstance(fixed, Mapping) and isinstance(ranges, Mapping):
        for name in ranges:
            if name in fixed:  # the range could never apply: the fit does not vary it
                problems.append(
                    f"{where} field 'fit_bounds': {name} is held fixed by [fixed_parameters] "
                    f"(= {fixed[name]!r}), so its fit range never applies; remove one of "
                    "them (a run can still fit it: compare --fit, docs/fitting.md)")
    truth = raw.get("truth") if isinstance(raw.get("truth"), Mapping) else {}
    switching = truth.get("switching")
    if isinstance(switching, Mapping):
        for tid, sw in switching.items():
            if not (isinstance(sw, Mapping) and is_number(sw.get("t_on")) and is_number(sw.get("t_off"))):
                continue
            if not (0 <= sw["t_on"] <= sw["t_off"] and (t_end is None or sw["t_off"] <= t_end)):
                problems.append(f"{where} field 'truth.switching.{tid}': t_on = {sw['t_on']}, "
                                f"t_off = {sw['t_off']} is not 0 <= t_on <= t_off <= t_end")
    return problems
