"""Finding a sub-model's laws, fingerprinting their source, and preparing them for numba.

A law is a ``@staticmethod`` found through the sub-model's class hierarchy, so a subclass that
overrides a law always runs its override; of two alternative laws (``force`` and
``hyperbola``, ``sde_force`` and ``damping``) the most derived definition wins. The
fingerprint of a law covers its own source (or bytecode), the values it reads from its module,
its closure and its defaults (lookup tables included, by value) and, recursively, the helper
functions it calls, so that editing any of
them yields a new kernel rather than stale code.
"""
from __future__ import annotations

import hashlib
import inspect
import enum
import marshal
import types
import uuid
from typing import Callable, Optional

import numpy as np

from ..errors import PluginError
from ..model.roles import ALTERNATIVES, LAWS

_SCALARS = (bool, int, float, complex, str, bytes, type(None))


def _definition(submodel: object, name: str) -> Optional[tuple[int, type, object]]:
    """(position in the class's MRO, class, attribute) of the most derived class that defines
    ``name``, or ``None`` if none does."""
    for depth, klass in enumerate(type(submodel).__mro__):
        if name in vars(klass):
            return depth, klass, vars(klass)[name]
    return None


def law_function(submodel: object, name: str) -> Optional[Callable]:
    """The law ``name`` of ``submodel`` as a plain function, or ``None`` if not declared.

    Raises
    ------
    PluginError
        If the attribute is something other than a static method (a method taking ``self``
        cannot be compiled) or ``None``, or if it is set on the instance rather than the class
        (the kernel is composed from the class's laws, so an instance attribute would be
        silently ignored).
    """
    if name in getattr(submodel, "__dict__", {}):
        raise PluginError(
            f"{submodel.role} {submodel.name!r}: law {name!r} is set on the instance; laws are "  # type: ignore[attr-defined]
            "@staticmethods of the class (define it in a subclass)"
        )
    found = _definition(submodel, name)
    if found is None:
        return None
    _, klass, attr = found
    if attr is None:
        return None
    if isinstance(attr, staticmethod):
        return attr.__func__
    where = f"{klass.__module__}.{klass.__qualname__}.{name}"
    raise PluginError(
        f"{submodel.role} {submodel.name!r}: law {name!r} ({where}) must be a "  # type: ignore[attr-defined]
        "@staticmethod of floats (laws take no self)"
    )


def laws_of(submodel: object) -> dict[str, Optional[Callable]]:
    """Every law of the role of ``submodel``, ``None`` where an optional one is not declared or
    is overridden by an alternative.

    Of each group of alternative laws (:data:`musclebench.model.roles.ALTERNATIVES`, e.g.
    ``force`` and ``hyperbola``) exactly one is returned: the one defined in the most derived
    class of the sub-model's hierarchy, so a subclass of a hyperbola branch that defines
    ``force`` runs its ``force``.

    Raises
    ------
    PluginError
        If a required law is missing, none of a group of alternatives is declared, or one class
        defines two alternatives (which one is meant cannot be told).
    """
    role = submodel.role  # type: ignore[attr-defined]
    out = {name: law_function(submodel, name) for name, _ in LAWS[role]}
    missing = [n for n, required in LAWS[role] if required and out[n] is None]
    for group in ALTERNATIVES[role]:
        defined = []
        for law in group:
            if out[law] is not None:
                depth, klass, _ = _definition(submodel, law)  # type: ignore[misc]
                defined.append((depth, klass, law))
        if not defined:
            missing.append(f"{group[0]} (or {' or '.join(group[1:])})")
            continue
        depth = min(d for d, _, _ in defined)
        winners = [(klass, law) for d, klass, law in defined if d == depth]
        if len(winners) > 1:
            klass = winners[0][0]
            names = " and ".join(repr(law) for _, law in winners)
            raise PluginError(
                f"{role} {submodel.name!r}: {klass.__module__}.{klass.__qualname__} defines "  # type: ignore[attr-defined]
                f"both laws {names}, which are alternatives; define only one (set the other to "
                "None)")
        for _, _, law in defined:
            if law != winners[0][1]:
                out[law] = None
    if missing:
        raise PluginError(
            f"{role} {submodel.name!r} does not define the law(s) {', '.join(missing)}"  # type: ignore[attr-defined]
        )
    return out


def _global_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return names


def _plain(obj: object) -> Optional[types.FunctionType]:
    """The Python function behind ``obj`` (a function or a numba dispatcher), else None."""
    if isinstance(obj, types.FunctionType):
        return obj
    py = getattr(obj, "py_func", None)
    return py if isinstance(py, types.FunctionType) else None


#: Stands for a value that cannot be hashed by value, in this process only (see fingerprint).
_PROCESS_NONCE = uuid.uuid4().hex


