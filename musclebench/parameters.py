"""Parameter models: one source of truth for defaults, bounds, units and descriptions.

Each sub-model declares a frozen pydantic model whose fields are made with :func:`param`.
Parameter names are qualified by role everywhere outside the plugin (``activation.m``,
``eccentric.S_e``), in the spirit of lmfit's prefixes for composed models.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .errors import ParameterError


def param(default: float, lower: float, upper: float, unit: str, description: str) -> Any:
    """Declare one model parameter.

    Parameters
    ----------
    default
        Value used when nothing else is given.
    lower, upper
        Finite inclusive bounds; also the bounds of a fit.
    unit
        SI unit ("1" for dimensionless).
    description
        One line.
    """
    if not (math.isfinite(lower) and math.isfinite(upper) and lower < upper):
        raise ValueError(f"bounds must be finite with lower < upper, got [{lower}, {upper}]")
    if not lower <= default <= upper:
        raise ValueError(f"default {default} outside [{lower}, {upper}]")
    return Field(
        default=default,
        ge=lower,
        allow_inf_nan=False,
        le=upper,
        description=description,
        json_schema_extra={"unit": unit, "lower": lower, "upper": upper},
    )


class ParameterSet(BaseModel):
    """Base class of every parameter model: frozen, unknown fields rejected, floats only."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=False)


@dataclass(frozen=True)
class ParamSpec:
    """What is known about one parameter, independent of its value."""

    name: str
    default: float
    lower: float
    upper: float
    unit: str
    description: str

    def as_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "default": self.default,
            "lower": self.lower,
            "upper": self.upper,
            "unit": self.unit,
            "description": self.description,
        }


def specs(model: type[ParameterSet]) -> list[ParamSpec]:
    """The parameter specifications of a parameter model, in field order."""
    out = []
    for name, field in model.model_fields.items():
        extra = field.json_schema_extra or {}
        if not isinstance(extra, dict) or "unit" not in extra:
            raise TypeError(f"{model.__name__}.{name} was not declared with musclebench.param()")
        out.append(
            ParamSpec(
                name=name,
                default=float(field.default),
                lower=float(extra["lower"]),
                upper=float(extra["upper"]),
                unit=str(extra["unit"]),
                description=field.description or "",
            )
        )
    return out


