"""The plugin contract, checked: what a sub-model's laws read, and the shape of what they return.

Two kinds of check (docs/plugins.md, "What musclebench checks"):

- **Static, when the plugin registers** (:func:`law_problems`): every law of every role takes
  the arguments the kernel passes, and every attribute it reads from its ``ce`` and ``p``
  records — directly, through a local alias, with ``getattr(p, "name")``, or in a helper
  function it passes them to — is a parameter of the core or of the sub-model, no law assigns
  to them, and every constant index of the activation state ``x`` is within ``state_names``. A
  misspelt ``p.tua`` is refused with the valid names instead of failing the first ICE. Laws
  whose source cannot be read are checked from their bytecode (direct reads only).
  :func:`require_valid` repeats this (and the parameter model's check) for sub-models used
  without a registry, when their kernel is composed.
- **The role contracts at a grid of states** (:func:`role_problems` at the default parameter
  values when the plugin registers; the same template functions of
  :mod:`musclebench.kernel.template` run compiled at the start of every ICE for the values
  it is given, so presets, ``--set`` and every step of a fit are covered): the eccentric branch
  is continuous with the concentric one at v = 0 and non-decreasing in v, the SEE is zero up to
  its slack length and non-decreasing, the SDE non-decreasing in the elongation rate (linear
  damping: ``0 <= R_SE <= 1``), the activation at rest at its initial state.
  :func:`diagnose` turns a kernel's contract status into the message naming the law, the state
  and the values; :func:`unbalanced` words the kernel's NOT_BALANCED (a root solve that found
  a jump of the force residual, not a root).
"""
from __future__ import annotations

import ast
import dis
import functools
import inspect
import math
import textwrap
import types
from collections import namedtuple
from typing import Callable, Iterable, Optional

from ..errors import PluginError
from ..model import elements
from ..model.elements import CEParameters
from ..model.roles import LAW_ARGUMENTS
from ..parameters import model_problems
from . import status, template
from .laws import laws_of

#: The record arguments of a law (by their name in :data:`LAW_ARGUMENTS`).
_RECORDS = ("ce", "p", "x")


# -- static: the attributes a law reads ---------------------------------------------------------
def _where(f: Callable) -> str:
    code = getattr(f, "__code__", None)
    line = f", line {code.co_firstlineno}" if code is not None else ""
    return f"{f.__module__}.{f.__qualname__}{line}"


def _plain(obj: object) -> Optional[types.FunctionType]:
    if isinstance(obj, staticmethod):
        obj = obj.__func__
    if isinstance(obj, types.FunctionType):
        return obj
    py = getattr(obj, "py_func", None)
    return py if isinstance(py, types.FunctionType) else None


def _resolve(f: types.FunctionType, node: ast.expr) -> Optional[types.FunctionType]:
    """The plain function a call's callee expression names (a global or closure name, or an
    attribute of a module or class bound to one), else ``None``."""
    if isinstance(node, ast.Name):
        code = f.__code__
        if node.id in code.co_freevars and f.__closure__:
            try:
                return _plain(f.__closure__[code.co_freevars.index(node.id)].cell_contents)
            except ValueError:  # an empty cell
                return None
        return _plain(f.__globals__.get(node.id))
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
        owner = f.__globals__.get(node.value.id)
        if isinstance(owner, (types.ModuleType, type)):
            return _plain(inspect.getattr_static(owner, node.attr, None))
    return None


def _function_node(f: types.FunctionType):
    """The AST of ``f`` (its ``def`` or ``lambda``), or ``None`` if its source is unavailable."""
    try:
        src = textwrap.dedent(inspect.getsource(f))
    except (OSError, TypeError):
        return None
    try:
        tree = ast.parse(src)
    except SyntaxError:  # e.g. a lambda in the middle of a longer expression: the bytecode
        return None
    names = f.__code__.co_varnames[: f.__code__.co_argcount]
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.Lambda)):
            if isinstance(node, ast.FunctionDef) and node.name != f.__name__:
                continue
            if isinstance(node, ast.Lambda) and f.__name__ != "<lambda>":
                continue
            if tuple(a.arg for a in node.args.posonlyargs + node.args.args) == names:
                return node
    return None


