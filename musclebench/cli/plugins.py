"""``musclebench plugins``: every installed sub-model, its parameters, presets and plugin problems.

Each sub-model is listed with its role, name, the plugin and distribution (package and version)
that provided it, its citation and every parameter with default, bounds, unit and description.
Plugins that failed to load are reported as warnings on stderr (and, with ``--format json``, in
the ``problems`` list too); the command still succeeds.
"""
from __future__ import annotations

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from ._common import add_format, emit, format_table

if TYPE_CHECKING:
    from ..registry import Registry


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plugins`` command."""
    p = subparsers.add_parser(
        "plugins",
        help="list installed sub-models, their parameters and presets",
        description=("List every installed sub-model with its role, providing package and version, "
                    "citation and parameters (default, bounds, unit, description), the presets, "
                    "and plugin problems (as warnings on stderr)."),
    )
    add_format(p, choices=("table", "json"), default="table")
    p.set_defaults(func=run)


def listing(reg: "Registry") -> dict[str, Any]:
    """The registry as plain data (what ``--format json`` prints).

    Parameters
    ----------
    reg
        A registry, e.g. :func:`musclebench.registry.get_registry`.

    Returns
    -------
    dict
        ``core`` (the CE/PEE parameters shared by all combinations), ``submodels``, ``presets``
        (with the groups other plugins' sub-models added, ``extended_by``) and ``problems``
        (with the ``role`` and ``name`` of the sub-model or preset refused, if any).
    """
    from ..model.elements import CE_FITTED_BY_DEFAULT, CEParameters
    from ..model.roles import ROLES
    from ..parameters import specs

    submodels = []
    for role in ROLES:
        for name, sm in reg.submodels[role].items():
            prov = reg.providers.get((role, name))
            submodels.append({
                "role": role,
                "name": name,
                "plugin": prov.plugin if prov else None,
                "package": prov.package if prov else None,
                "version": prov.version if prov else None,
                "citation": sm.citation,
                "description": sm.description,
                "laws": _declared_laws(sm),
                "state_names": list(getattr(sm, "state_names", ())) if role == "activation"
                else None,
                "fitted_by_default": list(sm.fitted_by_default),
                "exclusive": [list(g) for g in sm.exclusive],
                "parameters": [s.as_dict() for s in specs(sm.Parameters)],
            })
    presets = [
        {"name": p.name, "description": getattr(p, "description", ""),
         "groups": sorted(getattr(p, "values", {})),
         "extended_by": {group: prov.plugin for group, prov in
                         reg.preset_extensions.get(p.name, {}).items()}}
        for p in reg.presets.values()
    ]
    return {
        "core": {
            "role": "ce",
            "citation": "Haeufle et al. 2014; Günther et al. 2007; van Soest & Bobbert 1993",
            "fitted_by_default": list(CE_FITTED_BY_DEFAULT),
            "parameters": [s.as_dict() for s in specs(CEParameters)],
        },
        "submodels": submodels,
        "presets": presets,
        "problems": [{"plugin": p.plugin, "message": p.message, "role": p.role, "name": p.name}
                     for p in reg.problems],
    }


def _declared_laws(sm) -> list[str]:
    """The laws a sub-model declares (optional closed forms included), or the problem."""
    from ..errors import PluginError
    from ..kernel.laws import laws_of

    try:
        return [name for name, f in laws_of(sm).items() if f is not None]
    except PluginError as exc:
        return [f"invalid: {exc}"]


def _table(data: dict[str, Any]) -> str:
    out = []
    rows = [{"role": s["role"], "name": s["name"],
             "package": f"{s['package']} {s['version']}", "laws": ", ".join(s["laws"]),
             "citation": s["citation"]} for s in data["submodels"]]
    out.append("Sub-models\n")
    out.append(format_table(rows))
    groups = [("ce (core)", data["core"]["parameters"], data["core"]["fitted_by_default"])]
    groups += [(f"{s['role']} {s['name']}", s["parameters"], s["fitted_by_default"])
               for s in data["submodels"]]
    for title, params, fitted in groups:
        out.append(f"\nParameters of {title}\n")
        prow = [{"name": p["name"], "default": p["default"], "lower": p["lower"],
                 "upper": p["upper"], "unit": p["unit"], "fit": "*" if p["name"] in fitted
                 else "", "description": p["description"]} for p in params]
        out.append(format_table(prow) if prow else "(no parameters)\n")
    out.append("\nPresets\n")
    out.append(format_table([{"name": p["name"], "description": p["description"]}
                             for p in data["presets"]]))
    out.append("\n(fit: * = fitted by default)\n")
    return "".join(out)


def run(args: argparse.Namespace) -> int:
    """Print the listing; warn on stderr about every plugin problem."""
    from ..registry import get_registry

    reg = get_registry()
    data = listing(reg)
    for problem in reg.problems:
        print(f"musclebench: warning: {problem}", file=sys.stderr)
    if args.format == "json":
        emit(json.dumps(data, indent=2) + "\n")
    else:
        emit(_table(data))
    return 0
