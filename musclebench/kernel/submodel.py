"""Compiling one sub-model's laws into the C callbacks of :mod:`musclebench.kernel.abi`.

The wrappers of a sub-model are a generated Python module: the parameter records (named tuples
of its ``Parameters`` fields and of the core fields), one wrapper per law of its role, which
views the pointers as arrays, builds the records, calls the law and writes its result(s), and
the laws themselves bound into its namespace. Compiled, every wrapper is a ``numba.cfunc`` with
the law inlined (``numba.njit(inline="always")``, its module's helper functions compiled with
it); uncompiled, the same source runs on arrays. The module is cached on disk under
``<cache>/kernels/mbs_<hash>.py`` (numba caches the machine code beside it); the hash covers
the glue, every law's fingerprint (:func:`musclebench.kernel.laws.fingerprint`), the plugin's
distribution version and the musclebench, numba and Python versions, so editing a law
recompiles that sub-model only, and every combination using it picks up the new code.
"""
from __future__ import annotations

import hashlib
import importlib.metadata as md
import os
import sys
import threading
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from ..model import elements
from ..model.elements import CEParameters
from ..model.roles import ROLES
from . import abi, jit, status
from .laws import fingerprint, jittable, laws_of

_RECORD = {"activation": "ActivationP", "eccentric": "EccentricP", "series": "SeriesP",
           "core": "CoreP"}


class CoreLaws:
    """The core laws (force–length, PEE, concentric Hill constants) as a pseudo sub-model, so
    that their tangent wrappers are compiled and cached like a sub-model's."""

    role = "core"
    name = "core"
    Parameters = CEParameters
    state_names = ()

    def __repr__(self) -> str:
        return "<core laws>"


CORE = CoreLaws()


def _stub_force(v, q, fisom, a_rel, b_rel, ce, p):
    return 0.0


def _stub_hyperbola(q, fisom, a_rel, b_rel, ce, p):
    return 0.0, 0.0


def _stub_damping(ce, p):
    return 0.0, 1.0


def _stub_sde_force(dv, f_ce_pee, ce, p):
    return 0.0


#: law slot → the stub bound when the optional law is not declared (never called: the layout
#: flags tell the template which of the alternatives exists)
STUBS = {"ecc_force": _stub_force, "ecc_hyperbola": _stub_hyperbola,
         "ser_damping": _stub_damping, "ser_sde_force": _stub_sde_force}

#: How each wrapper calls its law: argument list (pointers already viewed) and outputs.
_CALLS = {
    "act_initial_state": ("p_ptr, o_ptr", "law(_p(p_ptr))"),
    "act_derivative": ("x_ptr, sigma, l_ce, ce_ptr, p_ptr, o_ptr",
                       "law(_x(x_ptr), sigma, l_ce, _ce(ce_ptr), _p(p_ptr))"),
    "act_activity": ("x_ptr, l_ce, ce_ptr, p_ptr, o_ptr",
                     "law(_x(x_ptr), l_ce, _ce(ce_ptr), _p(p_ptr))"),
    "ecc_force": ("v, q, fisom, a_rel, b_rel, ce_ptr, p_ptr, o_ptr",
                  "law(v, q, fisom, a_rel, b_rel, _ce(ce_ptr), _p(p_ptr))"),
    "ecc_hyperbola": ("q, fisom, a_rel, b_rel, ce_ptr, p_ptr, o_ptr",
                      "law(q, fisom, a_rel, b_rel, _ce(ce_ptr), _p(p_ptr))"),
    "see_force": ("l_see, p_ptr, o_ptr", "law(l_see, _p(p_ptr))"),
    "see_slack_length": ("p_ptr, o_ptr", "law(_p(p_ptr))"),
    "ser_damping": ("ce_ptr, p_ptr, o_ptr", "law(_ce(ce_ptr), _p(p_ptr))"),
    "ser_sde_force": ("dv, f_ce_pee, ce_ptr, p_ptr, o_ptr",
                      "law(dv, f_ce_pee, _ce(ce_ptr), _p(p_ptr))"),
    "core_f_isom": ("l_ce, ce_ptr, o_ptr", "law(l_ce, _ce(ce_ptr))"),
    "core_f_pee": ("l_ce, ce_ptr, o_ptr", "law(l_ce, _ce(ce_ptr))"),
    "core_hill_constants": ("l_ce, q, ce_ptr, o_ptr", "law(l_ce, q, _ce(ce_ptr))"),
}

#: The kind of each argument of a law, by name: the activation state, a record, or a float.
_KIND = {"x": "state", "ce": "ce", "p": "p", "sigma": "inactive"}


def slots_of(role: str) -> list[str]:
    """The law slots of a role (``"core"`` included), in table order."""
    return [s for s, (r, *_rest) in abi.LAW_ABI.items() if r == role]