def _bound_names(node, bindings: dict[str, str]) -> dict[str, str]:
    """``bindings`` (local name → record) extended by plain aliases (``pp = p``); a name that
    is assigned anything else is dropped (its reads cannot be checked)."""
    out = dict(bindings)
    assigned: dict[str, list[ast.expr]] = {}
    for sub in ast.walk(node):
        if isinstance(sub, ast.Assign):
            for t in sub.targets:
                if isinstance(t, ast.Name):
                    assigned.setdefault(t.id, []).append(sub.value)
                elif isinstance(t, (ast.Tuple, ast.List)):
                    for e in t.elts:
                        if isinstance(e, ast.Name):
                            assigned.setdefault(e.id, []).append(ast.Constant(None))
        elif isinstance(sub, (ast.AugAssign, ast.AnnAssign)) and isinstance(sub.target, ast.Name):
            assigned.setdefault(sub.target.id, []).append(
                sub.value if sub.value is not None and isinstance(sub, ast.AnnAssign)
                else ast.Constant(None))
        elif isinstance(sub, (ast.For, ast.comprehension)) and isinstance(sub.target, ast.Name):
            assigned.setdefault(sub.target.id, []).append(ast.Constant(None))
        elif isinstance(sub, ast.NamedExpr):
            assigned.setdefault(sub.target.id, []).append(sub.value)
    changed = True
    while changed:
        changed = False
        for name, values in assigned.items():
            kinds = {out.get(v.id) if isinstance(v, ast.Name) else None for v in values}
            kind = kinds.pop() if len(kinds) == 1 else None
            if name in bindings and kind != bindings[name]:
                kind = None  # a record argument reassigned to something else
            if out.get(name) != kind:
                if kind is None:
                    out.pop(name, None)
                else:
                    out[name] = kind
                changed = True
    return out


def _index(node: ast.expr) -> Optional[int]:
    if isinstance(node, ast.Constant) and type(node.value) is int:
        return node.value
    if (isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub)
            and isinstance(node.operand, ast.Constant) and type(node.operand.value) is int):
        return -node.operand.value
    return None


def _reads(f: types.FunctionType, bindings: dict[str, str], seen: set
           ) -> Iterable[tuple[str, object, str, types.FunctionType]]:
    """(record, attribute or index, how, function) for every read of a record in ``f`` and in
    the helpers it passes records to; ``how`` is "read", "assign" or "index"."""
    key = (id(f), tuple(sorted(bindings.items())))
    if key in seen:
        return
    seen.add(key)
    node = _function_node(f)
    if node is None:
        yield from _bytecode_reads(f, bindings)
        return
    names = _bound_names(node, bindings)
    for sub in ast.walk(node):
        if isinstance(sub, ast.Attribute) and isinstance(sub.value, ast.Name) \
                and names.get(sub.value.id) in ("ce", "p"):
            how = "read" if isinstance(sub.ctx, ast.Load) else "assign"
            yield names[sub.value.id], sub.attr, how, f
        elif isinstance(sub, ast.Subscript) and isinstance(sub.value, ast.Name) \
                and names.get(sub.value.id) == "x":
            i = _index(sub.slice)
            if i is not None:
                yield "x", i, "index", f
        elif isinstance(sub, ast.Call):
            if isinstance(sub.func, ast.Name) and sub.func.id == "getattr" and len(sub.args) >= 2 \
                    and isinstance(sub.args[0], ast.Name) \
                    and names.get(sub.args[0].id) in ("ce", "p") \
                    and isinstance(sub.args[1], ast.Constant) and isinstance(sub.args[1].value, str):
                yield names[sub.args[0].id], sub.args[1].value, "read", f
                continue
            passed = {}
            for i, a in enumerate(sub.args):
                if isinstance(a, ast.Name) and a.id in names:
                    passed[i] = names[a.id]
            by_keyword = {k.arg: names[k.value.id] for k in sub.keywords
                          if k.arg and isinstance(k.value, ast.Name) and k.value.id in names}
            if not (passed or by_keyword):
                continue
            helper = _resolve(f, sub.func)
            if helper is None:
                continue
            params = helper.__code__.co_varnames[: helper.__code__.co_argcount]
            inner = {params[i]: kind for i, kind in passed.items() if i < len(params)}
            inner.update({k: v for k, v in by_keyword.items() if k in params})
            if inner:
                yield from _reads(helper, inner, seen)


def _bytecode_reads(f: types.FunctionType, bindings: dict[str, str]):
    """Direct attribute reads of the record arguments, for a law without source."""
    previous = None
    for ins in dis.get_instructions(f):
        if ins.opname in ("LOAD_ATTR", "LOAD_METHOD") and previous in bindings \
                and bindings[previous] in ("ce", "p"):
            yield bindings[previous], ins.argval, "read", f
        previous = None
        if ins.opname.startswith("LOAD_FAST"):
            previous = ins.argval[-1] if isinstance(ins.argval, tuple) else ins.argval


