"""Finding a sub-model's laws, fingerprinting their source, and preparing them for numba.

A law is a ``@staticmethod`` found through the sub-model's class hierarchy, so a subclass that
overrides a law always runs its override. The fingerprint of a law covers its own source (or
bytecode), the values of the module-level constants it reads and, recursively, the helper
functions it calls, so that editing any of them yields a new kernel rather than stale code.
"""
from __future__ import annotations

import hashlib
import inspect
import marshal
import types
from typing import Callable, Optional

from ..errors import PluginError
from ..model.roles import LAWS

_SCALARS = (bool, int, float, complex, str, bytes, type(None))


def law_function(submodel: object, name: str) -> Optional[Callable]:
    """The law ``name`` of ``submodel`` as a plain function, or ``None`` if not declared.

    Raises
    ------
    PluginError
        If the attribute is something other than a static method (a method taking ``self``
        cannot be compiled) or ``None``.
    """
    for klass in type(submodel).__mro__:
        if name in vars(klass):
            attr = vars(klass)[name]
            if attr is None:
                return None
            if isinstance(attr, staticmethod):
                return attr.__func__
            where = f"{klass.__module__}.{klass.__qualname__}.{name}"
            raise PluginError(
                f"{submodel.role} {submodel.name!r}: law {name!r} ({where}) must be a "  # type: ignore[attr-defined]
                "@staticmethod of floats (laws take no self)"
            )
    return None


def laws_of(submodel: object) -> dict[str, Optional[Callable]]:
    """Every law of the role of ``submodel``, ``None`` where an optional one is not declared.

    Raises
    ------
    PluginError
        If a required law is missing or the role's alternatives are both missing.
    """
    role = submodel.role  # type: ignore[attr-defined]
    out = {name: law_function(submodel, name) for name, _ in LAWS[role]}
    missing = [n for n, required in LAWS[role] if required and out[n] is None]
    if role == "eccentric" and out["force"] is None and out["hyperbola"] is None:
        missing.append("force (or hyperbola)")
    if role == "series" and out["damping"] is None and out["sde_force"] is None:
        missing.append("sde_force (or damping)")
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


def fingerprint(func: Callable, _seen: Optional[set[int]] = None) -> str:
    """A hash of everything ``func`` computes with: its source (or bytecode), its defaults, the
    module-level constants it reads and, recursively, the helper functions it calls."""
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
    h.update(repr(f.__defaults__).encode())
    for name in sorted(_global_names(f.__code__)):
        if name not in f.__globals__:
            continue
        value = f.__globals__[name]
        if isinstance(value, _SCALARS) or (isinstance(value, tuple)
                                           and all(isinstance(v, _SCALARS) for v in value)):
            h.update(f"{name}={value!r}".encode())
        elif _plain(value) is not None:
            h.update(f"{name}:{fingerprint(value, seen)}".encode())
        elif isinstance(value, types.ModuleType):
            h.update(f"{name}->{value.__name__}".encode())
        else:
            h.update(f"{name}~{type(value).__module__}.{type(value).__qualname__}".encode())
    return h.hexdigest()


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
