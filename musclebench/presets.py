"""Named parameter presets (literature parameter sets).

A preset maps a *group* to parameter values. Groups are a role (``"ce"``, ``"activation"``,
``"eccentric"``, ``"series"``) or a role and a sub-model (``"activation:hatze"``), the latter
taking precedence. Values for parameters a sub-model does not have are ignored, so one preset
serves every combination; parameters a preset does not mention keep their defaults.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping


@dataclass(frozen=True)
class Preset:
    """A named literature parameter set.

    Parameters
    ----------
    name
        Short identifier, e.g. ``"piglet"``.
    description
        What muscle and which sources.
    values
        ``{group: {parameter: value}}``, see the module docstring.
    """

    name: str
    description: str
    values: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def for_submodel(self, role: str, name: str, fields: set[str]) -> dict[str, float]:
        """The values this preset gives the sub-model ``name`` of ``role`` (only known fields)."""
        out: dict[str, float] = {}
        for group in (role, f"{role}:{name}"):
            out.update(self.values.get(group, {}))
        return {k: float(v) for k, v in out.items() if k in fields}
