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
import inspect
import os
import sys
import threading
import types
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from ..model import elements
from ..model.elements import CEParameters
from ..model.roles import ROLES
from . import abi, autodiff, cache, jit, status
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
                       "law(_x(x_ptr), float(sigma), float(l_ce), _ce(ce_ptr), _p(p_ptr))"),
    "act_activity": ("x_ptr, l_ce, ce_ptr, p_ptr, o_ptr",
                     "law(_x(x_ptr), float(l_ce), _ce(ce_ptr), _p(p_ptr))"),
    "ecc_force": ("v, q, fisom, a_rel, b_rel, ce_ptr, p_ptr, o_ptr",
                  "law(float(v), float(q), float(fisom), float(a_rel), float(b_rel), _ce(ce_ptr), _p(p_ptr))"),
    "ecc_hyperbola": ("q, fisom, a_rel, b_rel, ce_ptr, p_ptr, o_ptr",
                      "law(float(q), float(fisom), float(a_rel), float(b_rel), _ce(ce_ptr), _p(p_ptr))"),
    "see_force": ("l_see, p_ptr, o_ptr", "law(float(l_see), _p(p_ptr))"),
    "see_slack_length": ("p_ptr, o_ptr", "law(_p(p_ptr))"),
    "ser_damping": ("ce_ptr, p_ptr, o_ptr", "law(_ce(ce_ptr), _p(p_ptr))"),
    "ser_sde_force": ("dv, f_ce_pee, ce_ptr, p_ptr, o_ptr",
                      "law(float(dv), float(f_ce_pee), _ce(ce_ptr), _p(p_ptr))"),
    "core_f_isom": ("l_ce, ce_ptr, o_ptr", "law(float(l_ce), _ce(ce_ptr))"),
    "core_f_pee": ("l_ce, ce_ptr, o_ptr", "law(float(l_ce), _ce(ce_ptr))"),
    "core_hill_constants": ("l_ce, q, ce_ptr, o_ptr", "law(float(l_ce), float(q), _ce(ce_ptr))"),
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
            f"    return {rec}({', '.join(f'float(c[{i}])' for i in range(len(fields)))})", "",
            ""]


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


class TangentWarning(UserWarning):
    """A law cannot be differentiated automatically: its tangent wrapper takes central
    differences of the law along each direction (slower, and accurate to about 1e-6 only)."""


@dataclass
class _Tangents:
    """The tangent wrappers generated for one sub-model's laws."""

    vector: dict  # slot -> autodiff.VectorTangent of its law
    fallbacks: dict  # slot -> why its law has the central-difference wrapper (NotDifferentiable)
    tmp_rows: int  # workspace rows the laws' tangents need for their intermediate values


def _kinds(slot: str, n_state: int, fields: list) -> list:
    """The autodiff kinds of a law's arguments, in the order of its slot's arguments."""
    out = []
    for a in _law_args(slot):
        kind = _KIND.get(a, "float")
        if kind == "state":
            out.append(autodiff.tuple_kind(n_state))
        elif kind == "ce":
            out.append(autodiff.record_kind(abi.CE_FIELDS))
        elif kind == "p":
            out.append(autodiff.record_kind(fields or ["unused_"]))
        else:
            out.append(None if kind == "inactive" else "float")
    return out


def _ad_tangent_lines(slot: str, n_out: int, n_state: int) -> list[str]:
    """The body of a tangent wrapper calling its law's vector tangent ``vt_<slot>``
    (:func:`musclebench.kernel.autodiff.vector_tangent`): the records and the state viewed as
    for the law, the rows of R passed as the vector tangent takes them (an int per float, a
    tuple per state, the first row of a record), the workspace by its pointer (an array view
    would check every index for wraparound, which took more than half the lane loops' time)."""
    names = list(abi.TANGENT_ROWS[slot])
    values, rows = [], []
    for a in _law_args(slot):
        i = names.index(a)
        kind = _KIND.get(a, "float")
        if kind == "state":
            values.append("_x(x_ptr)")
            rows.append("(" + "".join(f"R[{i}] + {k}, " for k in range(n_state)) + ")")
        elif kind in ("ce", "p"):
            values.append(f"_{kind}({a}_ptr)")
            rows.append(f"R[{i}]")
        else:
            values.append(f"float({a})")
            rows.append("0" if kind == "inactive" else f"R[{i}]")
    io, it = names.index("out"), names.index("tmp")
    outs = [f"R[{io}] + {k}" for k in range(n_out)]
    lines = [f"    R = carray(R_ptr, {len(names)})",
             f"    r = vt_{slot}({', '.join(values + rows)}, W_ptr, ldw, nl, R[{it}], "
             f"{', '.join(outs)})"]
    if abi.LAW_ABI[slot][3] == 1:
        lines.append("    o[0] = r")
    else:
        lines += [f"    o[{k}] = r[{k}]" for k in range(n_out)]
    return lines + ["    return OK", "", ""]


