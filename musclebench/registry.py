"""Plugin discovery and the registry of sub-models and presets.

Built-in and third-party plugins travel the same path: each is a module named by an entry point
in the group ``musclebench.plugins``; its hook implementations (see :mod:`musclebench.hookspecs`)
register sub-models and presets. A plugin that fails to import, raises in a hook or registers
something invalid is recorded in :attr:`Registry.problems` by name and skipped; the others load.
"""
from __future__ import annotations

import importlib.metadata as md
import itertools
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Optional

import pluggy

from . import hookspecs
from .errors import ParameterError, PluginError
from .model.combination import Combination
from .model.roles import ROLES, ActivationModel, EccentricBranch, SeriesElement, SubModel
from .parameters import ParameterSet, model_problems, specs, validate

ENTRY_POINT_GROUP = "musclebench.plugins"
#: The distribution whose entry points are the built-ins.
BUILTIN_DISTRIBUTION = "musclebench"
_ROLE_CLASS = {"activation": ActivationModel, "eccentric": EccentricBranch, "series": SeriesElement}


@dataclass(frozen=True)
class PluginProblem:
    """Why a plugin (or one thing it registered) was skipped.

    ``role`` and ``name`` name the sub-model (``role`` ``"preset"``: the preset) the problem
    concerns, ``None`` for a problem of the whole plugin (it failed to import or register, a
    hook raised); :meth:`Registry.get` names the reason when asked for a refused sub-model.
    """

    plugin: str
    message: str
    role: Optional[str] = None
    name: Optional[str] = None

    def __str__(self) -> str:
        return f"plugin {self.plugin!r}: {self.message}"


@dataclass(frozen=True)
class Provider:
    """Which plugin and distribution provided a sub-model."""

    plugin: str
    package: str
    version: str