def wrapper_signatures(role: str) -> dict:
    """``{wrapper name: C signature}`` of the wrappers compiled for a role: its laws (not for
    the core, whose primal laws are compiled into the template) and their tangents."""
    out = {}
    for slot in slots_of(role):
        if role != "core":
            out[slot] = abi.LAW_ABI[slot][2]
        if slot in abi.TANGENT_ROWS:
            out[f"{slot}_vt"] = abi.TANGENT_ABI[f"{slot}_vt"]
    return out


def _declared_laws(submodel) -> dict:
    """``{slot: law or None}`` for every law slot of the sub-model's role."""
    if submodel.role == "core":
        return {"core_f_isom": elements.f_isom, "core_f_pee": elements.f_pee,
                "core_hill_constants": elements.hill_constants}
    declared = laws_of(submodel)
    return {slot: declared[abi.LAW_ABI[slot][1]] for slot in slots_of(submodel.role)}


def _record_lines(name: str, rec: str, fields: list[str]) -> list[str]:
    """An inlined function viewing a pointer as the record ``rec``."""
    if not fields:
        return ["@_inline", f"def {name}(ptr):", f"    return {rec}(0.0)", "", ""]
    return ["@_inline", f"def {name}(ptr):", f"    c = carray(ptr, {len(fields)})",
            f"    return {rec}({', '.join(f'c[{i}]' for i in range(len(fields)))})", "", ""]


def _law_args(slot: str) -> list[str]:
    """The law's argument names (the tangent rows without ``out`` and ``tmp``, or from the
    wrapper's argument list for a slot without a tangent)."""
    args = [a.strip() for a in _CALLS[slot][0].split(",")][:-1]  # without o_ptr
    return [a[:-4] if a.endswith("_ptr") else a for a in args]


def _fd_tangent_lines(slot: str, n_out: int, fields: dict, scalar: bool) -> list[str]:
    """The body of a tangent wrapper by central differences along each lane (the fallback for
    a law that cannot be differentiated automatically): for lane c every differentiable input
    moves by ±h times its tangent, h = 6e-6 × (largest input moved) / (largest tangent)."""
    names = list(abi.TANGENT_ROWS[slot])
    args = _law_args(slot)
    lines = [f"    R = carray(R_ptr, {len(names)})",
             f"    W = carray(W_ptr, (R[{len(names) - 1}] + 1) * ldw)"]
    values, moved = [], []
    for a in args:
        kind = _KIND.get(a, "float")
        if a == "x":
            lines.append("    x = _x(x_ptr)")
        elif kind == "ce":
            lines.append("    ce = _ce(ce_ptr)")
        elif kind == "p":
            lines.append("    p = _p(p_ptr)")
        values.append(a)
    lines.append(f"    r0 = law_{slot}({', '.join(values)})")
    if scalar:
        lines.append("    o[0] = r0")
    else:
        lines += [f"    o[{k}] = r0[{k}]" for k in range(n_out)]
    # the largest input at all: a floor for the step when the moved inputs are all tiny (a CE
    # velocity of 1e-12 m/s at rest, say)
    alls = []
    for a in args:
        kind = _KIND.get(a, "float")
        if kind == "float":
            alls.append(f"abs({a})")
        elif kind in ("ce", "p") and fields[kind]:
            alls += [f"abs({a}.{f})" for f in fields[kind]]
        elif kind == "state":
            alls += [f"abs({a}[{i}])" for i in range(len(fields["state"]))]
    lines.append(f"    floor = 1e-6 * max(({', '.join(alls) or '1.0'}, 0.0))")
    lines += ["    for c in range(nl):", "        big = floor", "        dmax = 0.0"]
    plus, minus = [], []
    for a in args:
        kind = _KIND.get(a, "float")
        row = f"R[{names.index(a)}]"
        if kind == "inactive":
            plus.append(a)
            minus.append(a)
            continue
        if kind == "float":
            entries = [(a, f"W[{row} * ldw + c]")]
        else:
            flds = fields[kind]
            entries = [(f"{a}[{i}]" if kind == "state" else f"{a}.{f}",
                        f"W[({row} + {i}) * ldw + c]") for i, f in enumerate(flds)]
        tan = []
        for k, (val, w) in enumerate(entries):
            t = f"d_{a}_{k}"
            lines += [f"        {t} = {w}",
                      f"        if {t} != 0.0:",
                      f"            big = max(big, abs({val}))",
                      f"            dmax = max(dmax, abs({t}))"]
            tan.append((val, t))
        if kind == "float":
            plus.append(f"{a} + h * {tan[0][1]}")
            minus.append(f"{a} - h * {tan[0][1]}")
        else:
            ctor = "" if kind == "state" else ("CE" if kind == "ce" else "PREC")
            inner_p = ", ".join(f"{v} + h * {t}" for v, t in tan)
            inner_m = ", ".join(f"{v} - h * {t}" for v, t in tan)
            if kind == "state":
                plus.append(f"({inner_p},)")
                minus.append(f"({inner_m},)")
            elif not fields[kind]:
                plus.append(a)
                minus.append(a)
            else:
                plus.append(f"{ctor}({inner_p})")
                minus.append(f"{ctor}({inner_m})")
    out = f"R[{names.index('out')}]"
    lines += ["        if dmax == 0.0:"]
    lines += [f"            W[({out} + {k}) * ldw + c] = 0.0" for k in range(n_out)]
    lines += ["            continue",
              "        h = 6e-6 * (big if big > 0.0 else 1.0) / dmax",
              f"        rp = law_{slot}({', '.join(plus)})",
              f"        rm = law_{slot}({', '.join(minus)})"]
    if scalar:
        lines.append(f"        W[{out} * ldw + c] = (rp - rm) / (2.0 * h)")
    else:
        lines += [f"        W[({out} + {k}) * ldw + c] = (rp[{k}] - rm[{k}]) / (2.0 * h)"
                  for k in range(n_out)]
    lines += ["    return OK", "", ""]
    return lines