def _real(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def model_problems(model: type[ParameterSet]) -> list[str]:
    """Every way ``model`` breaks the parameter contract, one message per problem naming the
    parameter (empty if it keeps it).

    The contract: unknown names are refused and values are frozen; every field is a ``float``
    declared with :func:`param`, i.e. it has a unit and finite bounds ``lower < upper``, a
    finite default within them, and validation that accepts exactly the finite values within
    the bounds, unchanged; the values are exactly the fields, in order (no computed fields).
    A field declared otherwise (a plain default or ``pydantic.Field`` with the unit but no
    bounds, a subclass overriding a field, a constraint widened with ``Annotated``, a
    validator that changes values, a default outside the bounds) would reach a fit with bounds
    that are not the ones enforced, or none: this check refuses it when the plugin registers.
    """
    out: list[str] = []
    config = model.model_config
    if config.get("extra") != "forbid":
        out.append(f"model_config extra={config.get('extra')!r}: unknown parameter names must "
                   "be refused (extra='forbid', as musclebench.ParameterSet sets it)")
    if not config.get("frozen"):
        out.append("model_config frozen is not True: parameter values must be immutable")
    fields = model.model_fields
    for name, field in fields.items():
        extra = field.json_schema_extra
        if not (isinstance(extra, dict) and {"unit", "lower", "upper"} <= set(extra)):
            out.append(f"parameter {name!r} was not declared with musclebench.param() (it has "
                       "no unit and bounds)")
            continue
        lower, upper, default = extra["lower"], extra["upper"], field.default
        if field.annotation is not float:
            out.append(f"parameter {name!r} is annotated {field.annotation!r}, not float")
            continue
        if not (_real(lower) and _real(upper) and lower < upper):
            out.append(f"parameter {name!r} has bounds [{lower!r}, {upper!r}]: they must be "
                       "finite numbers with lower < upper")
            continue
        if not (_real(default) and lower <= default <= upper):
            out.append(f"parameter {name!r} has the default {default!r}, which is not a finite "
                       f"number within its bounds [{lower:g}, {upper:g}]")
            continue
        base = {}  # the other fields at their defaults; the default itself is checked above
        for value, accepted in ((float(lower), True), (float(upper), True),
                                (0.5 * (lower + upper), True),
                                (math.nextafter(float(lower), -math.inf), False),
                                (math.nextafter(float(upper), math.inf), False),
                                (math.nan, False), (math.inf, False)):
            try:
                got = getattr(model(**{**base, name: value}), name)
            except ValidationError:
                if accepted:
                    out.append(f"parameter {name!r}: the value {value!r} within its bounds "
                               f"[{lower:g}, {upper:g}] is refused by the model's validation")
                    break
                continue
            except Exception as exc:  # noqa: BLE001 - any failure here is the plugin's
                out.append(f"parameter {name!r}: validating {value!r} raised "
                           f"{type(exc).__name__}: {exc}")
                break
            if not accepted:
                out.append(f"parameter {name!r}: the value {value!r} outside its bounds "
                           f"[{lower:g}, {upper:g}] is accepted by the model (a field must be "
                           "made with musclebench.param(), whose validation enforces the "
                           "bounds)")
                break
            if not (type(got) is float and got == value):
                out.append(f"parameter {name!r}: validation turns {value!r} into {got!r} "
                           "(values must be kept as given, as floats)")
                break
    if not out:
        try:
            dumped = model().model_dump()
        except Exception as exc:  # noqa: BLE001
            return [f"the model cannot be built from its defaults: {type(exc).__name__}: {exc}"]
        if list(dumped) != list(fields):
            out.append(f"its values {list(dumped)} are not exactly its fields {list(fields)} "
                       "(computed or extra fields would shift the kernel's parameter vector)")
    return out


def validate(model: type[ParameterSet], values: Mapping[str, Any], prefix: str) -> ParameterSet:
    """Build a parameter model, turning pydantic errors into one clear :class:`ParameterError`.

    Messages name the qualified parameter, the value and the bound, for example
    ``activation.m = -1.0 is below its lower bound 0.5 (unit 1/s)``.
    """
    try:
        return model(**dict(values))
    except ValidationError as exc:
        by_name = {s.name: s for s in specs(model)}
        lines = []
        for err in exc.errors():
            loc = ".".join(str(x) for x in err["loc"])
            qual = f"{prefix}.{loc}" if prefix else loc
            value = err.get("input")
            spec = by_name.get(str(err["loc"][0])) if err["loc"] else None
            kind = err["type"]
            if kind == "extra_forbidden":
                known = ", ".join(f"{prefix}.{n}" for n in by_name)
                lines.append(f"unknown parameter {qual!r} (known: {known})")
            elif kind in ("greater_than_equal", "greater_than") and spec:
                lines.append(
                    f"{qual} = {value!r} is below its lower bound {spec.lower:g} (unit {spec.unit})"
                )
            elif kind in ("less_than_equal", "less_than") and spec:
                lines.append(
                    f"{qual} = {value!r} is above its upper bound {spec.upper:g} (unit {spec.unit})"
                )
            elif kind == "finite_number":
                lines.append(f"{qual} = {value!r} is not a finite number")
            else:
                lines.append(f"{qual} = {value!r}: {err['msg']}")
        raise ParameterError("; ".join(lines)) from None


def as_float(text: str, name: str) -> float:
    """Parse a command-line value for parameter ``name``."""
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{name} = {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ParameterError(f"{name} = {text!r} is not a finite number")
    return value