@dataclass
class Registry:
    """Every sub-model and preset the loaded plugins registered."""

    submodels: dict[str, dict[str, SubModel]] = field(
        default_factory=lambda: {r: {} for r in ROLES}
    )
    providers: dict[tuple[str, str], Provider] = field(default_factory=dict)
    presets: dict[str, object] = field(default_factory=dict)
    #: who registered each preset
    preset_providers: dict[str, Provider] = field(default_factory=dict)
    #: preset → group (``role:name``) → the plugin whose sub-model added it (``preset_values``)
    preset_extensions: dict[str, dict[str, Provider]] = field(default_factory=dict)
    problems: list[PluginProblem] = field(default_factory=list)

    def get(self, role: str, name: str) -> SubModel:
        """The sub-model ``name`` of ``role``.

        Raises
        ------
        PluginError
            If there is none: naming why it was refused when its plugin loaded, else the
            choices (and the plugins that failed to load, one of which may provide it).
        """
        if role not in self.submodels:
            raise PluginError(f"unknown role {role!r} (roles: {', '.join(ROLES)})")
        try:
            return self.submodels[role][name]
        except KeyError:
            known = ", ".join(sorted(self.submodels[role])) or "none"
            raise PluginError(self._missing(role, name, f"no {role} sub-model named {name!r}",
                                            known)) from None

    def names(self, role: str) -> list[str]:
        return list(self.submodels[role])

    def preset(self, name: str):
        """The preset ``name``; :class:`PluginError` as :meth:`get` if there is none."""
        try:
            return self.presets[name]
        except KeyError:
            known = ", ".join(sorted(self.presets)) or "none"
            raise PluginError(self._missing("preset", name,
                                            f"no parameter preset named {name!r}",
                                            known)) from None

    def _missing(self, role: str, name: str, head: str, known: str) -> str:
        refused = [p for p in self.problems if p.role == role and p.name == name]
        if refused:
            reasons = "; ".join(str(p) for p in refused)
            return f"{head}: it was refused when its plugin loaded ({reasons}) (available: {known})"
        unloaded = [p for p in self.problems if p.role is None]
        msg = f"{head} (available: {known})"
        if unloaded:
            msg += ("; these plugins did not load, one may provide it: "
                    + "; ".join(str(p) for p in unloaded))
        return msg

    # -- registration -------------------------------------------------------------------------
    def _add_submodel(self, obj: object, provider: Provider) -> None:
        problem = _check_submodel(obj)
        if problem:
            role, name = getattr(obj, "role", None), getattr(obj, "name", None)
            known = role in ROLES and isinstance(name, str)
            self.problems.append(PluginProblem(provider.plugin, problem,
                                               role if known else None,
                                               name if known else None))
            return
        key = (obj.role, obj.name)  # type: ignore[attr-defined]
        if key in self.providers:
            self.problems.append(
                PluginProblem(
                    provider.plugin,
                    f"{obj.role} sub-model {obj.name!r} is already registered by "  # type: ignore
                    f"plugin {self.providers[key].plugin!r}; skipped",
                )
            )
            return
        self.submodels[obj.role][obj.name] = obj  # type: ignore[attr-defined]
        self.providers[key] = provider

    def _add_preset(self, obj: object, provider: Provider) -> None:
        from .presets import Preset

        if not isinstance(obj, Preset):
            name = getattr(obj, "name", None)
            self.problems.append(PluginProblem(
                provider.plugin, f"register_presets got {obj!r}, not a Preset", "preset",
                name if isinstance(name, str) else None))
        elif obj.name in self.presets:
            first = self.preset_providers[obj.name]
            self.problems.append(PluginProblem(
                provider.plugin, f"preset {obj.name!r} is already registered by plugin "
                                 f"{first.plugin!r} ({first.package} {first.version}); skipped",
                "preset", obj.name))
        else:
            self.presets[obj.name] = obj
            self.preset_providers[obj.name] = provider

    def _extend_presets(self) -> None:
        """Add every registered sub-model's ``preset_values`` to the presets it names, as the
        group ``role:name``; refuse (and report, naming both plugins) an extension that would
        change a value the preset's owner set for that sub-model, or names no preset."""
        from .presets import Preset

        for role in ROLES:
            for name, sm in self.submodels[role].items():
                provider = self.providers[(role, name)]
                fields = set(sm.Parameters.model_fields)
                group = f"{role}:{name}"
                for preset_name, values in sm.preset_values.items():
                    preset = self.presets.get(preset_name)
                    if preset is None:
                        known = ", ".join(sorted(self.presets)) or "none"
                        self.problems.append(PluginProblem(
                            provider.plugin, f"{role} {name!r}: preset_values names the preset "
                            f"{preset_name!r}, which no plugin registered (available: {known}); "
                            "ignored", role, name))
                        continue
                    owner = self.preset_providers[preset_name]
                    has = preset.for_submodel(role, name, fields)
                    clash = {k: (has[k], float(v)) for k, v in values.items()
                             if k in has and has[k] != float(v)}
                    if clash:
                        what = ", ".join(f"{role}.{k} = {new:g} (the preset has {old:g})"
                                         for k, (old, new) in clash.items())
                        self.problems.append(PluginProblem(
                            provider.plugin, f"{role} {name!r} of plugin {provider.plugin!r} "
                            f"cannot change preset {preset_name!r} of plugin {owner.plugin!r} "
                            f"({owner.package} {owner.version}): {what}; none of its "
                            f"preset_values for {preset_name!r} is used", role, name))
                        continue
                    merged = dict(preset.values)
                    merged[group] = {**merged.get(group, {}),
                                     **{k: float(v) for k, v in values.items()}}
                    self.presets[preset_name] = Preset(preset.name, preset.description, merged)
                    self.preset_extensions.setdefault(preset_name, {})[group] = provider