def _vector_tangent(slot: str, law, n_state: int, fields: list):
    """The vector tangent of ``law`` in ``slot``'s tangent ABI (raises NotDifferentiable)."""
    kind = abi.LAW_ABI[slot][3]
    n_out = n_state if kind == "state" else kind
    try:
        params = list(inspect.signature(law).parameters)
    except (TypeError, ValueError):
        params = None
    kinds = _kinds(slot, n_state, fields)
    if params is not None and len(params) != len(kinds):
        raise autodiff.NotDifferentiable(
            f"{law.__module__}.{law.__qualname__}", f"it takes {len(params)} arguments, the "
            f"law {abi.LAW_ABI[slot][1]!r} takes {len(kinds)}")
    return autodiff.vector_tangent(law, kinds, out="float" if kind == 1 else n_out)


def _glue(submodel, n_state: int, laws: dict) -> tuple[str, _Tangents]:
    """The wrappers' module source and the laws' tangents (vector tangents generated by
    automatic differentiation; central differences for a law that cannot be differentiated)."""
    role = submodel.role
    fields = list(submodel.Parameters.model_fields)
    rec = _RECORD[role]
    lines = [
        f"# musclebench wrappers of {role} sub-model {submodel.name!r}: generated by",
        "# musclebench.kernel.submodel from the laws bound into its namespace. Do not edit.",
        f"# tangents: musclebench.kernel.autodiff {autodiff.GENERATOR_VERSION}",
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
                  f"    return ({''.join(f'float(c[{i}]), ' for i in range(n_state))})", "",
                  ""]
    record_fields = {"ce": list(abi.CE_FIELDS), "p": fields, "state": list(range(n_state))}
    vector, fallbacks = {}, {}
    for slot in slots_of(role):
        args, call = _CALLS[slot]
        kind = abi.LAW_ABI[slot][3]
        n_out = n_state if kind == "state" else kind
        body = [f"    o = carray(o_ptr, {n_out})"]
        if role != "core":
            lines += [f"def {slot}({args}):"] + body + [
                f"    r = {call.replace('law(', f'law_{slot}(')}"]
            if kind == 1:
                lines.append("    o[0] = r")
            else:
                lines += [f"    o[{i}] = r[{i}]" for i in range(n_out)]
            lines += ["    return OK", "", ""]
        if slot not in abi.TANGENT_ROWS:
            continue
        fd = _fd_tangent_lines(slot, n_out, record_fields, kind == 1)
        vt = None
        try:
            vt = _vector_tangent(slot, laws[slot], n_state, fields)
        except autodiff.NotDifferentiable as exc:
            fallbacks[slot] = str(exc)
        except Exception as exc:  # noqa: BLE001 - a generator bug must not stop the ICE
            fallbacks[slot] = (f"the tangent generator failed on it ({type(exc).__name__}: "
                               f"{exc}; please report this)")
        head = [f"def {slot}_vt({args}, W_ptr, ldw, nl, R_ptr):"] + body
        if vt is not None:
            vector[slot] = vt
            lines += head + _ad_tangent_lines(slot, n_out, n_state)
        else:
            lines += head + fd
        # central differences of the same law: the oracle, and the fallback where numba
        # cannot compile the generated tangent
        lines += [f"def {slot}_vt_fd({args}, W_ptr, ldw, nl, R_ptr):"] + body + fd
    tmp_rows = max([v.tmp_rows for v in vector.values()], default=0)
    return "\n".join(lines), _Tangents(vector, fallbacks, tmp_rows)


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
                # sorted, once each: a checkout holding its own .egg-info lists the
                # distribution twice when run from there, which gave another digest
                _dist_cache[pkg] = ",".join(sorted(set(versions)))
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
    tmp_rows
        Rows of the tangent workspace its laws' tangent wrappers use for intermediate values
        (the layout's ``law_tmp_rows`` is the largest over a combination).
    tangent_fallbacks
        ``{slot: reason}`` of the laws whose tangent wrapper takes central differences.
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
    tmp_rows: int = 0
    tangent_fallbacks: Optional[dict] = None


#: (sub-model, its laws' fingerprints, generator) -> (glue source, tangents); generating the
#: tangents parses and rewrites every law, so it is done once per process and sub-model.
_glue_cache: dict = {}
_glue_lock = threading.Lock()


def _source_and_laws(submodel) -> tuple[str, dict, tuple, int, str, _Tangents]:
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
    prints = {slot: fingerprint(f) for slot, f in laws.items()}
    key = (type(submodel), submodel.name, n_state, tuple(submodel.Parameters.model_fields),
           tuple(sorted(prints.items())), autodiff.GENERATOR_VERSION)
    with _glue_lock:
        cached = _glue_cache.get(key)
        if cached is None:
            cached = _glue_cache[key] = _glue(submodel, n_state, laws)
    src, tangents = cached
    from .. import __version__

    import numba

    h = hashlib.sha256(src.encode())
    with open(abi.__file__, "rb") as fh:
        h.update(fh.read())
    h.update(f"musclebench {__version__} numba {numba.__version__} "
             f"python {sys.version_info[:3]} {autodiff.GENERATOR_VERSION}".encode())
    for slot in sorted(laws):
        f = laws[slot]
        h.update(f"{slot}:{prints[slot]}:{distribution_version(f.__module__)}".encode())
    for slot in sorted(tangents.vector):
        h.update(tangents.vector[slot].source.encode())
    return src, laws, tuple(declared), n_state, h.hexdigest()[:24], tangents


def submodel_digest(submodel) -> str:
    """The hash identifying ``submodel``'s compiled wrappers (nothing is compiled)."""
    return _source_and_laws(submodel)[4]


def tangent_rows(submodel) -> int:
    """Workspace rows the tangent wrappers of ``submodel``'s laws use for intermediate values
    (nothing is compiled)."""
    return _source_and_laws(submodel)[5].tmp_rows


def _module(name: str, src: str, path: str, laws: dict, names: dict) -> types.ModuleType:
    mod = types.ModuleType(name)
    mod.__file__ = path
    mod.__dict__.update(names)
    mod.__dict__.update({f"law_{slot}": f for slot, f in laws.items()})
    sys.modules[name] = mod  # numba's cache re-imports the module of cached functions by name
    exec(compile(src, path, "exec"), mod.__dict__)
    return mod


def _wrapper(mod: types.ModuleType, name: str, tangents: str):
    """The wrapper ``name`` of the module; with ``tangents="fd"`` the central-difference
    version of a tangent wrapper (the test oracle)."""
    if tangents == "fd" and name.endswith("_vt"):
        return getattr(mod, name + "_fd")
    return getattr(mod, name)


def _check_tangents(tangents: str) -> None:
    if tangents not in ("ad", "fd"):
        raise ValueError(f"tangents must be 'ad' or 'fd', not {tangents!r}")


def python_wrappers(submodel, tangents: str = "ad") -> CompiledSubModel:
    """The sub-model's wrappers as plain Python (arrays instead of pointers); the tangent
    wrappers run the same generated code as the compiled ones (``tangents="fd"``: central
    differences instead, the oracle)."""
    _check_tangents(tangents)
    src, laws, declared, n_state, digest, tan = _source_and_laws(submodel)
    names = {"carray": jit.python_carray, "_inline": lambda f: f}
    names.update({f"vt_{slot}": v.function for slot, v in tan.vector.items()})
    mod = _module(f"musclebench_submodel_py_{digest}", src,
                  f"<musclebench wrappers of {submodel.role} {submodel.name}>", laws, names)
    return CompiledSubModel(submodel.role, submodel.name, digest,
                            {s: _wrapper(mod, s, tangents)
                             for s in wrapper_signatures(submodel.role)}, {},
                            laws, declared, False, n_state, tmp_rows=tan.tmp_rows,
                            tangent_fallbacks=dict(tan.fallbacks))


def compiled_wrappers(submodel, directory: Path, announce: Callable[[str], None],
                      tangents: str = "ad") -> CompiledSubModel:
    """The sub-model's wrappers compiled into C callbacks (machine code cached in
    ``directory``). Raises whatever numba raises for a law it cannot compile; a generated
    tangent numba cannot compile is replaced by central differences of its law (reported in
    ``tangent_fallbacks``)."""
    import numba

    _check_tangents(tangents)
    src, laws, declared, n_state, digest, tan = _source_and_laws(submodel)
    volatile: list[str] = []
    for f in laws.values():
        fingerprint(f, volatile=volatile)
    if volatile:  # a value the fingerprint cannot cover: no disk cache, compiled every process
        directory = cache.scratch_dir()
    path = directory / f"mbs_{digest}.py"
    if not path.exists():
        tmp = directory / f".mbs_{digest}.{os.getpid()}.tmp"
        tmp.write_text(src, encoding="utf-8")
        os.replace(tmp, path)
    marker = directory / f"mbs_{digest}.ok"
    if not marker.exists():
        why = "first use" if not volatile else (
            f"compiled in every process: {volatile[0]} cannot be fingerprinted")
        announce(f"musclebench: compiling {submodel.role} sub-model {submodel.name!r} ({why}; "
                 f"cached in {directory})")
    try:
        out = _compile_wrappers(submodel, src, laws, declared, n_state, digest, tan, path,
                                tangents, cached=not volatile)
    except Exception:  # noqa: BLE001 - a damaged cache: remove it and compile again, once
        if not cache.clear(cache.kernel_dir(path)):
            raise
        out = _compile_wrappers(submodel, src, laws, declared, n_state, digest, tan, path,
                                tangents, cached=not volatile)
    if not marker.exists():
        try:
            marker.write_text(f"{submodel.role} {submodel.name}\n")
        except OSError:
            pass
    return out


def _compile_wrappers(submodel, src, laws, declared, n_state, digest, tan, path: Path,
                      tangents: str, cached: bool) -> "CompiledSubModel":
    import numba

    memo: dict = {}
    inline = numba.njit(inline="always")
    jitted = {slot: jittable(f, inline, memo) for slot, f in laws.items()}
    names = {"carray": numba.carray, "_inline": inline}
    names.update({f"vt_{slot}": jittable(v.function, inline, memo)
                  for slot, v in tan.vector.items()})
    mod = _module(f"musclebench_submodel_{digest}", src, str(path), jitted, names)
    functions = {}
    fallbacks = dict(tan.fallbacks)
    for name, sig in wrapper_signatures(submodel.role).items():
        fn = _wrapper(mod, name, tangents)
        try:
            functions[name] = numba.cfunc(sig, cache=cached)(fn)
        except Exception as exc:  # noqa: BLE001 - a generated tangent falls back, with a reason
            slot = name[:-3]
            if fn is not getattr(mod, name, None) or slot not in tan.vector:
                raise
            fallbacks[slot] = (f"numba cannot compile its generated tangent "
                               f"({' '.join(str(exc).split())[:300]})")
            functions[name] = numba.cfunc(sig, cache=cached)(getattr(mod, name + "_fd"))
    return CompiledSubModel(submodel.role, submodel.name, digest, functions,
                            {s: f.address for s, f in functions.items()}, laws, declared, True,
                            n_state, path=path, tmp_rows=tan.tmp_rows,
                            tangent_fallbacks=fallbacks)


_warned: set = set()


def _warn_fallbacks(w: CompiledSubModel) -> None:
    """One :class:`TangentWarning` per sub-model whose laws have central-difference tangents."""
    if not w.tangent_fallbacks or (w.role, w.name, w.digest) in _warned:
        return
    _warned.add((w.role, w.name, w.digest))
    laws = "; ".join(f"law {abi.LAW_ABI[slot][1]!r}: {reason}"
                     for slot, reason in sorted(w.tangent_fallbacks.items()))
    warnings.warn(f"{w.role} sub-model {w.name!r}: no automatic derivatives for {laws}; its "
                  "tangent takes central differences of the law instead (slower, accurate to "
                  "about 1e-6)", TangentWarning, stacklevel=4)


_lock = threading.Lock()
_compiled: dict[tuple, CompiledSubModel] = {}


def wrappers_for(submodel, compiled: bool, directory: Optional[Path] = None,
                 announce: Callable[[str], None] = print, tangents: str = "ad"
                 ) -> CompiledSubModel:
    """The (cached) wrappers of ``submodel``; compiled ones raise numba's error if a law cannot
    be compiled (the caller falls back). A law without automatic derivatives gets
    central-difference tangents and one :class:`TangentWarning` per sub-model;
    ``tangents="fd"`` gives every law those (the oracle of the tests and benchmarks)."""
    key = (type(submodel), submodel.name, compiled, submodel_digest(submodel), tangents)
    with _lock:
        w = _compiled.get(key)
        if w is None:
            w = compiled_wrappers(submodel, directory, announce, tangents) if compiled else \
                python_wrappers(submodel, tangents)
            _compiled[key] = w
    if tangents == "ad":
        _warn_fallbacks(w)
    return w


__all__ = ["CompiledSubModel", "TangentWarning", "wrappers_for", "python_wrappers",
           "compiled_wrappers", "submodel_digest", "tangent_rows", "slots_of", "STUBS",
           "distribution_version", "ROLES"]