def _glue(submodel, n_state: int) -> str:
    role = submodel.role
    fields = list(submodel.Parameters.model_fields)
    rec = _RECORD[role]
    lines = [
        f"# musclebench wrappers of {role} sub-model {submodel.name!r}: generated by",
        "# musclebench.kernel.submodel from the laws bound into its namespace. Do not edit.",
        "import math",
        "from collections import namedtuple",
        "",
        f"CE = namedtuple('CE', {abi.CE_FIELDS!r})",
        f"{rec} = namedtuple({rec!r}, {tuple(fields or ['unused_'])!r})",
        f"PREC = {rec}",
        f"OK = {status.OK}",
        "",
        "",
    ]
    lines += _record_lines("_ce", "CE", list(abi.CE_FIELDS))
    lines += _record_lines("_p", rec, fields)
    if role == "activation":
        lines += ["@_inline", "def _x(ptr):", f"    c = carray(ptr, {n_state})",
                  f"    return ({''.join(f'c[{i}], ' for i in range(n_state))})", "", ""]
    record_fields = {"ce": list(abi.CE_FIELDS), "p": fields, "state": list(range(n_state))}
    for slot in slots_of(role):
        args, call = _CALLS[slot]
        kind = abi.LAW_ABI[slot][3]
        n_out = n_state if kind == "state" else kind
        body = [f"    o = carray(o_ptr, {n_out})"]
        if slot not in abi.SLOTS and role != "core":
            pass
        if role != "core":
            lines += [f"def {slot}({args}):"] + body + [
                f"    r = {call.replace('law(', f'law_{slot}(')}"]
            if kind == 1:
                lines.append("    o[0] = r")
            else:
                lines += [f"    o[{i}] = r[{i}]" for i in range(n_out)]
            lines += ["    return OK", "", ""]
        if slot in abi.TANGENT_ROWS:
            lines += [f"def {slot}_vt({args}, W_ptr, ldw, nl, R_ptr):"] + body
            lines += _fd_tangent_lines(slot, n_out, record_fields, kind == 1)
    return "\n".join(lines)


_dist_cache: dict[str, str] = {}


def distribution_version(module: str) -> str:
    """``name==version`` of the distribution that provides ``module`` (for cache keys)."""
    top = module.split(".")[0]
    if not _dist_cache:
        try:
            for pkg, dists in md.packages_distributions().items():
                versions = []
                for d in dists:
                    try:
                        versions.append(f"{d}=={md.version(d)}")
                    except md.PackageNotFoundError:
                        versions.append(d)
                _dist_cache[pkg] = ",".join(versions)
        except Exception:  # noqa: BLE001 - metadata is an extra safeguard, not essential
            _dist_cache["?"] = "?"
    return _dist_cache.get(top, "(no distribution)")


@dataclass
class CompiledSubModel:
    """The wrappers of one sub-model.

    Attributes
    ----------
    functions
        ``{slot: wrapper}`` (cfuncs compiled, Python functions uncompiled).
    addresses
        ``{slot: address}`` of the compiled wrappers (empty uncompiled).
    laws
        ``{slot: the plugin's Python function (or a stub)}``, for messages.
    declared
        Slots of the laws the sub-model declares (the others are stubs).
    compiled, reason
        Whether numba compiled it, and why not if it was asked to.
    """

    role: str
    name: str
    digest: str
    functions: dict
    addresses: dict
    laws: dict
    declared: tuple
    compiled: bool
    n_state: int = 0
    reason: Optional[str] = None
    path: Optional[Path] = None