def fingerprint(func: Callable, _seen: Optional[set] = None, *,
                volatile: Optional[list[str]] = None) -> str:
    """A hash of everything ``func`` computes with: its source (or bytecode), its defaults and
    closure, the module-level values it reads and, recursively, the helper functions it calls.

    numba freezes the values a compiled function reads from its globals, its closure and the
    attributes of modules it names as compile-time constants, so each is hashed by value
    (numbers, strings, numpy arrays by dtype, shape and bytes, tuples and named tuples
    recursively, enum members, ...): a changed lookup table gives a new kernel, never the old
    machine code. A value that cannot be hashed by value (an arbitrary object) is hashed as
    unique to this process, and its name is appended to ``volatile``: the kernel is then
    compiled anew in every process rather than risk being stale.
    """
    seen = _seen if _seen is not None else set()
    h = hashlib.sha256()
    f = _plain(func)
    if f is None:
        h.update(f"{type(func).__module__}.{type(func).__qualname__}".encode())
        return h.hexdigest()
    if id(f) in seen:  # already hashed higher up (recursion, or a helper used twice)
        h.update(f"{f.__module__}.{f.__qualname__}".encode())
        return h.hexdigest()
    seen.add(id(f))
    h.update(f"{f.__module__}.{f.__qualname__}".encode())
    try:
        h.update(inspect.getsource(f).encode())
    except (OSError, TypeError):
        h.update(marshal.dumps(f.__code__))
    names = _global_names(f.__code__)
    where = f"{f.__module__}.{f.__qualname__}"
    h.update(_value_digest(f.__defaults__, names, seen, volatile, f"{where} defaults").encode())
    h.update(_value_digest(f.__kwdefaults__, names, seen, volatile, f"{where} defaults").encode())
    cells = tuple(c.cell_contents if _has_contents(c) else None for c in f.__closure__ or ())
    h.update(_value_digest(cells, names, seen, volatile, f"{where} closure").encode())
    for name in sorted(names):
        if name not in f.__globals__:
            continue
        value = f.__globals__[name]
        h.update(f"{name}={_value_digest(value, names, seen, volatile, f'{where}: {name}')}"
                 .encode())
    return h.hexdigest()


def _has_contents(cell) -> bool:
    try:
        cell.cell_contents
    except ValueError:  # an empty cell
        return False
    return True


def _value_digest(value: object, names: set[str], seen: set,
                  volatile: Optional[list[str]], where: str, depth: int = 0) -> str:
    """A text that changes whenever ``value`` would compile differently (see fingerprint);
    ``names``: the names the function's code uses (the attributes read from a module)."""
    if depth > 20:
        return _volatile(value, volatile, where)
    t = type(value)
    tname = f"{t.__module__}.{t.__qualname__}"
    if value is None or t in _SCALARS:
        return f"{tname}:{value!r}"
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            return _volatile(value, volatile, where)
        data = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()
        return f"ndarray:{value.dtype.str}:{value.shape}:{data}"
    if isinstance(value, np.generic):
        return f"{tname}:{value.dtype.str}:{value.tobytes().hex()}"
    if isinstance(value, np.dtype):
        return f"dtype:{value.str}"
    if isinstance(value, enum.Enum):
        inner = _value_digest(value.value, names, seen, volatile, where, depth + 1)
        return f"{tname}.{value.name}:{inner}"
    if isinstance(value, (bool, int, float, complex, str, bytes)):  # subclasses
        return f"{tname}:{value!r}"
    if isinstance(value, (tuple, list)):
        items = ",".join(_value_digest(v, names, seen, volatile, where, depth + 1)
                         for v in value)
        fields = getattr(t, "_fields", None)
        return f"{tname}{fields!r}({items})"
    if _plain(value) is not None:
        return f"function:{fingerprint(value, seen, volatile=volatile)}"
    if isinstance(value, types.ModuleType):
        key = ("module", id(value), frozenset(names))  # a helper may read other attributes
        if key in seen:
            return f"module:{value.__name__}"
        seen.add(key)  # type: ignore[arg-type]
        parts = [f"module:{value.__name__}"]
        attrs = vars(value)  # not getattr: a lazy module attribute would be imported
        for attr in sorted(names):
            if not attr.startswith("__") and attr in attrs:
                inner = _value_digest(attrs[attr], names, seen, volatile, f"{where}.{attr}",
                                      depth + 1)
                parts.append(f"{attr}={inner}")
        return ";".join(parts)
    if isinstance(value, type):
        if issubclass(value, enum.Enum):
            members = ",".join(
                f"{m.name}={_value_digest(m.value, names, seen, volatile, where, depth + 1)}"
                for m in value)
            return f"enum:{value.__module__}.{value.__qualname__}({members})"
        return f"class:{value.__module__}.{value.__qualname__}{getattr(value, '_fields', '')!r}"
    if isinstance(value, (types.BuiltinFunctionType, np.ufunc)):
        return f"builtin:{getattr(value, '__module__', '')}.{value.__name__}"
    if tname.startswith("numba.core.types."):  # a numba type (a cast): named canonically
        return f"{tname}:{value!r}"
    return _volatile(value, volatile, where)


def _volatile(value: object, volatile: Optional[list[str]], where: str) -> str:
    if volatile is not None:
        volatile.append(f"{where} ({type(value).__module__}.{type(value).__qualname__})")
    return f"volatile:{_PROCESS_NONCE}:{id(value)}"


def jittable(func: Callable, jit: Callable, _memo: Optional[dict[int, Callable]] = None
             ) -> Callable:
    """A numba dispatcher for ``func`` whose helper functions are compiled too.

    Helpers are the plain Python functions the law reads from its module globals; they are
    replaced, in a copy of the globals, by their own compiled versions (recursively), so a law
    may call ordinary helpers of its module without decorating them.
    """
    memo = _memo if _memo is not None else {}
    f = _plain(func)
    if f is None:
        return func
    if id(f) in memo:
        return memo[id(f)]
    helpers = {}
    for name in _global_names(f.__code__):
        value = f.__globals__.get(name)
        if _plain(value) is not None:
            helpers[name] = value
    g = f
    if helpers:
        globs = dict(f.__globals__)
        memo[id(f)] = None  # type: ignore[assignment]  # recursion guard
        for name, value in helpers.items():
            globs[name] = jittable(value, jit, memo)
        g = types.FunctionType(f.__code__, globs, f.__name__, f.__defaults__, f.__closure__)
        g.__qualname__ = f.__qualname__
        g.__module__ = f.__module__
    out = jit(g)
    memo[id(f)] = out
    return out