def _check_submodel(obj: object) -> Optional[str]:
    role = getattr(obj, "role", None)
    if role not in _ROLE_CLASS:
        return f"registered {obj!r}, which is not an activation, eccentric or series sub-model"
    if not isinstance(obj, _ROLE_CLASS[role]):
        return f"{obj!r} claims role {role!r} but does not subclass {_ROLE_CLASS[role].__name__}"
    name = getattr(obj, "name", "")
    if not isinstance(name, str) or not name or any(c.isspace() or c in "+.=," for c in name):
        return f"{role} sub-model has an invalid name {name!r} (non-empty, no spaces or + . = ,)"
    model = getattr(obj, "Parameters", None)
    if not (isinstance(model, type) and issubclass(model, ParameterSet)):
        return f"{role} {name!r}: Parameters must subclass musclebench.ParameterSet"
    try:
        problems = model_problems(model)
    except Exception as exc:  # noqa: BLE001 - any failure here is the plugin's
        problems = [f"{type(exc).__name__}: {exc}"]
    if problems:
        where = f"{model.__module__}.{model.__qualname__}"
        return f"{role} {name!r}: invalid parameter model {where}: " + "; ".join(problems)
    try:
        fields = {s.name for s in specs(model)}
        model()
    except Exception as exc:  # noqa: BLE001 - any failure here is the plugin's
        return f"{role} {name!r}: invalid parameter model: {exc}"
    for p in obj.fitted_by_default:  # type: ignore[attr-defined]
        if p not in fields:
            return f"{role} {name!r}: fitted_by_default names unknown parameter {p!r}"
    for group in obj.exclusive:  # type: ignore[attr-defined]
        for p in group:
            if p not in fields:
                return f"{role} {name!r}: exclusive names unknown parameter {p!r}"
    if role == "activation":
        states = getattr(obj, "state_names", None)
        if not (isinstance(states, (tuple, list)) and states
                and all(isinstance(s, str) and s for s in states)):
            return f"activation {name!r}: state_names must be a non-empty tuple of names"
    problem = _check_preset_values(obj, role, name, model)
    if problem:
        return problem
    from .kernel.contract import check_submodel

    try:
        problems = check_submodel(obj)
    except Exception as exc:  # noqa: BLE001 - a law that cannot even be inspected
        problems = [f"its laws cannot be checked: {type(exc).__name__}: {exc}"]
    if problems:
        return f"{role} {name!r}: " + "; ".join(problems)
    return None


def _check_preset_values(obj: object, role: str, name: str, model: type) -> Optional[str]:
    values = getattr(obj, "preset_values", None)
    if not isinstance(values, Mapping) or not all(
            isinstance(k, str) and isinstance(v, Mapping) for k, v in values.items()):
        return (f"{role} {name!r}: preset_values must map preset names to "
                "{parameter: value} mappings")
    for preset_name, group in values.items():
        try:
            validate(model, group, role)
        except ParameterError as exc:
            return f"{role} {name!r}: preset_values for {preset_name!r}: {exc}"
    return None


def _module_of(plugin: object) -> str:
    return getattr(plugin, "__name__", None) or type(plugin).__module__


def _distribution_of(ep: md.EntryPoint) -> tuple[str, str]:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "unknown", "unknown"
    return dist.metadata["Name"], dist.version