def law_problems(submodel: object) -> list[str]:
    """Every law of ``submodel`` that cannot take the kernel's arguments, or reads a parameter
    (``ce.*``, ``p.*``) or a state entry (``x[i]``) that does not exist; one message per problem,
    each naming the law and listing the valid names.

    Raises
    ------
    PluginError
        As :func:`musclebench.kernel.laws.laws_of` (missing laws, an instance attribute, a law
        that is not a static method).
    """
    role = submodel.role  # type: ignore[attr-defined]
    name = submodel.name  # type: ignore[attr-defined]
    fields = {"ce": list(CEParameters.model_fields),
              "p": list(submodel.Parameters.model_fields)}  # type: ignore[attr-defined]
    n_state = len(getattr(submodel, "state_names", ()))
    out = []
    for law, f in laws_of(submodel).items():
        if f is None:
            continue
        args = LAW_ARGUMENTS[role][law]
        try:
            inspect.signature(f).bind(*args)
        except TypeError:
            out.append(f"law {_where(f)} takes {inspect.signature(f)}, but the kernel calls it "
                       f"with the {len(args)} arguments ({', '.join(args)})")
            continue
        params = f.__code__.co_varnames[: f.__code__.co_argcount]
        bindings = {params[i]: a for i, a in enumerate(args) if a in _RECORDS and i < len(params)}
        reported = set()
        for record, attr, how, where in _reads(f, bindings, set()):
            inside = "" if where is f else f" (in its helper {_where(where)})"
            if record == "x":
                if not -n_state <= attr < n_state and (attr, where) not in reported:  # type: ignore
                    reported.add((attr, where))
                    out.append(f"law {_where(f)} reads x[{attr}]{inside}, but the state has "
                               f"{n_state} entr{'y' if n_state == 1 else 'ies'} "
                               f"({', '.join(submodel.state_names)})")  # type: ignore[attr-defined]
                continue
            if (record, attr, how, where) in reported:
                continue
            what = "core parameter" if record == "ce" else f"parameter of {role} {name!r}"
            known = fields[record]
            if how == "assign":
                reported.add((record, attr, how, where))
                out.append(f"law {_where(f)} assigns {record}.{attr}{inside}: parameter "
                           "records are read-only")
            elif attr not in known:
                reported.add((record, attr, how, where))
                out.append(f"law {_where(f)} reads {record}.{attr}{inside}, which is not a "
                           f"{what} ({record}: {', '.join(known) or 'none'})")
    return out


# -- the role contracts at a grid of states ----------------------------------------------------
def _role_namespace(submodel: object) -> dict[str, object]:
    """``{"<role>_contract": check}``: the template's role contract of ``submodel`` run
    uncompiled, ``check(ce, own)`` (see :func:`musclebench.kernel.compose.role_contract_check`)."""
    from .compose import role_contract_check

    return {f"{submodel.role}_contract": role_contract_check(submodel)}  # type: ignore[attr-defined]


def role_problems(submodel: object) -> list[str]:
    """The role contract of ``submodel`` at its default parameter values and the core's, at the
    grid of states the kernel checks at the start of every ICE (one message, or none)."""
    role = submodel.role  # type: ignore[attr-defined]
    ns = _role_namespace(submodel)
    ce, own = CEParameters(), submodel.Parameters()  # type: ignore[attr-defined]
    check = ns[f"{role}_contract"]
    args = (ce, own)
    try:
        found = check(*args)  # type: ignore[operator]
    except Exception:  # noqa: BLE001 - raising laws are reported where an ICE reaches them
        return []
    if found[0] == status.OK:
        return []
    return [describe(submodel, found, ce, "at its default parameter values", named=False)]


def _fmt(x: float) -> str:
    return f"{x:.6g}"


def describe(submodel: object, found: tuple, ce, values: str, named: bool = True) -> str:
    """The message for a contract violation ``found`` = (status, value, a, b, c) of a template
    check (see :func:`musclebench.kernel.template.eccentric_contract` and its siblings);
    ``named``: it starts with the role and name of the sub-model."""
    message = _describe(submodel, found, ce, values)
    if named:
        return message
    return message.split(": ", 1)[1]


