"""A combination of one sub-model per role, and the parameter values of a full model."""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Mapping, Optional

from ..errors import ParameterError
from ..parameters import ParamSpec, ParameterSet, specs, validate
from .elements import CE_FITTED_BY_DEFAULT, CEParameters
from .roles import ROLES, ActivationModel, EccentricBranch, SeriesElement, SubModel

#: Parameter groups of a full model, in order: the core CE, then one per role.
GROUPS = ("ce",) + ROLES


@dataclass(frozen=True)
class Combination:
    """One activation model, one eccentric branch and one series element."""

    activation: ActivationModel
    eccentric: EccentricBranch
    series: SeriesElement
    #: preset name → :class:`musclebench.presets.Preset`, for :meth:`parameters` with a preset
    #: name (set by the registry that built the combination)
    presets: Optional[Mapping[str, Any]] = field(default=None, compare=False, hash=False,
                                                 repr=False)

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.activation.name, self.eccentric.name, self.series.name)

    @property
    def name(self) -> str:
        """``activation/eccentric/series``, e.g. ``hatze/haeufle2014/undamped``."""
        return "/".join(self.key)

    def submodel(self, role: str) -> SubModel:
        return getattr(self, role)

    def parameter_models(self) -> dict[str, type[ParameterSet]]:
        return {"ce": CEParameters, **{r: self.submodel(r).Parameters for r in ROLES}}

    def specs(self) -> dict[str, ParamSpec]:
        """Every parameter of the model by qualified name (``group.name``)."""
        out: dict[str, ParamSpec] = {}
        for group, model in self.parameter_models().items():
            for sp in specs(model):
                out[f"{group}.{sp.name}"] = sp
        return out

    def vector_index(self, qualified: str) -> int:
        """Position of a parameter in :attr:`ModelParameters.vector`."""
        names = list(self.specs())
        try:
            return names.index(qualified)
        except ValueError:
            raise ParameterError(f"{self.name} has no parameter {qualified!r}") from None

    def fitted_by_default(self) -> list[str]:
        names = [f"ce.{n}" for n in CE_FITTED_BY_DEFAULT]
        for r in ROLES:
            names += [f"{r}.{n}" for n in self.submodel(r).fitted_by_default]
        return names

    def _preset(self, name: str):
        if self.presets is None:
            raise ParameterError(f"{self.name}: preset {name!r} given by name, but this "
                                 "combination was not built by a registry; build it with "
                                 "musclebench.combination() or pass the Preset itself")
        try:
            return self.presets[name]
        except KeyError:
            known = ", ".join(sorted(self.presets)) or "none"
            raise ParameterError(f"no parameter preset named {name!r} (available: "
                                 f"{known})") from None

    def exclusive_groups(self) -> list[tuple[str, ...]]:
        return [tuple(f"{r}.{n}" for n in g) for r in ROLES for g in self.submodel(r).exclusive]

    def parameters(self, preset: object = None, values: Optional[Mapping[str, float]] = None
                   ) -> "ModelParameters":
        """Parameter values: defaults, then the preset, then ``values`` (qualified names).

        Parameters
        ----------
        preset
            A :class:`musclebench.presets.Preset`, the name of one registered with the registry
            that built this combination, or ``None``.
        values
            Overrides by qualified name, e.g. ``{"activation.m": 12.0}``.
        """
        if isinstance(preset, str):
            preset = self._preset(preset)
        groups: dict[str, dict[str, float]] = {g: {} for g in GROUPS}
        if preset is not None:
            for g, model in self.parameter_models().items():
                name = "core" if g == "ce" else self.submodel(g).name
                groups[g].update(preset.for_submodel(g, name, set(model.model_fields)))  # type: ignore
        _merge_qualified(groups, values or {}, self)
        built = {g: validate(m, groups[g], g) for g, m in self.parameter_models().items()}
        return ModelParameters(combination=self, **built)


def _merge_qualified(groups: dict[str, dict[str, float]], values: Mapping[str, float],
                     comb: Combination) -> None:
    problems = []
    for qual, value in values.items():
        group, _, name = qual.partition(".")
        if group not in groups or not name:
            problems.append(
                f"unknown parameter {qual!r}: names are qualified by group "
                f"({', '.join(GROUPS)}), e.g. 'activation.m'"
            )
            continue
        groups[group][name] = value
    if problems:
        raise ParameterError("; ".join(problems))


@dataclass(frozen=True)
class ModelParameters:
    """Validated parameter values of one combination, one frozen pydantic model per group."""

    combination: Combination
    ce: CEParameters
    activation: ParameterSet
    eccentric: ParameterSet
    series: ParameterSet

    def group(self, g: str) -> ParameterSet:
        return getattr(self, g)

    @cached_property
    def vector(self):
        """Read-only float array of every value: the ce, activation, eccentric and series
        groups, each in field order (the layout the composed kernel reads; positions by
        :meth:`Combination.vector_index`)."""
        import numpy as np

        a = np.array([v for g in GROUPS for v in self.group(g).model_dump().values()],
                     dtype=float)
        a.flags.writeable = False
        return a

    def flat(self) -> dict[str, float]:
        """Every parameter value by qualified name.

        Returns
        -------
        dict
            ``{"group.name": value}`` for every parameter of the combination, e.g.
            ``{"ce.F_max": 30.0, ..., "activation.m": 11.3, ..., "series.R_SE": 0.01}``: the
            groups in the order ``ce``, ``activation``, ``eccentric``, ``series``, each in its
            field order (the order of :attr:`vector`). The names are those ``values`` of
            :meth:`Combination.parameters`, :meth:`replace` and ``--set`` take.
        """
        return {f"{g}.{k}": float(v) for g in GROUPS for k, v in self.group(g).model_dump().items()}

    def replace(self, values: Mapping[str, float]) -> "ModelParameters":
        """A copy with some values changed (validated, qualified names)."""
        groups = {g: self.group(g).model_dump() for g in GROUPS}
        _merge_qualified(groups, values, self.combination)
        models = self.combination.parameter_models()
        built = {g: validate(models[g], groups[g], g) for g in GROUPS}
        return ModelParameters(combination=self.combination, **built)