def build_registry(
    extra_plugins: Iterable[object] = (), entry_points: bool = True
) -> Registry:
    """Load plugins and collect what they register.

    Parameters
    ----------
    extra_plugins
        Plugin modules or objects to register in addition to (or, with ``entry_points=False``,
        instead of) those found through the entry-point group ``musclebench.plugins``.
    entry_points
        Discover installed plugins.
    """
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    reg = Registry()
    providers: dict[int, Provider] = {}

    def add(plugin: object, provider: Provider) -> None:
        taken = next((p for p in providers.values() if p.plugin == provider.plugin), None)
        if taken is not None:  # say who holds the name (pluggy's own message does not)
            reg.problems.append(PluginProblem(
                provider.plugin,
                f"cannot register: plugin name {provider.plugin!r} of {provider.package} "
                f"{provider.version} ({_module_of(plugin)}) is already taken by "
                f"{taken.package} {taken.version}; none of it is loaded (rename the entry "
                "point)"))
            return
        try:
            pm.register(plugin, name=provider.plugin)
        except Exception as exc:  # noqa: BLE001 - pluggy validation of a broken plugin
            reg.problems.append(PluginProblem(provider.plugin, f"cannot register: {exc}"))
            return
        providers[id(plugin)] = provider

    if entry_points:
        # musclebench's own plugins (the built-ins) register first, so a third-party plugin can
        # never take a built-in name, whatever its entry point is called
        def order(ep: md.EntryPoint) -> tuple[bool, str]:
            return (_distribution_of(ep)[0] != BUILTIN_DISTRIBUTION, ep.name)

        for ep in sorted(md.entry_points(group=ENTRY_POINT_GROUP), key=order):
            package, version = _distribution_of(ep)
            try:
                plugin = ep.load()
            except Exception as exc:  # noqa: BLE001 - a plugin that fails to import
                reg.problems.append(
                    PluginProblem(ep.name, f"failed to import {ep.value!r}: {type(exc).__name__}: {exc}")
                )
                continue
            if pm.is_registered(plugin):
                continue
            add(plugin, Provider(ep.name, package, version))
    for i, plugin in enumerate(extra_plugins):
        if pm.is_registered(plugin):  # also installed: already loaded through its entry point
            continue
        name = getattr(plugin, "__name__", None) or f"{type(plugin).__name__}-{i}"
        add(plugin, Provider(name, "(in-process)", "n/a"))

    for hook_name, adder in (("register_submodels", reg._add_submodel),
                             ("register_presets", reg._add_preset)):
        caller = getattr(pm.hook, hook_name)
        # get_hookimpls() lists plain implementations in registration order (pluggy *calls*
        # them LIFO); keep that order so the first registered (built-in) name wins.
        for impl in caller.get_hookimpls():
            provider = providers.get(id(impl.plugin), Provider(impl.plugin_name, "?", "?"))
            collected: list[object] = []
            try:
                impl.function(register=collected.append)
            except Exception as exc:  # noqa: BLE001 - isolate a plugin that raises
                reg.problems.append(
                    PluginProblem(provider.plugin, f"{hook_name} raised {type(exc).__name__}: {exc}")
                )
                continue
            for obj in collected:
                adder(obj, provider)
    reg.submodels = {r: dict(sorted(d.items())) for r, d in reg.submodels.items()}
    reg._extend_presets()
    return reg


_default: Optional[Registry] = None


def get_registry(refresh: bool = False) -> Registry:
    """The process-wide registry of installed plugins (built once, on first use)."""
    global _default
    if _default is None or refresh:
        _default = build_registry()
    return _default


def combinations(registry: Optional[Registry] = None, activation=None, eccentric=None,
                 series=None) -> list[Combination]:
    """Every combination of registered sub-models, optionally restricted by name lists, as a
    list (``len(combinations())`` is the number of combinations).

    Parameters
    ----------
    registry
        A :class:`Registry`; the installed plugins by default.
    activation, eccentric, series
        Sequences of names to keep for that role (``None``: all).
    """
    reg = registry or get_registry()
    chosen = []
    for role, names in zip(ROLES, (activation, eccentric, series)):
        if names is None:
            chosen.append(list(reg.submodels[role].values()))
        else:
            chosen.append([reg.get(role, n) for n in names])
    # the arguments above are name lists; these are the chosen sub-models, one per role
    return [Combination(activation_model, eccentric_model, series_model,  # type: ignore[arg-type]
                        presets=reg.presets)
            for activation_model, eccentric_model, series_model in itertools.product(*chosen)]


def combination(activation: str, eccentric: str, series: str,
                registry: Optional[Registry] = None) -> Combination:
    """Build a combination from its three sub-model names."""
    reg = registry or get_registry()
    return Combination(
        reg.get("activation", activation),  # type: ignore[arg-type]
        reg.get("eccentric", eccentric),  # type: ignore[arg-type]
        reg.get("series", series),  # type: ignore[arg-type]
        presets=reg.presets,
    )