def _describe(submodel: object, found: tuple, ce, values: str) -> str:
    st, value, a, b, c = found
    role, name = submodel.role, submodel.name  # type: ignore[attr-defined]
    laws = laws_of(submodel)
    head = f"{role} sub-model {name!r}"
    tail = " (docs/plugins.md, 'The three role contracts')"
    if st == status.ECC_DISCONTINUOUS:
        q, l_ce, v = a, b, c
        f = laws["force"] or laws["hyperbola"]
        qf = q * elements.f_isom(l_ce, ce)
        return (f"{head}: its law {f.__qualname__} is discontinuous at v = 0 {values}: "
                f"F_CE/F_max = {_fmt(value)} at v = {v:.3g} m/s (v -> 0+), but the concentric "
                f"branch ends at q*F_isom = {_fmt(qf)} (q = {q:.4g}, l_CE = {_fmt(l_ce)} m); an "
                f"eccentric branch must equal q*fisom at v = 0{tail}")
    if st == status.ECC_DECREASING:
        q, l_ce, v = a, b, c
        f = laws["force"] or laws["hyperbola"]
        if laws["hyperbola"] is not None and v == 0.0:
            return (f"{head}: its law {f.__qualname__} returned B_rel_e = {_fmt(value)} {values} "
                    f"(q = {q:.4g}, l_CE = {_fmt(l_ce)} m): an eccentric hyperbola needs "
                    f"B_rel_e < 0 (otherwise it has a pole at v = l_opt*B_rel_e > 0){tail}")
        return (f"{head}: its law {f.__qualname__} decreases with the lengthening speed "
                f"{values}: F_CE/F_max = {_fmt(value)} at v = {v:.3g} m/s is below its value at "
                f"a slower speed (q = {q:.4g}, l_CE = {_fmt(l_ce)} m); an eccentric branch must "
                f"not decrease with v, or the force equilibrium has several roots{tail}")
    if st == status.SEE_DECREASING:
        l_see, slack = a, b
        f = laws["see_force"]
        if l_see <= slack:
            return (f"{head}: its law {f.__qualname__} returned {_fmt(value)} N at l_SEE = "
                    f"{_fmt(l_see)} m {values}, not zero at or below its slack length "
                    f"{_fmt(slack)} m{tail}")
        return (f"{head}: its law {f.__qualname__} decreases with the SEE length {values}: "
                f"{_fmt(value)} N at l_SEE = {_fmt(l_see)} m is below its value at a shorter "
                f"length (slack length {_fmt(slack)} m); the SEE force must not decrease{tail}")
    if st == status.SDE_DECREASING:
        if laws["damping"] is not None:
            return (f"{head}: its law {laws['damping'].__qualname__} returned R_SE = "
                    f"{_fmt(value)} {values}: the force-independent share of linear damping "
                    f"must lie in [0, 1], or F_SDE changes sign with the force{tail}")
        f = laws["sde_force"]
        return (f"{head}: its law {f.__qualname__} decreases with the SEE elongation rate "
                f"{values}: {_fmt(value)} N at dv = {_fmt(a)} m/s (f_ce_pee = {_fmt(b)} N) is "
                f"below its value at a smaller dv; F_SDE must not decrease with dv, or the "
                f"force equilibrium has several roots{tail}")
    if st == status.NOT_AT_REST:
        f, x0 = laws["derivative"], laws["initial_state"]
        states = list(getattr(submodel, "state_names", ()))
        which = states[int(a)] if 0 <= int(a) < len(states) else f"state {int(a)}"
        return (f"{head}: its law {f.__qualname__} returned d{which}/dt = {_fmt(value)} with "
                f"sigma = 0 at the state its law {x0.__qualname__} returns {values} (with "
                f"sigma = 1: {_fmt(b)}): the initial state must be at rest, or the static "
                f"equilibrium every ICE starts from is not one{tail}")
    return f"{head}: contract status {st} {values}"


#: the kernel statuses of the grid check and the role whose law they concern
CONTRACT_ROLES = {status.ECC_DISCONTINUOUS: "eccentric", status.ECC_DECREASING: "eccentric",
                  status.SEE_DECREASING: "series", status.SDE_DECREASING: "series",
                  status.NOT_AT_REST: "activation"}


def records(comb, p) -> dict[str, tuple]:
    """The kernel's records (named tuples) of the parameter vector ``p`` of ``comb``."""
    out = {}
    offset = 0
    for group, model in comb.parameter_models().items():
        fields = list(model.model_fields)
        out[group] = namedtuple(f"{group}_record", fields or ["unused_"])(
            *([float(v) for v in p[offset:offset + len(fields)]] or [0.0]))
        offset += len(fields)
    return out