def _source_and_laws(submodel) -> tuple[str, dict, tuple, int, str]:
    role = submodel.role
    declared_laws = _declared_laws(submodel)
    laws, declared = {}, []
    for slot in slots_of(role):
        law = declared_laws[slot]
        if law is None:
            laws[slot] = STUBS[slot]
        else:
            laws[slot] = law
            declared.append(slot)
    n_state = len(submodel.state_names) if role == "activation" else 0
    src = _glue(submodel, n_state)
    from .. import __version__

    import numba

    h = hashlib.sha256(src.encode())
    with open(abi.__file__, "rb") as fh:
        h.update(fh.read())
    h.update(f"musclebench {__version__} numba {numba.__version__} "
             f"python {sys.version_info[:3]}".encode())
    for slot in sorted(laws):
        f = laws[slot]
        h.update(f"{slot}:{fingerprint(f)}:{distribution_version(f.__module__)}".encode())
    return src, laws, tuple(declared), n_state, h.hexdigest()[:24]


def submodel_digest(submodel) -> str:
    """The hash identifying ``submodel``'s compiled wrappers (nothing is compiled)."""
    return _source_and_laws(submodel)[4]


def _module(name: str, src: str, path: str, laws: dict, names: dict) -> types.ModuleType:
    mod = types.ModuleType(name)
    mod.__file__ = path
    mod.__dict__.update(names)
    mod.__dict__.update({f"law_{slot}": f for slot, f in laws.items()})
    sys.modules[name] = mod  # numba's cache re-imports the module of cached functions by name
    exec(compile(src, path, "exec"), mod.__dict__)
    return mod


def python_wrappers(submodel) -> CompiledSubModel:
    """The sub-model's wrappers as plain Python (arrays instead of pointers)."""
    src, laws, declared, n_state, digest = _source_and_laws(submodel)
    names = {"carray": jit.python_carray, "_inline": lambda f: f}
    mod = _module(f"musclebench_submodel_py_{digest}", src,
                  f"<musclebench wrappers of {submodel.role} {submodel.name}>", laws, names)
    return CompiledSubModel(submodel.role, submodel.name, digest,
                            {s: getattr(mod, s) for s in wrapper_signatures(submodel.role)}, {},
                            laws, declared, False, n_state)


def compiled_wrappers(submodel, directory: Path, announce: Callable[[str], None]
                      ) -> CompiledSubModel:
    """The sub-model's wrappers compiled into C callbacks (machine code cached in
    ``directory``). Raises whatever numba raises for a law it cannot compile."""
    import numba

    src, laws, declared, n_state, digest = _source_and_laws(submodel)
    path = directory / f"mbs_{digest}.py"
    if not path.exists():
        tmp = directory / f".mbs_{digest}.{os.getpid()}.tmp"
        tmp.write_text(src, encoding="utf-8")
        os.replace(tmp, path)
    marker = directory / f"mbs_{digest}.ok"
    if not marker.exists():
        announce(f"musclebench: compiling {submodel.role} sub-model {submodel.name!r} (first "
                 f"use; cached in {directory})")
    memo: dict = {}
    inline = numba.njit(inline="always")
    jitted = {slot: jittable(f, inline, memo) for slot, f in laws.items()}
    mod = _module(f"musclebench_submodel_{digest}", src, str(path), jitted,
                  {"carray": numba.carray, "_inline": inline})
    functions = {}
    for name, sig in wrapper_signatures(submodel.role).items():
        functions[name] = numba.cfunc(sig, cache=True)(getattr(mod, name))
    if not marker.exists():
        try:
            marker.write_text(f"{submodel.role} {submodel.name}\n")
        except OSError:
            pass
    return CompiledSubModel(submodel.role, submodel.name, digest, functions,
                            {s: f.address for s, f in functions.items()}, laws, declared, True,
                            n_state, path=path)


_lock = threading.Lock()
_compiled: dict[tuple, CompiledSubModel] = {}


def wrappers_for(submodel, compiled: bool, directory: Optional[Path] = None,
                 announce: Callable[[str], None] = print) -> CompiledSubModel:
    """The (cached) wrappers of ``submodel``; compiled ones raise numba's error if a law cannot
    be compiled (the caller falls back)."""
    key = (type(submodel), submodel.name, compiled, submodel_digest(submodel))
    with _lock:
        w = _compiled.get(key)
        if w is None:
            w = compiled_wrappers(submodel, directory, announce) if compiled else \
                python_wrappers(submodel)
            _compiled[key] = w
        return w


__all__ = ["CompiledSubModel", "wrappers_for", "python_wrappers", "compiled_wrappers",
           "submodel_digest", "slots_of", "STUBS", "distribution_version", "ROLES"]