def unbalanced(comb, p, l_ce: float, q: float, residual: float, where: str) -> str:
    """The message for NOT_BALANCED at state (ℓ_CE, q) of an ICE with parameter vector ``p``:
    the force residual jumped across zero; if the eccentric branch does not start at q F_isom
    at this state (its law evaluated again here, uncompiled), it is named as the cause."""
    head = (f"{comb.name}: no CE velocity balances the forces {where}: the residual F_SEE + "
            f"F_SDE - F_CE - F_PEE jumps across zero instead of passing through it (it is "
            f"{residual:.6g} N where the solve settled), so a law is discontinuous in v there")
    force = laws_of(comb.eccentric)["force"]
    if p is None or force is None or not (l_ce > 0.0 and q > 0.0):
        return head + f" (the eccentric branch {comb.eccentric.name!r} or the series element " \
                      f"{comb.series.name!r}; docs/plugins.md, 'The three role contracts')"
    rec = records(comb, p)
    ce, pe = rec["ce"], rec["eccentric"]
    fi = elements.f_isom(l_ce, ce)
    a_rel, b_rel = elements.hill_constants(l_ce, q, ce)
    qf = q * fi
    v0 = template.CONTRACT_V[0] * ce.l_opt * b_rel
    try:
        f0 = force(v0, q, fi, a_rel, b_rel, ce, pe)
    except Exception:  # noqa: BLE001
        f0 = math.nan
    tol = template.CONTINUITY_RTOL * qf + template.CONTINUITY_ATOL * (qf + a_rel)
    if not abs(f0 - qf) <= tol:
        return (f"{head}: eccentric sub-model {comb.eccentric.name!r}: its law "
                f"{force.__qualname__} is discontinuous at v = 0: it returns F_CE/F_max = "
                f"{_fmt(f0)} as v -> 0+ (v = {v0:.3g} m/s), but the concentric branch ends at "
                f"q*F_isom = {_fmt(qf)}; an eccentric branch must equal q*fisom at v = 0 "
                f"(docs/plugins.md, 'The three role contracts')")
    return head + f" (the eccentric branch {comb.eccentric.name!r} for v > 0, or the series " \
                  f"element {comb.series.name!r}; docs/plugins.md, 'The three role contracts')"


def diagnose(comb, p, kernel_status: int) -> Optional[str]:
    """The message for a contract status the kernel returned at the start of an ICE with the
    parameter vector ``p``: the grid check rerun uncompiled, naming the law, state and values
    (``None`` if the uncompiled check does not reproduce it)."""
    role = CONTRACT_ROLES.get(kernel_status)
    if role is None or p is None:
        return None
    sub = comb.submodel(role)
    rec = records(comb, p)
    check = _role_namespace(sub)[f"{role}_contract"]
    try:
        found = check(rec["ce"], rec[role])  # type: ignore[operator]
    except Exception:  # noqa: BLE001
        return None
    if found[0] != kernel_status:
        return None
    return describe(sub, found, rec["ce"], "at the parameter values of this ICE")


_static: dict[tuple, tuple[str, ...]] = {}


def require_valid(submodel: object) -> None:
    """Raise :class:`PluginError` if the laws or parameter model of ``submodel`` break the
    static contract (what registration refuses; checked again for sub-models used without a
    registry, once per class, name, parameter model and states).

    Raises
    ------
    PluginError
        Naming every problem (:func:`law_problems`,
        :func:`musclebench.parameters.model_problems`).
    """
    laws_of(submodel)  # missing laws, instance attributes, laws taking self: raises
    model = submodel.Parameters  # type: ignore[attr-defined]
    key = (type(submodel), submodel.name, model,  # type: ignore[attr-defined]
           tuple(getattr(submodel, "state_names", ())))
    found = _static.get(key)
    if found is None:
        found = tuple(f"invalid parameter model {model.__module__}.{model.__qualname__}: {p}"
                      for p in model_problems(model))
        found = found or tuple(law_problems(submodel))
        _static[key] = found
    if found:
        raise PluginError(f"{submodel.role} {submodel.name!r}: " + "; ".join(found))  # type: ignore


def check_submodel(submodel: object) -> list[str]:
    """Every problem :func:`law_problems` and :func:`role_problems` find (the second only if
    the first finds none)."""
    try:
        problems = law_problems(submodel)
    except PluginError as exc:
        return [str(exc)]
    if problems:
        return problems
    return role_problems(submodel)


__all__ = ["law_problems", "role_problems", "check_submodel", "require_valid", "diagnose",
           "describe", "records", "CONTRACT_ROLES"]
