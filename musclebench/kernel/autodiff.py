"""Forward-mode automatic differentiation of the scalar laws, source to source.

The function :func:`tangent` turns a law ``f(a1, …, an)`` (a plain function of floats, tuples of floats and
parameter records, as described in :mod:`musclebench.model.roles`) into a new plain Python
function ``f_jvp(a1, …, an, a1_d, …, an_d) -> (out, out_d)``: the primal result, bit for bit
what ``f`` returns, and its directional derivative along the tangent inputs (a
Jacobian-vector product), of the same structure as ``out``. The tangent of a float argument is
a float, of a tuple argument a tuple of the same length, of a parameter record a record of the
same type holding the tangent of each field (``p.tau`` → ``p_d.tau``). The generated code uses
only floats, tuples and records, so it compiles with numba in nopython mode (and inlines,
``numba.njit(inline="always")``) exactly like the primal; compile it as the kernel compiles a
law, with :func:`musclebench.kernel.laws.jittable`, which compiles the tangents of the helpers
it calls with it. Uncompiled it gives the same numbers.

How the code is generated
-------------------------
The law's source (``inspect.getsource``) is parsed and rewritten statement by statement into
three-address form: every compound subexpression is computed once into a temporary, its
tangent right after it from the primal values already computed (``t = a / b`` then
``t_d = (a_d - t * b_d) / b``). Control flow (``if``/``elif``/``else``, ``for … in range``,
``while``, ``break``, ``continue``, ``return``, ``raise``, ``assert``) is kept as it is, so the
primal takes exactly the path and the operations of the law; conditional expressions become
``if`` statements, so only the taken branch is evaluated, as in the law. An activity analysis
leaves out the tangent of everything that cannot depend on the inputs (literals, module
constants, comparisons, integer results), so the tangent code is only what the derivative
needs. The generated source is kept in :mod:`linecache` (tracebacks, ``inspect.getsource``
and :func:`musclebench.kernel.laws.fingerprint` work on it) and on the function as
``__musclebench_source__``.

What a law may contain
----------------------
- arithmetic ``+ - * / ** // %`` and unary ``-``/``+`` on floats (``//``, ``%``'s quotient and
  bit operations have zero derivative); comparisons, ``and``/``or``/``not``, ``is`` in
  conditions; tuples (packing, unpacking, subscripts with constant or computed indices,
  slices, concatenation); attribute access on parameter records (arguments and locals); local
  variables reassigned anywhere; augmented assignments; docstrings, ``pass``;
- module-level constants (numbers, tuples, named tuples, numpy arrays such as lookup tables,
  also subscripted with computed indices): zero tangent;
- calls of helper functions found in the law's module globals (or numba dispatchers of them,
  through ``.py_func``), also through a module attribute (``elements.power``), with
  positional or keyword arguments and defaults: differentiated recursively (memoised; recursion
  is fine) and called as their tangents;
- ``math`` functions and their numpy scalar equivalents: ``exp expm1 exp2 log (1 or 2 arguments)
  log1p log2 log10 sqrt cbrt pow sin cos tan asin acos atan atan2 sinh cosh tanh asinh acosh
  atanh erf erfc hypot fabs copysign radians degrees``, numpy ``power square reciprocal
  absolute negative positive minimum maximum fmin fmax arcsin arccos arctan arctan2 arcsinh
  arccosh arctanh deg2rad rad2deg``; builtins ``abs min max pow float`` (``min``/``max`` with
  any number of arguments); with zero derivative: ``int bool round len math.floor ceil trunc
  isfinite isnan isinf isclose`` and numpy ``floor ceil trunc rint sign isfinite isnan isinf``;
  ``math``/numpy constants (``math.pi``, ``math.inf`` …);
- ``raise`` and ``assert`` statements (kept as they are: the tangent raises exactly where the
  law raises), expression statements such as ``print(...)`` (run as in the law).

Anything else raises :class:`NotDifferentiable`, naming the function, its file and line and the
construct: calls of other functions or methods, ``lambda``, generators, closures, nested
functions, ``global``/``nonlocal``, ``try``, ``with``, lists, dicts, sets, comprehensions,
string values, assignments to items or attributes, attribute access on anything but a
parameter record or a module, loops over anything but ``range(...)`` or a constant tuple, a
law whose source is unavailable.

Rules at non-differentiable and singular points
-----------------------------------------------
- A branch on ``<``, ``<=``, ``>``, ``>=`` (and ``abs``, ``min``/``max``): the derivative of the
  branch taken, i.e. one-sided at the boundary. ``abs(u)`` has the derivative of ``u`` for
  ``u >= 0`` (also at 0) and of ``-u`` below; ``min``/``max`` the derivative of the argument they
  return, which at a tie is the first of the tied arguments (as Python returns it).
- A branch on ``==`` or ``!=`` between differentiated values (``if n == 2.0: return x * x``,
  the fast paths of :func:`musclebench.model.elements.power`): where the equality holds but the
  direction moves off it (the two sides have different tangents), the branch taken holds only
  at that single point of the line, and its derivative is in general wrong (``x * x`` does not
  depend on ``n``; ``x ** n`` does). There the tangent is that of the path taken when the
  equality fails (the *generic* path), the primal is still the law's own (it is recomputed by
  calling the law), so the numbers are bit for bit the law's. Where the direction keeps the
  equality (equal tangents, e.g. a constant exponent) the branch taken is used. If the generic
  path fails at that point (divides by zero), the tangent raises ``ZeroDivisionError``;
  ``Differentiator(equality="taken")`` uses the branch taken everywhere instead.
- A derivative that is infinite or undefined where the primal is fine gives 0 where the
  corresponding tangent is 0, never NaN, and never raises where the primal does not:
  ``x ** c`` at ``x = 0`` (0 for ``c > 1``, ``±inf`` times the tangent for ``c < 1``), the
  exponent part of ``x ** y`` (``log(x)`` is evaluated only for ``x > 0`` and a non-zero
  tangent of ``y``; NaN for ``x <= 0`` and a non-zero tangent, where it is undefined), ``sqrt``
  at 0, ``log`` at 0, ``asin``/``acos``/``atanh`` at ±1, ``atan2``/``hypot`` at the origin.
- ``//``, ``int``, ``round``, ``floor`` and their kind: zero (piecewise constant).
- The chain rule composes the rules above: where a zero primal meets an infinite partial
  derivative, as in ``x * math.sqrt(x)`` at ``x = 0``, the product rule gives 0 · inf = NaN
  (as any automatic differentiation does). :func:`musclebench.model.elements.power` has an
  exact hand-written tangent (:data:`CUSTOM_TANGENTS`), 0 there.

Which arguments get tangents
----------------------------
The tangent of an argument is read only where the argument enters a differentiable operation:
an integer or boolean argument used as a count, an index or in conditions never has its
tangent read; one used in arithmetic (``n * x``) needs a zero tangent in the call (``0.0``), or
its name in ``inactive``. Parameters listed in ``inactive`` are treated as scalar constants and
their tangent arguments are never read.

Vector tangents
---------------
The function :func:`vector_tangent` generates the multi-lane form the kernel's tangent wrappers call
(:mod:`musclebench.kernel.submodel`): for the *kinds* of a law's arguments (float, inactive,
a tuple of floats such as the activation state, a parameter record with given fields) a
function ``f(args, rows, W, ldw, nl, tmp, outs) -> out`` that returns the primal, computed
once in scalars exactly as :func:`tangent` computes it (bit for bit the law's), and writes the
derivatives of its outputs along ``nl`` directions ("lanes") into rows of the workspace ``W``
(row r, lane c at ``W[r * ldw + c]``) from the arguments' tangents in their rows. It reuses
this module's generator: the same activity analysis, the same rules (an operation's partial
derivatives are the rule's tangent with a unit tangent in place of each operand's), safe
derivatives, the ``==`` rule and the hand-written helpers (:data:`CUSTOM_PARTIALS`). The
tangent of a scalar is kept as a linear combination of rows whose coefficients are computed
in scalars before any loop; it is written into a row, one loop over the lanes, only where one
is needed: a variable assigned in several places or in a loop (a variable assigned once at
the top of the function keeps its combination), an output, a helper's argument. A safe rule's
term (a partial that may be infinite or undefined) counts only in the lanes where its operand's
tangent is non-zero, as in the scalar tangent. The ``==`` rule is decided lane by lane: if every
lane leaves the equality the generic path is taken, if none does the branch taken; otherwise
the function is recomputed one lane at a time. Helpers get vector functions of their own,
called with the rows past the caller's (so their temporaries never overwrite a live row);
The attribute :attr:`VectorTangent.tmp_rows` is the workspace a law needs. On top of what :func:`tangent`
refuses, a vector tangent refuses recursion (its workspace could not be bounded) and tuples
whose structure is only known at run time (slices with computed bounds, tuples of tuples
indexed at run time).

How the kernel compiler uses it
-------------------------------
A :class:`Differentiator` with a ``namespace`` (the dictionary of a generated kernel module)
differentiates template functions of that module: calls of a name ``g`` become calls of
The name :func:`jvp_name` ``(g)`` = ``g_jvp``, resolved in the namespace at run time, and every tangent
it generates for a callee found there is bound into the namespace under that name
(:attr:`Differentiator.bound` lists them). A callee whose globals are the namespace (or those of
the template function asked for) is a template function and differentiated the same way; any
other (a plugin law bound under ``see_force``, a core law) is differentiated in its own module
globals. :data:`GENERATOR_VERSION` changes with this module's source, for the kernel hash.
"""
from __future__ import annotations

import ast
import builtins
import hashlib
import inspect
import itertools
import linecache
import math
import re
import textwrap
import types
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterable, Iterator, MutableMapping, Optional, Union

import numpy as np

from ..errors import MusclebenchError
from ..model.elements import power

__all__ = ["Differentiator", "GENERATOR_VERSION", "NotDifferentiable", "VectorTangent", "jvp_name",
           "record_kind", "tangent", "tuple_kind", "vector_tangent"]

#: Changes whenever this generator's source changes; the kernel compiler puts it into the hash
#: of a kernel whose code contains generated tangents.
GENERATOR_VERSION = "autodiff-1-" + hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:16]


class NotDifferentiable(MusclebenchError):
    """A function (or a helper it calls) uses a construct :func:`tangent` cannot differentiate.

    Attributes
    ----------
    function
        ``module.qualname`` of the function whose source has the construct.
    filename, lineno
        Where (``lineno`` is ``None`` when the source itself is unavailable).
    construct
        What is not supported there.
    """

    def __init__(self, function: str, construct: str, filename: Optional[str] = None,
                 lineno: Optional[int] = None, line: str = "", via: Iterable[str] = ()):
        self.function = function
        self.construct = construct
        self.filename = filename
        self.lineno = lineno
        self.line = line
        self.via = tuple(via)
        where = function
        if filename is not None and lineno is not None:
            where += f" ({filename}, line {lineno}"
            where += f": {line.strip()!r})" if line.strip() else ")"
        elif filename is not None:
            where += f" ({filename})"
        chain = "".join(f"{v}, which calls " for v in self.via)
        super().__init__(f"{chain}{where} cannot be differentiated: {construct}")

    def called_from(self, caller: str) -> "NotDifferentiable":
        """The same problem, reported as reached through ``caller`` (a calling function)."""
        return NotDifferentiable(self.function, self.construct, self.filename, self.lineno,
                                 self.line, (caller,) + self.via)


def jvp_name(name: str) -> str:
    """The name under which the tangent of the function bound as ``name`` is bound in a
    namespace (``see_force`` → ``see_force_jvp``)."""
    return name + "_jvp"


def tangent(func: Callable, namespace: Optional[MutableMapping[str, object]] = None, *,
            name: Optional[str] = None, inactive: Iterable[str] = ()) -> types.FunctionType:
    """The forward-mode tangent ``f_jvp(a1, …, an, a1_d, …, an_d) -> (out, out_d)`` of ``func``.

    Parameters
    ----------
    func
        A plain function (or a numba dispatcher of one) whose source is available.
    namespace
        ``None``: names in ``func`` are resolved in its module globals and the tangent is a
        standalone function (its helpers' tangents bound in a private copy of the globals).
        A dictionary: ``func`` is a template function of that namespace (see
        :class:`Differentiator`): names are resolved there, callee tangents are called as
        :func:`jvp_name` of the callee's name and bound there, and the tangent itself is bound
        as ``jvp_name(name or func.__name__)``.
    name
        The name ``func`` is bound under in ``namespace`` (default ``func.__name__``).
    inactive
        Parameters treated as constants (scalars) whose tangent arguments are not read.

    Returns
    -------
    function
        A plain Python function; compile it with :func:`musclebench.kernel.laws.jittable`.

    Raises
    ------
    NotDifferentiable
        If ``func`` or a helper it calls uses an unsupported construct (see the module
        documentation), naming the function, the line and the construct.
    """
    return Differentiator(namespace).tangent(func, name=name, inactive=inactive)


def _power_partials(x: float, n: float) -> tuple[float, float, float]:
    """:func:`musclebench.model.elements.power` and its partial derivatives, written by hand:
    those of ``x ** n`` (what the generated tangent gives by the == rule, at a fraction of its
    compile time). Returns (y, dy/dx, dy/dn); a partial that is infinite or undefined (NaN)
    counts only where its direction is non-zero (see :data:`CUSTOM_PARTIALS`)."""
    y = power(x, n)
    if x != 0.0:
        dx = n * (y / x)
    elif n > 1.0 or n == 0.0:
        dx = 0.0
    elif n == 1.0:
        dx = 1.0
    else:
        dx = math.inf
    if x > 0.0:
        dn = math.log(x) * y
    elif y != 0.0:
        dn = math.nan
    else:
        dn = 0.0
    return y, dx, dn


def _power_jvp(x: float, n: float, x_d: float, n_d: float) -> tuple[float, float]:
    """Tangent of :func:`musclebench.model.elements.power` from its hand-written partial
    derivatives (:func:`_power_partials`)."""
    y, dx, dn = _power_partials(x, n)
    d = dx * x_d if x_d != 0.0 else 0.0
    if n_d != 0.0:
        d += dn * n_d
    return y, d


#: Hand-written tangents used instead of generated ones (same signature and semantics), for
#: helpers called so often that their generated tangent's compile time matters.
CUSTOM_TANGENTS: dict[Callable, Callable] = {power: _power_jvp}
_power_jvp.__musclebench_primal__ = power  # type: ignore[attr-defined]
#: The same helpers' primal and partial derivatives, ``f(args) -> (out, d out/d arg1, …)``, for
#: the vector tangents (one source for both): a term counts only where its argument's tangent
#: is non-zero, so an infinite or undefined partial never turns a zero direction into NaN.
CUSTOM_PARTIALS: dict[Callable, Callable] = {power: _power_partials}


def _plain(obj: object) -> Optional[types.FunctionType]:
    if isinstance(obj, types.FunctionType):
        return obj
    py = getattr(obj, "py_func", None)
    return py if isinstance(py, types.FunctionType) else None


def _qualified(f: types.FunctionType) -> str:
    return f"{f.__module__}.{f.__qualname__}"


# ---- rules of the functions with a derivative --------------------------------------------------
def _safe_div(n: str, m: str, z: Optional[str] = None) -> str:
    """n / m, guarded: where m is 0, 0 if z (default n; a factor of n) is 0, else ±inf."""
    z = n if z is None else z
    return f"({n} / {m} if {m} != 0.0 else (0.0 if {z} == 0.0 else {z} * _ad_math.inf))"


# t = f(u): tangent templates in u (argument), t (result), d (tangent of u)
_UNARY_RULES: dict[str, str] = {
    "exp": "{t} * {d}",
    "expm1": "({t} + 1.0) * {d}",
    "exp2": "{t} * 0.6931471805599453 * {d}",
    "log": _safe_div("{d}", "{u}"),
    "log2": _safe_div("{d}", "{u}") + " * 1.4426950408889634",
    "log10": _safe_div("{d}", "{u}") + " * 0.4342944819032518",
    "log1p": _safe_div("{d}", "(1.0 + {u})"),
    "sqrt": _safe_div("0.5 * {d}", "{t}", "{d}"),
    "cbrt": _safe_div("{d} / 3.0", "({t} * {t})", "{d}"),
    "sin": "_ad_math.cos({u}) * {d}",
    "cos": "-(_ad_math.sin({u}) * {d})",
    "tan": "(1.0 + {t} * {t}) * {d}",
    "asin": _safe_div("{d}", "_ad_math.sqrt(1.0 - {u} * {u})"),
    "acos": "-" + _safe_div("{d}", "_ad_math.sqrt(1.0 - {u} * {u})"),
    "atan": "{d} / (1.0 + {u} * {u})",
    "sinh": "_ad_math.cosh({u}) * {d}",
    "cosh": "_ad_math.sinh({u}) * {d}",
    "tanh": "(1.0 - {t} * {t}) * {d}",
    "asinh": "{d} / _ad_math.sqrt({u} * {u} + 1.0)",
    "acosh": _safe_div("{d}", "_ad_math.sqrt({u} * {u} - 1.0)"),
    "atanh": _safe_div("{d}", "(1.0 - {u} * {u})"),
    "erf": "1.1283791670955126 * _ad_math.exp(-({u} * {u})) * {d}",
    "erfc": "-(1.1283791670955126 * _ad_math.exp(-({u} * {u})) * {d})",
    "abs": "({d} if {u} >= 0 else -{d})",
    "square": "2.0 * {u} * {d}",
    "reciprocal": "-({t} * {t} * {d})",
    "radians": "{d} * 0.017453292519943295",
    "degrees": "{d} * 57.29577951308232",
    "float": "{d}",
    "negative": "-{d}",
    "positive": "{d}",
}
#: Where the functions are defined (for the generic path of the == rule, see emit_op).
_DOMAINS = {"log": "{u} > 0", "log2": "{u} > 0", "log10": "{u} > 0", "log1p": "{u} > -1.0",
            "sqrt": "{u} >= 0", "asin": "-1.0 <= {u} <= 1.0", "acos": "-1.0 <= {u} <= 1.0",
            "acosh": "{u} >= 1.0", "atanh": "-1.0 < {u} < 1.0", "reciprocal": "{u} != 0"}
_NUMPY_ALIASES = {"absolute": "abs", "fabs": "abs", "arcsin": "asin", "arccos": "acos",
                  "arctan": "atan", "arcsinh": "asinh", "arccosh": "acosh", "arctanh": "atanh",
                  "deg2rad": "radians", "rad2deg": "degrees", "arctan2": "atan2",
                  "power": "pow", "minimum": "min", "maximum": "max", "fmin": "min",
                  "fmax": "max"}
_BINARY = ("pow", "atan2", "hypot", "copysign", "min", "max", "log")
#: Functions whose result has zero derivative (piecewise constant, integer or boolean).
_ZERO = ("floor", "ceil", "trunc", "rint", "round", "sign", "int", "bool", "len", "isfinite",
         "isnan", "isinf", "isclose")


def _rule_table() -> dict[int, tuple[object, str]]:
    table: dict[int, tuple[object, str]] = {}

    def add(obj: object, rule: str) -> None:
        table[id(obj)] = (obj, rule)

    for name in list(_UNARY_RULES) + list(_BINARY) + list(_ZERO):
        for mod in (math, np):
            obj = getattr(mod, name, None)
            if obj is not None and callable(obj) and not isinstance(obj, type):
                add(obj, name)
    for alias, rule in _NUMPY_ALIASES.items():
        obj = getattr(np, alias, None)
        if obj is not None:
            add(obj, rule)
    add(math.fabs, "abs")
    for name in ("abs", "min", "max", "pow", "float", "int", "bool", "round", "len"):
        add(getattr(builtins, name), name)
    return table


_RULES = _rule_table()
_NP_ONLY_TWO = ("min", "max")  # numpy minimum/maximum/fmin/fmax take exactly two arguments


# ---- small string helpers -------------------------------------------------------------------
_SIMPLE = re.compile(r"^(?:[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*(?:\[[\w., :]*\])*"
                     r"|\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)$")


def _par(s: str) -> str:
    """``s`` safe to embed as an operand."""
    return s if _SIMPLE.match(s) else f"({s})"


#: A zero tangent: "0.0" (scalar), an expression string, or a tuple of zeros.
Zero = Union[str, tuple]
SCALAR = "0.0"


def _zsrc(z: Zero) -> str:
    if isinstance(z, tuple):
        return "(" + "".join(f"{_zsrc(e)}, " for e in z) + ")"
    return z


def _is_number(v: object) -> bool:
    return isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating))


# ---- the differentiator -----------------------------------------------------------------------
class _Pending:
    """A tangent under construction (for recursion): where to bind it once it exists."""

    def __init__(self) -> None:
        self.fixups: list[tuple[MutableMapping[str, object], str]] = []


class Differentiator:
    """Generates (and memoises) the tangents of functions, optionally bound into a namespace.

    Parameters
    ----------
    namespace
        ``None`` for standalone tangents, or the dictionary of a module whose template functions
        call laws by the names bound there (the kernel compiler's generated module): see
        :meth:`tangent` and :meth:`bind`.
    equality
        ``"generic"`` (default): the rule for ``==``/``!=`` branches described in the module
        documentation; ``"taken"``: the derivative of the branch taken there too.
    custom
        Use the hand-written tangents of :data:`CUSTOM_TANGENTS` (default); False generates
        those too.

    Attributes
    ----------
    bound
        ``{name: tangent}`` of every tangent this differentiator bound into the namespace.
    """

    def __init__(self, namespace: Optional[MutableMapping[str, object]] = None, *,
                 equality: str = "generic", custom: bool = True):
        if equality not in ("generic", "taken"):
            raise ValueError(f"equality must be 'generic' or 'taken', not {equality!r}")
        self.namespace = namespace
        self.equality = equality
        self.custom = custom
        self.bound: dict[str, types.FunctionType] = {}
        self._memo: dict[tuple, object] = {}
        self._keep: list[object] = []  # keeps memoised functions alive (ids stay valid)
        self._template_globals: list[dict] = []
        if namespace is not None:
            self._template_globals.append(namespace)  # type: ignore[arg-type]
        self._counter = itertools.count(1)

    # -- public -----------------------------------------------------------------------------
    def tangent(self, func: Callable, *, name: Optional[str] = None,
                inactive: Iterable[str] = ()) -> types.FunctionType:
        """The tangent of ``func`` (see :func:`tangent`). With a namespace, ``func`` is taken as
        a template function of it and its tangent is bound as ``jvp_name(name)``."""
        plain = _plain(func)
        if plain is None:
            raise NotDifferentiable(getattr(func, "__qualname__", repr(func)),
                                    "not a Python function (nor a numba dispatcher of one)")
        inactive = frozenset(inactive)
        if self.namespace is None:
            return self._standalone(plain, inactive)  # type: ignore[return-value]
        if not any(plain.__globals__ is g for g in self._template_globals):
            self._template_globals.append(plain.__globals__)
        return self._template(plain, name or plain.__name__, inactive)  # type: ignore[return-value]

    def bind(self, name: str, *, inactive: Iterable[str] = ()) -> types.FunctionType:
        """Generate the tangent of the function bound as ``name`` in the namespace and bind it
        as ``jvp_name(name)`` (a law bound by the kernel compiler: its own module's globals are
        used; a template function: the namespace's)."""
        if self.namespace is None:
            raise ValueError("bind() needs a Differentiator with a namespace")
        if name not in self.namespace:
            raise KeyError(name)
        obj = self.namespace[name]
        plain = _plain(obj)
        if plain is None:
            raise NotDifferentiable(name, "not a Python function (nor a numba dispatcher of one)")
        fn = self._callee(plain, name, frozenset(inactive))
        if isinstance(fn, _Pending):  # pragma: no cover - only during a recursion
            raise RuntimeError(f"{name} is still being differentiated")
        return fn  # type: ignore[return-value]

    def vector(self, func: Callable, kinds: Iterable[object], out: object = None
               ) -> "VectorTangent":
        """The vector tangent of ``func`` (see :func:`vector_tangent`)."""
        if self.namespace is not None:
            raise ValueError("vector tangents are generated without a namespace")
        plain = _plain(func)
        if plain is None:
            raise NotDifferentiable(getattr(func, "__qualname__", repr(func)),
                                    "not a Python function (nor a numba dispatcher of one)")
        kinds = tuple(_normal_kind(k) for k in kinds)
        if out is None:
            shape = None
        elif out == FLOAT:
            shape = LEAF
        elif isinstance(out, int) and not isinstance(out, bool) and out >= 1:
            shape = (LEAF,) * out
        else:
            raise ValueError(f"out must be None, 'float' or a number of outputs, not {out!r}")
        vf = self._vector(plain, kinds, shape)
        return _vector_entry(vf, self)

    # -- memoised generation --------------------------------------------------------------------
    def _vector(self, plain: types.FunctionType, kinds: tuple, shape: object
                ) -> "_VectorFunction":
        key = ("v", id(plain), kinds, shape)
        got = self._memo.get(key)
        if isinstance(got, _Pending):
            raise NotDifferentiable(_qualified(plain), "it calls itself (recursion): a vector "
                                    "tangent needs a bounded workspace",
                                    plain.__code__.co_filename, plain.__code__.co_firstlineno)
        if got is not None:
            return got  # type: ignore[return-value]
        self._memo[key] = _Pending()
        self._keep.append(plain)
        try:
            vf = _VectorGenerator(self, plain, kinds, shape).build_vector()
        except BaseException:
            del self._memo[key]
            raise
        self._memo[key] = vf
        return vf

    def _is_template(self, plain: types.FunctionType) -> bool:
        return self.namespace is not None and any(plain.__globals__ is g
                                                  for g in self._template_globals)

    def _callee(self, plain: types.FunctionType, name: str, inactive: frozenset = frozenset()):
        """The tangent of a callee bound as ``name`` (template or standalone), bound into the
        namespace (namespace mode)."""
        if self._is_template(plain):
            return self._template(plain, name, inactive)
        fn = self._standalone(plain, inactive)
        if self.namespace is not None:
            self._bind(jvp_name(name), fn)
        return fn

    def _bind(self, bname: str, fn) -> None:
        assert self.namespace is not None
        if isinstance(fn, _Pending):
            fn.fixups.append((self.namespace, bname))
            return
        self.namespace[bname] = fn
        self.bound[bname] = fn

    def _standalone(self, plain: types.FunctionType, inactive: frozenset):
        custom = CUSTOM_TANGENTS.get(plain) if self.custom else None
        if custom is not None and not inactive:
            return custom
        key = ("s", id(plain), inactive)
        if key in self._memo:
            return self._memo[key]
        pending = _Pending()
        self._memo[key] = pending
        self._keep.append(plain)
        try:
            globs = dict(plain.__globals__)
            gen = _Generator(self, plain, resolve=plain.__globals__, globs=globs, template=False,
                             inactive=inactive, bind_name=None)
            fn = gen.build()
        except BaseException:
            del self._memo[key]
            raise
        self._memo[key] = fn
        for ns, bname in pending.fixups:
            ns[bname] = fn
            if ns is self.namespace:
                self.bound[bname] = fn
        return fn

    def _template(self, plain: types.FunctionType, name: str, inactive: frozenset):
        assert self.namespace is not None
        key = ("t", id(plain), name, inactive)
        if key in self._memo:
            return self._memo[key]
        existing = self.namespace.get(jvp_name(name))
        if existing is not None and not inactive:
            return existing  # bound already (by an earlier differentiator or by hand)
        pending = _Pending()
        self._memo[key] = pending
        self._keep.append(plain)
        try:
            gen = _Generator(self, plain, resolve=self.namespace, globs=self.namespace,
                             template=True, inactive=inactive, bind_name=name)
            fn = gen.build()
        except BaseException:
            del self._memo[key]
            raise
        self._memo[key] = fn
        self._bind(jvp_name(name), fn)
        for ns, bname in pending.fixups:
            ns[bname] = fn
            if ns is self.namespace:
                self.bound[bname] = fn
        return fn


class _Unsupported(Exception):
    """Raised inside the generator; becomes NotDifferentiable with the function's location."""

    def __init__(self, node: Optional[ast.AST], construct: str):
        super().__init__(construct)
        self.node = node
        self.construct = construct


_ALLOWED_STMTS = (ast.Return, ast.Assign, ast.AugAssign, ast.AnnAssign, ast.For, ast.While,
                  ast.If, ast.Expr, ast.Pass, ast.Break, ast.Continue, ast.Raise, ast.Assert)
_ALLOWED_EXPRS = (ast.BoolOp, ast.BinOp, ast.UnaryOp, ast.IfExp, ast.Compare, ast.Call,
                  ast.Constant, ast.Attribute, ast.Subscript, ast.Slice, ast.Name, ast.Tuple,
                  ast.keyword, ast.expr_context, ast.operator, ast.unaryop, ast.cmpop,
                  ast.boolop)
_CONSTRUCT_NAMES = {
    ast.Lambda: "a lambda", ast.GeneratorExp: "a generator expression",
    ast.ListComp: "a list comprehension", ast.SetComp: "a set comprehension",
    ast.DictComp: "a dict comprehension", ast.List: "a list", ast.Dict: "a dict",
    ast.Set: "a set", ast.Yield: "yield (a generator)", ast.YieldFrom: "yield (a generator)",
    ast.Await: "await", ast.NamedExpr: "an assignment expression (:=)",
    ast.Starred: "a starred expression", ast.JoinedStr: "an f-string",
    ast.Try: "try", ast.With: "with", ast.AsyncWith: "with", ast.Global: "a global statement",
    ast.Nonlocal: "a nonlocal statement", ast.FunctionDef: "a nested function",
    ast.AsyncFunctionDef: "a nested function", ast.ClassDef: "a nested class",
    ast.Import: "an import", ast.ImportFrom: "an import", ast.Delete: "del",
    ast.Match: "match", ast.AsyncFor: "async for",
}
if hasattr(ast, "TryStar"):
    _CONSTRUCT_NAMES[ast.TryStar] = "try"

_OPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.FloorDiv: "//",
        ast.Mod: "%", ast.Pow: "**", ast.LShift: "<<", ast.RShift: ">>", ast.BitOr: "|",
        ast.BitXor: "^", ast.BitAnd: "&", ast.MatMult: "@"}
_ZERO_OPS = (ast.FloorDiv, ast.LShift, ast.RShift, ast.BitOr, ast.BitXor, ast.BitAnd)


class _Generator:
    """Generates the tangent of one function."""

    def __init__(self, owner: Differentiator, plain: types.FunctionType, resolve, globs,
                 template: bool, inactive: frozenset, bind_name: Optional[str]):
        self.owner = owner
        self.plain = plain
        self.resolve_ns = resolve
        self.globs = globs
        self.template = template
        self.inactive_params = inactive
        self.bind_name = bind_name
        self.qualname = _qualified(plain)
        self.filename = plain.__code__.co_filename
        self.first_line = plain.__code__.co_firstlineno
        self.lines: list[str] = []
        self.out: list[str] = []
        self.indent = 1
        self.tmp_counter = itertools.count(1)
        self._bindings: dict[object, str] = {}  # id(object) -> global name it is bound under
        self.while_depth = 0

    # -- errors ---------------------------------------------------------------------------------
    def _error(self, node: Optional[ast.AST], construct: str) -> NotDifferentiable:
        lineno = None
        line = ""
        if node is not None and hasattr(node, "lineno"):
            lineno = self.first_line + node.lineno - 1
            if 0 < node.lineno <= len(self.lines):
                line = self.lines[node.lineno - 1]
        return NotDifferentiable(self.qualname, construct, self.filename, lineno, line)

    # -- parsing --------------------------------------------------------------------------------
    def _parse(self) -> ast.FunctionDef:
        f = self.plain
        try:
            src, start = inspect.getsourcelines(f)
        except (OSError, TypeError) as exc:
            raise NotDifferentiable(self.qualname, f"its source is unavailable ({exc})",
                                    self.filename) from None
        self.first_line = start if start > 0 else 1
        text = textwrap.dedent("".join(src))
        self.lines = text.splitlines()
        try:
            tree = ast.parse(text)
        except SyntaxError as exc:
            raise NotDifferentiable(self.qualname, f"its source does not parse on its own "
                                    f"({exc.msg})", self.filename, self.first_line) from None
        node = tree.body[0] if tree.body else None
        if not isinstance(node, ast.FunctionDef) or node.name != f.__name__:
            if f.__name__ == "<lambda>":
                raise self._error(node, "it is a lambda (write a def)")
            raise self._error(node, "its source is not a plain def statement")
        a = node.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.posonlyargs:
            raise self._error(node, "it takes *args, **kwargs, keyword-only or "
                              "positional-only parameters")
        return node

    def _check_code(self, fn: ast.FunctionDef) -> None:
        """Closures and generators, which the validator may not see in the source."""
        code = self.plain.__code__
        if code.co_freevars:
            use = next((n for n in ast.walk(fn) if isinstance(n, ast.Name)
                        and n.id in code.co_freevars), fn)
            raise _Unsupported(use, "it is a closure (it reads "
                               f"{', '.join(code.co_freevars)} of an enclosing function)")
        if code.co_flags & (inspect.CO_GENERATOR | inspect.CO_COROUTINE
                            | inspect.CO_ASYNC_GENERATOR):
            raise _Unsupported(fn, "it is a generator or coroutine")

    def _validate(self, fn: ast.FunctionDef) -> None:
        """Reject unsupported constructs anywhere in the body (f-strings are fine in the
        primal-only statements: raise, assert, expression statements)."""
        def walk(node: ast.AST, verbatim: bool) -> None:
            for child in ast.iter_child_nodes(node):
                t = type(child)
                if verbatim and t in (ast.JoinedStr, ast.FormattedValue):
                    walk(child, verbatim)
                elif t in _CONSTRUCT_NAMES:
                    raise _Unsupported(child, _CONSTRUCT_NAMES[t])
                elif isinstance(child, ast.stmt):
                    if not isinstance(child, _ALLOWED_STMTS):
                        raise _Unsupported(child, f"a {t.__name__} statement")
                    walk(child, isinstance(child, (ast.Raise, ast.Assert, ast.Expr)))
                elif not isinstance(child, _ALLOWED_EXPRS):
                    raise _Unsupported(child, f"a {t.__name__} expression")
                else:
                    walk(child, verbatim)

        walk(ast.Module(body=fn.body, type_ignores=[]), False)

    # -- scopes and names -----------------------------------------------------------------------
    def _collect_locals(self, fn: ast.FunctionDef) -> None:
        self.params = [a.arg for a in fn.args.args]
        assigned: set[str] = set()
        for node in ast.walk(fn):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                assigned.add(node.id)
            elif isinstance(node, (ast.Subscript, ast.Attribute)) and isinstance(
                    getattr(node, "ctx", None), ast.Store):
                raise _Unsupported(node, "an assignment to an item or attribute (tuples and "
                                   "records cannot be changed)")
        self.locals = assigned | set(self.params)
        self.reassigned_params = assigned & set(self.params)
        self.used = {n.id for n in ast.walk(fn) if isinstance(n, ast.Name)} | set(self.params)
        self.used |= set(self.globs)  # never shadow a global the generated code may read

    def _fresh(self, base: str) -> str:
        name = base
        k = 1
        while name in self.used:
            k += 1
            name = f"{base}{k}"
        self.used.add(name)
        return name

    def _lookup(self, name: str) -> tuple[bool, object]:
        if name in self.resolve_ns:
            return True, self.resolve_ns[name]
        if hasattr(builtins, name):
            return True, getattr(builtins, name)
        return False, None

    def _static(self, node: ast.AST) -> tuple[bool, object]:
        """(True, value) for a global name or a chain of attributes of one; (False, None)."""
        if isinstance(node, ast.Name):
            if node.id in self.locals:
                return False, None
            found, value = self._lookup(node.id)
            if not found:
                raise _Unsupported(node, f"the name {node.id!r} is not defined")
            return True, value
        if isinstance(node, ast.Attribute):
            ok, base = self._static(node.value)
            if not ok:
                return False, None
            if isinstance(base, types.ModuleType) or (isinstance(base, tuple)
                                                      and hasattr(base, "_fields")):
                if not hasattr(base, node.attr):
                    raise _Unsupported(node, f"{ast.unparse(node)} does not exist")
                return True, getattr(base, node.attr)
            raise _Unsupported(node, f"attribute access on {ast.unparse(node.value)}, which is "
                               f"a {type(base).__name__}, not a module or a parameter record")
        return False, None

    def _bind_global(self, obj: object, base: str) -> str:
        """A global name under which ``obj`` is bound for the generated code."""
        key = id(obj)
        if key in self._bindings:
            return self._bindings[key]
        if self.template:  # a shared namespace: reuse a binding of the same object
            name = f"_ad_{base}"
            k = 1
            while name in self.globs and self.globs[name] is not obj:
                k += 1
                name = f"_ad_{base}{k}"
            self.used.add(name)
        else:
            name = self._fresh(f"_ad_{base}")
        self.globs[name] = obj
        self._bindings[key] = name
        self.owner._keep.append(obj)
        return name

    # -- activity -------------------------------------------------------------------------------
    def active(self, node: ast.AST) -> bool:
        """Whether the value of ``node`` may depend on the inputs (has a tangent)."""
        if isinstance(node, ast.Constant):
            return False
        if isinstance(node, ast.Name):
            if node.id in self.params and node.id not in self.inactive_params \
                    and node.id not in self.reassigned_params:
                return True
            if node.id in self.locals:
                return node.id in self.active_locals
            ok, value = self._static(node)
            self._check_constant(node, value)
            return False
        if isinstance(node, ast.Attribute):
            ok, value = self._static(node)
            if ok:
                self._check_constant(node, value)
                return False
            if not isinstance(node.value, ast.Name):
                raise _Unsupported(node, f"attribute access on {ast.unparse(node.value)}, "
                                   "which is not a parameter record")
            return self.active(node.value)
        if isinstance(node, ast.Subscript):
            return self.active(node.value)
        if isinstance(node, ast.BinOp):
            if isinstance(node.op, _ZERO_OPS):
                return False
            if isinstance(node.op, ast.MatMult):
                raise _Unsupported(node, "the @ operator")
            return self.active(node.left) or self.active(node.right)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, (ast.Not, ast.Invert)):
                return False
            return self.active(node.operand)
        if isinstance(node, ast.BoolOp):
            if any(self.active(v) for v in node.values):
                raise _Unsupported(node, "and/or used as a value of differentiated operands "
                                   "(use an if statement)")
            return False
        if isinstance(node, ast.Compare):
            return False
        if isinstance(node, ast.IfExp):
            return self.active(node.body) or self.active(node.orelse)
        if isinstance(node, ast.Call):
            kind, _ = self._callee(node)
            if kind == "helper":
                return True
            if kind in _ZERO:
                return False
            return any(self.active(a) for a in node.args)
        if isinstance(node, ast.Tuple):
            return any(self.active(e) for e in node.elts)
        raise _Unsupported(node, f"a {type(node).__name__} expression")

    def _check_constant(self, node: ast.AST, value: object) -> None:
        if isinstance(value, types.ModuleType):
            raise _Unsupported(node, f"the module {ast.unparse(node)} used as a value")
        if callable(value) and not isinstance(value, (np.ndarray, tuple)):
            raise _Unsupported(node, f"the function {ast.unparse(node)} used as a value "
                               "(only calls are supported)")

    def _callee(self, node: ast.Call) -> tuple[str, object]:
        """Classify a call: ("helper", plain function), (rule name, function) or raise."""
        f = node.func
        ok, value = self._static(f)
        if not ok:
            if isinstance(f, ast.Attribute):
                raise _Unsupported(node, f"a method call ({ast.unparse(f)})")
            raise _Unsupported(node, f"a call of {ast.unparse(f)}, which is not a function of "
                               "the module")
        plain = _plain(value)
        if plain is not None:
            return "helper", plain
        rule = _RULES.get(id(value))
        if rule is not None and rule[0] is value:
            return rule[1], value
        label = ast.unparse(f)
        if value is range:
            raise _Unsupported(node, "range() outside a for statement")
        raise _Unsupported(node, f"a call of {label}, which has no derivative rule and is not a "
                           "Python function of the module")

    # -- zero tangents ----------------------------------------------------------------------------
    def zero_value(self, value: object, node: ast.AST, label: str) -> Zero:
        if _is_number(value):
            return SCALAR
        if isinstance(value, tuple) and not hasattr(value, "_fields"):
            return tuple(self.zero_value(v, node, label) for v in value)
        if isinstance(value, tuple):  # a named tuple constant: a zero record of its type
            try:
                z = type(value)(*[self._zero_obj(v) for v in value])
            except TypeError:
                raise _Unsupported(node, f"{label}: a tuple constant of unsupported type "
                                   f"{type(value).__name__}") from None
            return self._bind_global(z, "zero")
        if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            return self._bind_global(np.zeros(value.shape), "zero")
        if isinstance(value, np.ndarray):
            raise _Unsupported(node, f"{label}: an array of dtype {value.dtype}")
        if isinstance(value, str):
            raise _Unsupported(node, f"{label}: a string value")
        if value is None:
            raise _Unsupported(node, f"{label}: None used as a value")
        raise _Unsupported(node, f"{label}: a value of type {type(value).__name__}")

    def _zero_obj(self, v: object) -> object:
        if _is_number(v):
            return 0.0
        if isinstance(v, tuple) and not hasattr(v, "_fields"):
            return tuple(self._zero_obj(e) for e in v)
        if isinstance(v, tuple):
            return type(v)(*[self._zero_obj(e) for e in v])
        raise TypeError(type(v).__name__)

    def zero_of(self, node: ast.AST) -> Zero:
        """The zero tangent of an inactive expression (its structure)."""
        if isinstance(node, ast.Constant):
            if _is_number(node.value):
                return SCALAR
            return self.zero_value(node.value, node, ast.unparse(node))
        if isinstance(node, ast.Name) and node.id in self.locals:
            return SCALAR  # inactive locals are scalars (see _activity); inactive params too
        if isinstance(node, (ast.Name, ast.Attribute)):
            ok, value = self._static(node)
            if ok:
                return self.zero_value(value, node, ast.unparse(node))
            return SCALAR  # an attribute of an inactive (scalar) parameter
        if isinstance(node, ast.Subscript):
            ok, value = self._static(node.value)
            idx = node.slice
            if ok:
                if isinstance(value, np.ndarray):
                    n = len(idx.elts) if isinstance(idx, ast.Tuple) else 1
                    slices = any(isinstance(e, ast.Slice) for e in
                                 (idx.elts if isinstance(idx, ast.Tuple) else [idx]))
                    if n == value.ndim and not slices:
                        return SCALAR
                elif isinstance(value, tuple) and not isinstance(idx, ast.Slice):
                    if isinstance(idx, ast.Constant) and isinstance(idx.value, int):
                        try:
                            return self.zero_value(value[idx.value], node, ast.unparse(node))
                        except IndexError:
                            pass
                    elif value and all(_is_number(v) for v in value):
                        return SCALAR
            z = self.zero_of(node.value)
            if isinstance(z, tuple) and isinstance(idx, ast.Constant) and \
                    isinstance(idx.value, int) and -len(z) <= idx.value < len(z):
                return z[idx.value]
            if z == SCALAR:
                return SCALAR
            return f"{_par(_zsrc(z))}[{ast.unparse(idx)}]"
        if isinstance(node, ast.Tuple):
            return tuple(self.zero_of(e) for e in node.elts)
        if isinstance(node, ast.BinOp):
            zl, zr = self.zero_of(node.left), self.zero_of(node.right)
            if zl == SCALAR and zr == SCALAR:
                return SCALAR
            if isinstance(node.op, ast.Add):
                if isinstance(zl, tuple) and isinstance(zr, tuple):
                    return zl + zr
                return f"{_par(_zsrc(zl))} + {_par(_zsrc(zr))}"
            if isinstance(node.op, ast.Mult):
                if zr == SCALAR:
                    return f"{_par(_zsrc(zl))} * {_par(ast.unparse(node.right))}"
                if zl == SCALAR:
                    return f"{_par(ast.unparse(node.left))} * {_par(_zsrc(zr))}"
            raise _Unsupported(node, f"the operator {_OPS[type(node.op)]} on tuples")
        if isinstance(node, ast.IfExp):
            zb, zo = self.zero_of(node.body), self.zero_of(node.orelse)
            if zb == zo:
                return zb
            return f"({_zsrc(zb)} if {ast.unparse(node.test)} else {_zsrc(zo)})"
        return SCALAR  # comparisons, boolean and unary operations, calls of zero-rule functions

    # -- activity of locals (fixpoint) --------------------------------------------------------------
    def _assignments(self, stmts: list[ast.stmt]) -> Iterator[tuple[ast.AST, object]]:
        for s in stmts:
            if isinstance(s, ast.Assign):
                for t in s.targets:
                    yield t, s.value
            elif isinstance(s, ast.AugAssign):
                yield s.target, self._aug_value(s)
            elif isinstance(s, ast.AnnAssign):
                if s.value is not None:
                    yield s.target, s.value
            elif isinstance(s, ast.For):
                yield s.target, ("for", s.iter)
                yield from self._assignments(s.body)
                yield from self._assignments(s.orelse)
            elif isinstance(s, (ast.While, ast.If)):
                yield from self._assignments(s.body)
                yield from self._assignments(s.orelse)

    def _aug_value(self, s: ast.AugAssign) -> ast.BinOp:
        load = ast.copy_location(ast.Name(id=s.target.id, ctx=ast.Load()), s.target) \
            if isinstance(s.target, ast.Name) else s.target
        return ast.copy_location(ast.BinOp(left=load, op=s.op, right=s.value), s)

    def _for_zero(self, it: ast.AST) -> Zero:
        """The zero of the loop variable of ``for v in it`` (``it`` inactive)."""
        if isinstance(it, ast.Call) and isinstance(it.func, ast.Name) and \
                it.func.id not in self.locals and self._lookup(it.func.id)[1] is range:
            return SCALAR
        if isinstance(it, ast.Call):
            raise _Unsupported(it, "a for loop over anything but range(...) or a constant "
                               "tuple")
        if self.active(it):
            raise _Unsupported(it, "a for loop over a differentiated tuple (loop over "
                               "range(len(...)) and subscript it)")
        ok, value = self._static(it)
        if ok and isinstance(value, tuple) and not hasattr(value, "_fields"):
            zs = {repr(self.zero_value(v, it, ast.unparse(it))) for v in value}
            if zs == {repr(SCALAR)} or not value:
                return SCALAR
            raise _Unsupported(it, "a for loop over a tuple of non-scalars")
        if ok and isinstance(value, np.ndarray) and value.ndim == 1:
            return SCALAR
        raise _Unsupported(it, "a for loop over anything but range(...) or a constant tuple")

    def _needing(self, target: ast.AST, value: object) -> list[str]:
        """Names of ``target`` that must carry a tangent for this assignment."""
        names = [n.id for n in ast.walk(target) if isinstance(n, ast.Name)]
        if isinstance(target, (ast.Starred,)) or any(isinstance(n, ast.Starred)
                                                     for n in ast.walk(target)):
            raise _Unsupported(target, "a starred assignment")
        if isinstance(value, tuple) and value and value[0] == "for":
            z = self._for_zero(value[1])
        elif self.active(value):  # type: ignore[arg-type]
            return names
        else:
            z = self.zero_of(value)  # type: ignore[arg-type]
        out: list[str] = []

        def match(t: ast.AST, z: Zero) -> None:
            if isinstance(t, ast.Name):
                if z != SCALAR:
                    out.append(t.id)
            elif isinstance(t, (ast.Tuple, ast.List)) and isinstance(z, tuple) and \
                    len(z) == len(t.elts):
                for e, ze in zip(t.elts, z):
                    match(e, ze)
            else:
                out.extend(n.id for n in ast.walk(t) if isinstance(n, ast.Name))

        match(target, z)
        return out

    def _activity(self, fn: ast.FunctionDef) -> None:
        self.active_locals: set[str] = {p for p in self.reassigned_params
                                        if p not in self.inactive_params}
        assigns = list(self._assignments(fn.body))
        changed = True
        while changed:
            changed = False
            for target, value in assigns:
                for name in self._needing(target, value):
                    if name not in self.active_locals:
                        self.active_locals.add(name)
                        changed = True

    # -- output ------------------------------------------------------------------------------------
    def line(self, s: str) -> None:
        self.out.append("    " * self.indent + s)

    @contextmanager
    def block(self) -> Iterator[None]:
        start = len(self.out)
        self.indent += 1
        try:
            yield
        finally:
            if len(self.out) == start:
                self.line("pass")
            self.indent -= 1

    def tmp(self) -> str:
        return self._fresh(f"_t{next(self.tmp_counter)}")

    def tname(self, name: str) -> str:
        t = self._tnames.get(name)
        if t is None:
            t = self._fresh(f"{name}_d")
            self._tnames[name] = t
        return t

    # -- expressions ---------------------------------------------------------------------------------
    def verbatim(self, node: ast.AST) -> str:
        """Primal-only evaluation of ``node``: inline if simple, else into a temporary."""
        src = ast.unparse(node)
        if _SIMPLE.match(src) or (isinstance(node, ast.UnaryOp) and
                                  isinstance(node.operand, ast.Constant)):
            return _par(src)
        t = self.tmp()
        self.line(f"{t} = {src}")
        return t

    def expr(self, node: ast.AST) -> tuple[str, Optional[str]]:
        """Emit ``node``: (primal atom, tangent atom or None when statically zero)."""
        if not self.active(node):
            return self.verbatim(node), None
        if isinstance(node, ast.Name):
            return node.id, self.tname(node.id)
        if isinstance(node, ast.Attribute):
            base, based = self.expr(node.value)
            return f"{_par(base)}.{node.attr}", f"{_par(based)}.{node.attr}"  # type: ignore
        if isinstance(node, ast.Subscript):
            base, based = self.expr(node.value)
            idx = self.index(node.slice)
            return f"{_par(base)}[{idx}]", f"{_par(based)}[{idx}]"  # type: ignore[arg-type]
        if isinstance(node, ast.Tuple):
            parts = [self.expr(e) for e in node.elts]
            prim = "(" + "".join(f"{p}, " for p, _ in parts) + ")"
            tang = "(" + "".join(f"{d if d is not None else _zsrc(self.zero_of(e))}, "
                                 for (p, d), e in zip(parts, node.elts)) + ")"
            return prim, tang
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.UnaryOp):
            v, d = self.expr(node.operand)
            t = self.tmp()
            op = "-" if isinstance(node.op, ast.USub) else "+"
            self.line(f"{t} = {op}{_par(v)}")
            return t, self.settle(t, f"{op}{_par(d)}")  # type: ignore[arg-type]
        if isinstance(node, ast.IfExp):
            t = self.tmp()
            td = t + "_d"
            td = self._fresh(td)
            cond = self.test(node.test)
            self.line(f"if {cond}:")
            with self.block():
                self._ifexp_branch(node.body, t, td)
            self.line("else:")
            with self.block():
                self._ifexp_branch(node.orelse, t, td)
            return t, td
        if isinstance(node, ast.Call):
            return self.call(node)
        raise _Unsupported(node, f"a {type(node).__name__} expression")  # pragma: no cover

    def _ifexp_branch(self, node: ast.AST, t: str, td: str) -> None:
        v, d = self.expr(node)
        self.line(f"{td} = {d if d is not None else _zsrc(self.zero_of(node))}")
        self.line(f"{t} = {v}")

    def settle(self, t: str, tangent: str) -> str:
        """Assign ``tangent`` (of the primal temporary ``t``) to a temporary; its name."""
        td = self._fresh(t + "_d")
        self.line(f"{td} = {tangent}")
        return td

    def index(self, node: ast.AST) -> str:
        if isinstance(node, ast.Slice):
            parts = [self.verbatim(p) if p is not None else ""
                     for p in (node.lower, node.upper, node.step)]
            return ":".join(parts[:2]) + (f":{parts[2]}" if parts[2] else "")
        if isinstance(node, ast.Tuple):
            return ", ".join(self.index(e) for e in node.elts)
        return self.verbatim(node)

    def binop(self, node: ast.BinOp) -> tuple[str, Optional[str]]:
        a, ad = self.expr(node.left)
        b, bd = self.expr(node.right)
        t = self.tmp()
        prim = f"{_par(a)} {_OPS[type(node.op)]} {_par(b)}"
        d, bad = self.binop_rule(node, a, ad, b, bd, t)
        return self.emit_op(t, prim, d, bad)

    def binop_rule(self, node: ast.BinOp, a: str, ad: Optional[str], b: str,
                   bd: Optional[str], t: str) -> tuple[Optional[str], Optional[str]]:
        """The derivative rule of ``t = a <op> b``: (tangent of t from the operands' tangents
        ``ad``, ``bd`` (None: zero), where the operation leaves its domain)."""
        op = type(node.op)
        bad = None
        A, B = _par(a), _par(b)
        Ad = _par(ad) if ad is not None else None
        Bd = _par(bd) if bd is not None else None
        if op is ast.Add or op is ast.Sub:
            if Ad is None:
                za = self.zero_of(node.left)
                Ad = _par(_zsrc(za)) if za != SCALAR else None
            if Bd is None:
                zb = self.zero_of(node.right)
                Bd = _par(_zsrc(zb)) if zb != SCALAR else None
            sign = "+" if op is ast.Add else "-"
            if Ad is None:
                d = Bd if sign == "+" else f"-{Bd}"
            elif Bd is None:
                d = Ad
            else:
                d = f"{Ad} {sign} {Bd}"
        elif op is ast.Mult:
            if Ad is not None and Bd is not None and A == B and Ad == Bd:
                d = f"2.0 * {A} * {Ad}"
            else:
                terms = ([f"{Ad} * {B}"] if Ad is not None else []) + \
                        ([f"{A} * {Bd}"] if Bd is not None else [])
                d = " + ".join(terms)
        elif op is ast.Div:
            bad = f"{B} == 0"
            if Ad is not None and Bd is not None:
                d = f"({Ad} - {t} * {Bd}) / {B}"
            elif Ad is not None:
                d = f"{Ad} / {B}"
            else:
                d = f"-({t} * {Bd}) / {B}"
        elif op is ast.Mod:
            bad = f"{B} == 0"
            if Bd is None:
                d = Ad  # type: ignore[assignment]
            elif Ad is None:
                d = f"-(({A} // {B}) * {Bd})"
            else:
                d = f"{Ad} - ({A} // {B}) * {Bd}"
        elif op is ast.Pow:
            d = self.pow_tangent(A, Ad, B, Bd, node.right, t)  # type: ignore[assignment]
            bad = self._pow_domain(A, B, node.right)
        else:  # pragma: no cover - zero operators are inactive
            raise _Unsupported(node, f"the operator {_OPS[op]}")
        return d, bad

    def emit_op(self, t: str, prim: str, d: Optional[str], bad: Optional[str]
                ) -> tuple[str, Optional[str]]:
        """Emit ``t = prim`` and its tangent ``d``. In a function with the == rule, on its
        generic path (only there), an operation outside its domain (``bad``: a division by
        zero, log of 0 …) gives NaN instead of raising, so that taking that path never raises
        where the law does not; the law's own path runs the operation unchanged."""
        td = self._fresh(t + "_d") if d is not None else None
        if bad is not None and self.has_brk_any:
            self.line(f"if {self.brk} and ({bad}):")
            with self.block():
                self.line(f"{t} = _ad_math.nan")
                if td is not None:
                    self.line(f"{td} = _ad_math.nan")
            self.line("else:")
            with self.block():
                self.line(f"{t} = {prim}")
                if td is not None:
                    self.line(f"{td} = {d}")
        else:
            self.line(f"{t} = {prim}")
            if td is not None:
                self.line(f"{td} = {d}")
        return t, td

    def _pow_domain(self, a: str, b: str, b_node: ast.AST) -> Optional[str]:
        """Where ``a ** b`` raises or leaves the reals (0 to a negative power, a negative base to
        a fractional one)."""
        c = self._literal(b_node)
        if c is None:
            return (f"({a} == 0 and {b} < 0) or ({a} < 0 and {b} != _ad_math.floor({b}))")
        if float(c).is_integer():
            return f"{a} == 0" if c < 0 else None
        return f"{a} <= 0" if c < 0 else f"{a} < 0"

    @staticmethod
    def _literal(node: ast.AST) -> Optional[float]:
        if isinstance(node, ast.Constant) and _is_number(node.value) and \
                not isinstance(node.value, bool):
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) and \
                isinstance(node.operand, ast.Constant) and _is_number(node.operand.value) and \
                not isinstance(node.operand.value, bool):
            v = node.operand.value
            return -v if isinstance(node.op, ast.USub) else v
        return None

    def pow_tangent(self, a: str, ad: Optional[str], b: str, bd: Optional[str],
                    b_node: ast.AST, t: str) -> Optional[str]:
        """Tangent of t = a ** b (see the module documentation for the singular points)."""
        da = db = None
        if ad is not None:
            c = self._literal(b_node) if bd is None else None
            inf = f"(0.0 if {ad} == 0.0 else {ad} * _ad_math.inf)"
            if c is not None:
                if c == 0:
                    da = None
                elif c == 1:
                    da = ad
                elif c == 2:
                    da = f"2.0 * {a} * {ad}"
                elif c > 1:
                    da = f"({c!r} * ({t} / {a}) * {ad} if {a} != 0 else 0.0)"
                else:
                    da = f"({_par(repr(c))} * ({t} / {a}) * {ad} if {a} != 0 else {inf})"
            else:
                da = (f"({b} * ({t} / {a}) * {ad} if {a} != 0 else (0.0 if ({ad} == 0.0 or "
                      f"{b} > 1 or {b} == 0) else ({ad} if {b} == 1 else {ad} * _ad_math.inf)))")
        if bd is not None:
            db = (f"(0.0 if {bd} == 0.0 else (_ad_math.log({a}) * {t} * {bd} if {a} > 0 else "
                  f"(0.0 if {t} == 0 else _ad_math.nan)))")
        if da is None and db is None:
            return None
        if da is None:
            return db
        if db is None:
            return da
        return f"{da} + {db}"

    def call(self, node: ast.Call) -> tuple[str, Optional[str]]:
        kind, value = self._callee(node)
        if kind == "helper":
            return self.helper_call(node, value)  # type: ignore[arg-type]
        if node.keywords:
            raise _Unsupported(node, f"keyword arguments to {ast.unparse(node.func)}")
        func = self.verbatim(node.func) if not isinstance(node.func, (ast.Name, ast.Attribute)) \
            else ast.unparse(node.func)
        args = [self.expr(a) for a in node.args]
        if any(isinstance(a, ast.Starred) for a in node.args):  # pragma: no cover - validated
            raise _Unsupported(node, "a starred argument")
        t = self.tmp()
        prim = f"{func}({', '.join(p for p, _ in args)})"
        d, bad = self.call_rule(kind, value, node, args, t)
        return self.emit_op(t, prim, d, bad)

    def call_rule(self, kind: str, value: object, node: ast.Call,
                  args: list[tuple[str, Optional[str]]], t: str
                  ) -> tuple[Optional[str], Optional[str]]:
        """The derivative rule of ``t = f(args)`` for a function with a rule (``kind``):
        (tangent of t from the arguments' tangents (None: zero), where f leaves its domain)."""
        n = len(args)
        label = ast.unparse(node.func)
        if kind == "log" and n == 2:
            kind = "log2args"
        if kind in _UNARY_RULES:
            if n != 1:
                raise _Unsupported(node, f"{label} with {n} arguments")
            u, d = args[0]
            rule = _UNARY_RULES[kind].format(u=_par(u), t=t, d=_par(d))  # type: ignore[arg-type]
            domain = _DOMAINS.get(kind)
            return rule, f"not ({domain.format(u=_par(u))})" if domain else None
        if kind in ("min", "max"):
            if n == 1:
                raise _Unsupported(node, f"{label} of a differentiated tuple (list the "
                                   "arguments)")
            if value is not min and value is not max and n != 2:
                raise _Unsupported(node, f"{label} with {n} arguments")
            return self.minmax(t, args), None
        if n != 2:
            raise _Unsupported(node, f"{label} with {n} arguments")
        (a, ad), (b, bd) = args
        A, B = _par(a), _par(b)
        Ad = _par(ad) if ad is not None else None
        Bd = _par(bd) if bd is not None else None
        if kind == "pow":
            d = self.pow_tangent(A, Ad, B, Bd, node.args[1], t)
            return d, self._pow_domain(A, B, node.args[1])
        if kind == "log2args":  # log(u, base) = log(u) / log(base)
            parts = []
            if Ad is not None:
                parts.append(_safe_div(Ad, A))
            if Bd is not None:
                parts.append(f"-({t} * {_safe_div(Bd, B)})")
            return (f"({' + '.join(parts)}) / _ad_math.log({B})",
                    f"not ({A} > 0 and {B} > 0 and {B} != 1)")
        if kind == "atan2":  # t = atan2(y, x): (x y' - y x') / (x² + y²)
            terms = ([f"{B} * {Ad}"] if Ad else []) + ([f"-({A} * {Bd})"] if Bd else [])
            return _safe_div(f"({' + '.join(terms)})", f"({A} * {A} + {B} * {B})"), None
        if kind == "hypot":  # t = hypot(x, y): (x x' + y y') / t
            terms = ([f"{A} * {Ad}"] if Ad else []) + ([f"{B} * {Bd}"] if Bd else [])
            return _safe_div(f"({' + '.join(terms)})", t), None
        if kind == "copysign":  # the magnitude's tangent, negated where the sign flips
            d = None if Ad is None else (f"({Ad} if _ad_math.copysign(1.0, {A}) == "
                                         f"_ad_math.copysign(1.0, {t}) else -{Ad})")
            return d, None
        raise _Unsupported(node, f"{label}: no derivative rule")  # pragma: no cover

    @staticmethod
    def minmax(t: str, args: list) -> str:
        """The tangent of the argument min/max returns: the first one equal to the result."""
        tangents = [d if d is not None else SCALAR for _, d in args]
        expr = _par(tangents[-1])
        for (p, _), d in zip(reversed(args[:-1]), reversed(tangents[:-1])):
            expr = f"({_par(d)} if {t} == {_par(p)} else {expr})"
        return expr

    def helper_call(self, node: ast.Call, plain: types.FunctionType) -> tuple[str, str]:
        sig_params = inspect.signature(plain).parameters
        kinds = {p.kind for p in sig_params.values()}
        if kinds - {inspect.Parameter.POSITIONAL_OR_KEYWORD}:
            raise _Unsupported(node, f"a call of {_qualified(plain)}, which takes *args, "
                               "**kwargs, keyword-only or positional-only parameters")
        names = list(sig_params)
        bound: dict[str, ast.AST] = {}
        if len(node.args) > len(names):
            raise _Unsupported(node, f"too many arguments to {_qualified(plain)}")
        for name, a in zip(names, node.args):
            bound[name] = a
        for kw in node.keywords:
            if kw.arg is None or kw.arg not in sig_params or kw.arg in bound:
                raise _Unsupported(node, f"keyword argument {kw.arg!r} to {_qualified(plain)}")
            bound[kw.arg] = kw.value
        # evaluate in the order written (positional, then keywords), pass in the signature's
        order = list(node.args) + [kw.value for kw in node.keywords]
        done: dict[int, tuple[str, str]] = {}
        for a in order:
            p, d = self.expr(a)
            done[id(a)] = (p, d if d is not None else _zsrc(self.zero_of(a)))
        prim, tang = [], []
        for name in names:
            if name in bound:
                p, d = done[id(bound[name])]
            else:
                default = sig_params[name].default
                if default is inspect.Parameter.empty:
                    raise _Unsupported(node, f"missing argument {name!r} to "
                                       f"{_qualified(plain)}")
                p = repr(default) if _is_number(default) and not isinstance(
                    default, (np.generic,)) and math.isfinite(default) else \
                    self._bind_global(default, "default")
                d = _zsrc(self.zero_value(default, node, f"default of {name}"))
            prim.append(p)
            tang.append(d)
        callee_name = self.callee_jvp(node, plain)
        t = self.tmp()
        td = self._fresh(t + "_d")
        self.line(f"{t}, {td} = {callee_name}({', '.join(prim + tang)})")
        return t, td

    def callee_jvp(self, node: ast.Call, plain: types.FunctionType) -> str:
        """The global name the generated code calls the callee's tangent by."""
        f = node.func
        chain = ast.unparse(f).replace(".", "_")
        try:
            if self.template:
                if isinstance(f, ast.Name):
                    bname = f.id
                else:
                    bname = chain
                    self.globs.setdefault(bname, plain)
                self.owner._callee(plain, bname)
                return jvp_name(bname)
            fn = self.owner._standalone(plain, frozenset())
        except NotDifferentiable as exc:
            raise exc.called_from(f"{self.qualname} (line "
                                  f"{self.first_line + node.lineno - 1})") from None
        key = ("jvp", id(plain))
        if key in self._bindings:
            return self._bindings[key]
        name = self._fresh(jvp_name(plain.__name__))
        if isinstance(fn, _Pending):
            fn.fixups.append((self.globs, name))
        else:
            self.globs[name] = fn
        self._bindings[key] = name
        return name

    # -- conditions ------------------------------------------------------------------------------
    def _has_active_eq(self, node: ast.AST) -> bool:
        if self.owner.equality == "taken":
            if isinstance(node, ast.Compare):
                self._check_in(node)
            return False
        if isinstance(node, ast.BoolOp):
            return any(self._has_active_eq(v) for v in node.values)
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return self._has_active_eq(node.operand)
        if isinstance(node, ast.Compare):
            self._check_in(node)
            operands = [node.left] + node.comparators
            for i, op in enumerate(node.ops):
                if isinstance(op, (ast.Eq, ast.NotEq)) and (self.active(operands[i]) or
                                                             self.active(operands[i + 1])):
                    return True
        return False

    def _check_in(self, node: ast.Compare) -> None:
        operands = [node.left] + node.comparators
        for i, op in enumerate(node.ops):
            if isinstance(op, (ast.In, ast.NotIn)) and self.active(operands[i]):
                raise _Unsupported(node, "an 'in' test of a differentiated value (an "
                                   "equality test; write it with ==)")

    def test(self, node: ast.AST) -> str:
        """A condition (primal only), lowered into statements where it holds an equality test
        of differentiated values (the ``==`` rule; not inside while loops, whose exit tests
        must stay as they are)."""
        if self.while_depth or not self._has_active_eq(node):
            return ast.unparse(node)
        return self._lower(node)

    def _lower(self, node: ast.AST) -> str:
        if not self._has_active_eq(node):
            return self.verbatim(node)
        if isinstance(node, ast.BoolOp):
            c = self._fresh("_c")
            self.line(f"{c} = {self._lower(node.values[0])}")
            for v in node.values[1:]:
                self.line(f"if {c}:" if isinstance(node.op, ast.And) else f"if not {c}:")
                with self.block():
                    self.line(f"{c} = {self._lower(v)}")
            return c
        if isinstance(node, ast.UnaryOp):
            return f"(not {self._lower(node.operand)})"
        assert isinstance(node, ast.Compare)
        operands = [node.left] + node.comparators
        need = [False] * len(operands)
        for i, op in enumerate(node.ops):
            if isinstance(op, (ast.Eq, ast.NotEq)) and (self.active(operands[i]) or
                                                         self.active(operands[i + 1])):
                need[i] = need[i + 1] = True
        c = self._fresh("_c")
        values: list[tuple[str, Optional[str]]] = []

        def operand(i: int) -> tuple[str, Optional[str]]:
            if need[i]:
                p, d = self.expr(operands[i])
                return p, self.compared_tangent(d, operands[i])
            return self.verbatim(operands[i]), None

        values.append(operand(0))
        depth = 0
        for i, op in enumerate(node.ops):
            if i > 0:
                self.line(f"if {c}:")
                self.indent += 1
                depth += 1
            values.append(operand(i + 1))
            (p, pd), (q, qd) = values[i], values[i + 1]
            opsrc = {ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">",
                     ast.GtE: ">=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
                     ast.NotIn: "not in"}[type(op)]
            self.line(f"{c} = {_par(p)} {opsrc} {_par(q)}")
            if isinstance(op, (ast.Eq, ast.NotEq)) and (self.active(operands[i]) or
                                                         self.active(operands[i + 1])):
                self.leave_test(c, pd, qd, isinstance(op, ast.Eq))
        self.indent -= depth
        return c

    def compared_tangent(self, d, node: ast.AST):
        """The tangent of an operand of an equality test (its zero where it has none)."""
        return d if d is not None else _zsrc(self.zero_of(node))

    def leave_test(self, c: str, pd, qd, is_eq: bool) -> None:
        """Where the equality ``c`` holds but the direction leaves it (the operands' tangents
        ``pd``, ``qd`` differ), take the generic path (the == rule)."""
        neg = "" if is_eq else "not "
        self.line(f"if {neg}{c} and {_par(pd)} != {_par(qd)}:")
        with self.block():
            self.line(f"{c} = {'False' if is_eq else 'True'}")
            self.line(f"{self.brk} = True")

    # -- statements ----------------------------------------------------------------------------------
    def stmts(self, body: list[ast.stmt]) -> None:
        for s in body:
            self.stmt(s)

    def stmt(self, s: ast.stmt) -> None:
        if isinstance(s, ast.Expr):
            if isinstance(s.value, ast.Constant) and isinstance(s.value.value, str):
                return  # a docstring or a bare string
            self.line(ast.unparse(s))
        elif isinstance(s, (ast.Pass, ast.Break, ast.Continue, ast.Raise, ast.Assert)):
            self.line(ast.unparse(s))
        elif isinstance(s, ast.Assign):
            if len(s.targets) == 1:
                self.assign(s.targets[0], s.value)
            else:
                p, d = self.expr(s.value)
                t = self.tmp()
                self.line(f"{t} = {p}")
                td = None
                if d is not None:
                    td = self._fresh(t + "_d")
                    self.line(f"{td} = {d}")
                for target in s.targets:
                    self._store(target, t, td, s.value)
        elif isinstance(s, ast.AugAssign):
            self.assign(s.target, self._aug_value(s))
        elif isinstance(s, ast.AnnAssign):
            if s.value is not None:
                self.assign(s.target, s.value)
        elif isinstance(s, ast.Return):
            self.ret(s)
        elif isinstance(s, ast.If):
            cond = self.test(s.test)
            self.line(f"if {cond}:")
            with self.block():
                self.stmts(s.body)
            if s.orelse:
                self.line("else:")
                with self.block():
                    self.stmts(s.orelse)
        elif isinstance(s, ast.While):
            self.line(f"while {ast.unparse(s.test)}:")
            self.while_depth += 1
            with self.block():
                self.stmts(s.body)
            self.while_depth -= 1
            if s.orelse:
                self.line("else:")
                with self.block():
                    self.stmts(s.orelse)
        elif isinstance(s, ast.For):
            if not isinstance(s.target, ast.Name):
                raise _Unsupported(s, "a for loop with a tuple target")
            self._for_zero(s.iter)
            self.line(f"for {s.target.id} in {ast.unparse(s.iter)}:")
            with self.block():
                if s.target.id in self.active_locals:
                    self.line(f"{self.tname(s.target.id)} = 0.0")
                self.stmts(s.body)
            if s.orelse:
                self.line("else:")
                with self.block():
                    self.stmts(s.orelse)
        else:  # pragma: no cover - validated
            raise _Unsupported(s, f"a {type(s).__name__} statement")

    def assign(self, target: ast.AST, value: ast.AST) -> None:
        p, d = self.expr(value)
        self._store(target, p, d, value)

    def _tangent_target(self, target: ast.AST) -> Optional[str]:
        if isinstance(target, ast.Name):
            return self.tname(target.id) if target.id in self.active_locals else None
        if isinstance(target, (ast.Tuple, ast.List)):
            parts = [self._tangent_target(e) for e in target.elts]
            if all(x is None for x in parts):
                return None
            return "(" + "".join(f"{x if x is not None else self._unused()}, "
                                 for x in parts) + ")"
        raise _Unsupported(target, "an assignment to an item or attribute")  # pragma: no cover

    def _unused(self) -> str:
        if not hasattr(self, "_unused_name"):
            self._unused_name = self._fresh("_ad_unused")
        return self._unused_name

    def _store(self, target: ast.AST, p: str, d: Optional[str], value: ast.AST) -> None:
        tt = self._tangent_target(target)
        if tt is not None:
            self.line(f"{tt} = {d if d is not None else _zsrc(self.zero_of(value))}")
        self.line(f"{ast.unparse(target)} = {p}")

    def ret(self, s: ast.Return) -> None:
        if s.value is None:
            p, d = "None", "None"
        else:
            p, d = self.expr(s.value)  # type: ignore[assignment]
            d = d if d is not None else _zsrc(self.zero_of(s.value))
        if self.has_brk_any:  # the body of the == rule: the wrapper fixes the primal
            self.line(f"return {p}, {d}, {self.brk}")
        else:
            self.line(f"return {p}, {d}")

    # -- the function ---------------------------------------------------------------------------------
    def build(self) -> types.FunctionType:
        try:
            fn = self._parse()
            self._validate(fn)
            self._check_code(fn)
            self._collect_locals(fn)
            self._tnames: dict[str, str] = {}
            self._activity(fn)
            self.brk = self._fresh("_ad_generic")
            self.has_brk_any = self.owner.equality == "generic" and self._any_active_eq(fn.body)
            for p in self.params:  # tangent parameter names first, in order
                self.tname(p)
            header_params = self.params + [self.tname(p) for p in self.params]
            if self.template:
                assert self.bind_name is not None
                def_name = jvp_name(self.bind_name)
                primal = self.bind_name
            else:
                def_name = self._fresh(jvp_name(self.plain.__name__))
                primal = self._bind_global(self.plain, "primal_" + self.plain.__name__)
            self._bind_math()
            for p in self.params:  # an inactive parameter given a differentiated value later
                if p in self.inactive_params and p in self.active_locals:
                    self.line(f"{self.tname(p)} = 0.0")
            if self.has_brk_any:
                self.line(f"{self.brk} = False")
            # a reassigned parameter: its tangent is a local like any other's
            self.stmts(fn.body)
        except _Unsupported as exc:
            raise self._error(exc.node, exc.construct) from None
        params = ", ".join(header_params)
        if self.has_brk_any:
            # The body returns (out, out_d, whether the generic path of the == rule was
            # taken); the wrapper then recomputes the primal with the law itself (one call
            # site, so numba inlines the law once, not at every return).
            body_name = def_name + "_body" if self.template else self._fresh(def_name + "_body")
            o, od, g = (self._fresh(n) for n in ("_ad_out", "_ad_out_d", "_ad_gen"))
            src = (f"def {body_name}({params}):\n" + "\n".join(self.out) + "\n\n\n"
                   f"def {def_name}({params}):\n"
                   f"    {o}, {od}, {g} = {body_name}({params})\n"
                   f"    if {g}:\n"
                   f"        return {primal}({', '.join(self.params)}), {od}\n"
                   f"    return {o}, {od}\n")
        else:
            body_name = None
            src = f"def {def_name}({params}):\n" + "\n".join(self.out) + "\n"
        n = next(self.owner._counter)
        filename = f"<musclebench tangent of {self.qualname} #{n}>"
        linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
        code = compile(src, filename, "exec")
        exec(code, self.globs)  # noqa: S102 - our own generated source
        f = self.globs[def_name]
        f.__module__ = self.plain.__module__
        f.__qualname__ = self.plain.__qualname__ + "_jvp"
        f.__doc__ = (f"Tangent of {self.qualname} (forward-mode derivative, generated by "
                     f"musclebench.kernel.autodiff {GENERATOR_VERSION}): returns (out, out_d).")
        f.__musclebench_source__ = src  # type: ignore[attr-defined]
        f.__musclebench_primal__ = self.plain  # type: ignore[attr-defined]
        if body_name is not None:
            body = self.globs[body_name]
            body.__module__ = f.__module__
            body.__qualname__ = f.__qualname__ + "_body"
            if self.template:
                self.owner.bound[body_name] = body
        return f

    def _bind_math(self) -> None:
        if self.globs.get("_ad_math") is not math:
            if "_ad_math" in self.globs and not self.template:  # pragma: no cover
                raise _Unsupported(None, "the global name _ad_math is taken")
            self.globs["_ad_math"] = math

    def _any_active_eq(self, body: list[ast.stmt]) -> bool:
        """Whether an if statement or conditional expression outside while loops tests the
        equality of differentiated values."""
        for s in body:
            if isinstance(s, ast.While):
                continue
            for field, value in ast.iter_fields(s):
                if field in ("body", "orelse"):
                    continue
                for v in value if isinstance(value, list) else [value]:
                    if isinstance(v, ast.AST) and any(
                            isinstance(n, ast.IfExp) and self._has_active_eq(n.test)
                            for n in ast.walk(v)):
                        return True
            if isinstance(s, ast.If) and self._has_active_eq(s.test):
                return True
            if isinstance(s, (ast.If, ast.For)) and (self._any_active_eq(s.body)
                                                    or self._any_active_eq(s.orelse)):
                return True
        return False


# ---- vector (multi-lane) tangents ------------------------------------------------------------
#: Kinds of the arguments of :func:`vector_tangent`.
FLOAT = "float"
INACTIVE = None
Kind = Union[None, str, tuple]


def tuple_kind(n: int, item: Kind = FLOAT) -> tuple:
    """The kind of an argument that is a tuple of ``n`` values of kind ``item`` (a state)."""
    return ("tuple", (item,) * n)


def record_kind(fields: Iterable[str]) -> tuple:
    """The kind of an argument that is a parameter record with these fields (floats)."""
    return ("record", tuple(fields))


def _normal_kind(k: object) -> Kind:
    if k is None or k == "inactive":
        return None
    if k == FLOAT:
        return FLOAT
    if isinstance(k, tuple) and len(k) == 2 and k[0] == "tuple":
        return ("tuple", tuple(_normal_kind(i) for i in k[1]))
    if isinstance(k, tuple) and len(k) == 2 and k[0] == "record":
        return ("record", tuple(str(f) for f in k[1]))
    raise ValueError(f"not an argument kind: {k!r} (use 'float', 'inactive', tuple_kind(n) or "
                     "record_kind(fields))")


class _Guard:
    """The base of a term that counts only in the lanes where the tangent ``lin`` is non-zero
    (a partial derivative that may be infinite or undefined there: the safe rules)."""

    __slots__ = ("lin",)

    def __init__(self, lin: "_Lin"):
        self.lin = lin


class _Lin:
    """A scalar's tangent, kept as a linear combination of workspace rows: ``terms`` are
    (partial, base) with the partial a primal expression (a name or a literal) and the base a
    row (an int expression) or a :class:`_Guard`. It is written into a row only where one is
    needed (a variable assigned in several places, an output, a helper's argument), so that a
    chain of operations on few inputs costs one loop over the lanes, not one per operation."""

    __slots__ = ("terms",)

    def __init__(self, terms: Iterable[tuple]):
        self.terms = [tuple(t) for t in terms]


def _unit(row: str) -> _Lin:
    return _Lin([("1.0", row)])


def _unit_row(lin: "_Lin") -> Optional[str]:
    """The row ``lin`` is, if it is one row exactly."""
    if len(lin.terms) == 1 and isinstance(lin.terms[0][1], str) and \
            _literal_number(lin.terms[0][0]) == 1.0:
        return lin.terms[0][1]
    return None


def _lin_rows(lin: "_Lin") -> list:
    out = []
    for _, base in lin.terms:
        if isinstance(base, _Guard):
            out += _lin_rows(base.lin)
        else:
            out.append(base)
    return out


def _vt_rows(vt: object) -> list:
    if isinstance(vt, _Lin):
        return _lin_rows(vt)
    if isinstance(vt, _Tup):
        return [r for i in vt.items for r in _vt_rows(i)]
    return []


class _Tup:
    """A tuple's tangent: its items' (None: zero)."""

    __slots__ = ("items",)

    def __init__(self, items: Iterable[object]):
        self.items = list(items)


class _Rec:
    """A parameter record's tangent: field i in row ``base + i``."""

    __slots__ = ("fields", "base")

    def __init__(self, fields: tuple, base: str):
        self.fields = fields
        self.base = base


LEAF = "leaf"  # the shape of a scalar result; a tuple result's shape is a tuple of shapes
_MAX_TERMS = 16  # a longer combination is written into a row (bounds the generated code)


def _kind_of(vt: object) -> Kind:
    if vt is None:
        return None
    if isinstance(vt, _Lin):
        return FLOAT
    if isinstance(vt, _Tup):
        return ("tuple", tuple(_kind_of(i) for i in vt.items))
    assert isinstance(vt, _Rec)
    return ("record", vt.fields)


def _vt_from_kind(kind: Kind, src: str) -> object:
    """The tangent of an argument of ``kind`` whose rows are the runtime structure ``src``."""
    if kind is None:
        return None
    if kind == FLOAT:
        return _unit(src)
    if kind[0] == "tuple":
        return _Tup(_vt_from_kind(k, f"{src}[{i}]") for i, k in enumerate(kind[1]))
    return _Rec(kind[1], src)


def _leaves(shape: object) -> int:
    return 1 if shape == LEAF else sum(_leaves(s) for s in shape)  # type: ignore[union-attr]


def _literal_number(s: str) -> Optional[float]:
    try:
        v = ast.literal_eval(s)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return None
    return float(v) if _is_number(v) and not isinstance(v, bool) else None


def _guarded(coef: str) -> bool:
    """Whether a rule's partial derivative may be infinite or undefined where its direction is
    zero (the safe rules): such a term counts only in lanes where the tangent is non-zero."""
    return "_ad_math.inf" in coef or "_ad_math.nan" in coef


class _VectorFunction:
    """A generated vector tangent (see :meth:`Differentiator.vector`)."""

    def __init__(self, function, name: str, shape, rows: int, may_mix: bool, sources: list,
                 plain: types.FunctionType):
        self.function = function
        self.name = name
        self.shape = shape
        self.rows = rows
        self.may_mix = may_mix
        self.sources = sources
        self.plain = plain


class _VectorGenerator(_Generator):
    """Generates the vector tangent of one function.

    The primal is computed in scalars exactly as :class:`_Generator` computes it. The tangent
    of every active scalar is a :class:`_Lin` over workspace rows: an operation multiplies the
    partial derivatives of its rule (:meth:`binop_rule`, :meth:`call_rule`,
    :data:`CUSTOM_PARTIALS`, with a unit tangent in place of each operand's) into its operands'
    combinations, in scalars, once; a loop over the lanes writes a combination into a row
    where one is needed. Rows: the arguments' (never written), the outputs', and from ``tmp``
    on the function's own (one per stored value; a variable assigned once at the top of the
    function keeps its combination) followed by its helpers' (called with ``tmp`` past its
    own, so they never overwrite a live row)."""

    def __init__(self, owner: "Differentiator", plain: types.FunctionType, kinds: tuple,
                 shape: object):
        super().__init__(owner, plain, resolve=plain.__globals__, globs=dict(plain.__globals__),
                         template=False, inactive=frozenset(), bind_name=None)
        self.kinds = kinds
        self.shape = shape  # of the result: LEAF, a tuple of shapes, or None (from the returns)
        self.n_rows = 0
        self.callee_rows = 0
        self.callees_used = False
        self.zero_row: Optional[str] = None
        self.storage: dict[str, object] = {}  # variable -> its rows (or its combination)
        self.stable: set[str] = set()  # rows written once, before anything reads them
        self.depth = 0  # nesting of the function's if/for/while statements
        self.may_mix = False
        self.sources: list[str] = []
        self.out_names: list[str] = []

    # -- rows, coefficients, lanes -----------------------------------------------------------
    def new_row(self) -> str:
        r = f"({self.TB} + {self.n_rows})"
        self.n_rows += 1
        return r

    def temp_row(self) -> str:
        """A row for a value computed by the current statement (stable at the top level)."""
        r = self.new_row()
        if self.depth == 0:
            self.stable.add(r)
        return r

    def _zero(self) -> str:
        if self.zero_row is None:
            self.zero_row = self.new_row()
            self.stable.add(self.zero_row)
        return self.zero_row

    def _coef(self, expr: str) -> str:
        """``expr`` as an atom: a literal, a name, or a new variable holding it."""
        lit = _literal_number(expr)
        if lit is not None:
            return repr(lit)
        if re.fullmatch(r"[A-Za-z_]\w*", expr):
            return expr
        k = self._fresh("_ad_k")
        self.line(f"{k} = {expr}")
        return k

    def _mul(self, a: str, b: str) -> str:
        la, lb = _literal_number(a), _literal_number(b)
        if la is not None and lb is not None:
            return repr(la * lb)
        if la == 1.0:
            return b
        if lb == 1.0:
            return a
        if la == -1.0:
            return self._coef(f"-{_par(b)}")
        if lb == -1.0:
            return self._coef(f"-{_par(a)}")
        return self._coef(f"{_par(a)} * {_par(b)}")

    def combine(self, parts: list) -> Optional["_Lin"]:
        """Σ partial · tangent over ``parts`` ((partial expression, _Lin[, guarded])); guarded
        (by default where the rule's partial may be infinite or undefined) terms count only in
        the lanes where their tangent is non-zero."""
        terms: list = []
        for part in parts:
            k, lin = part[0], part[1]
            if lin is None or _literal_number(k) == 0.0:
                continue
            if part[2] if len(part) > 2 else _guarded(k):
                row = _unit_row(lin)
                terms.append((self._coef(k), _Guard(lin if row is None else _unit(row))))
                continue
            k = self._coef(k)
            for c, base in lin.terms:
                terms.append((self._mul(k, c), base))
        merged: list = []
        for c, base in terms:  # one term per row, and per guard (the same lane test)
            for i, (c2, b2) in enumerate(merged):
                if b2 is base or (isinstance(base, str) and b2 == base):
                    merged[i] = (self._coef(f"{_par(c2)} + {_par(c)}"), base)
                    break
            else:
                merged.append((c, base))
        merged = [(c, b) for c, b in merged if _literal_number(c) != 0.0]
        if not merged:
            return None
        out = _Lin(merged)
        if len(merged) > _MAX_TERMS:
            out = _unit(self.materialise(out))
        return out

    def _lane_value(self, lin: "_Lin", offs: dict, pre: list) -> str:
        parts = []
        for c, base in lin.terms:
            if isinstance(base, _Guard):
                g = self._fresh("_ad_g")
                pre.append(f"{g} = {self._lane_value(base.lin, offs, pre)}")
                lit = _literal_number(c)
                e = g if lit == 1.0 else f"{c} * {g}"
                parts.append(("+", f"({e} if {g} != 0.0 else 0.0)"))
                continue
            if base not in offs:
                v = self._fresh("_ad_o")
                self.line(f"{v} = {base} * {self.LDW}")
                offs[base] = v
            w = f"{self.W}[{offs[base]} + {self.C}]"
            lit = _literal_number(c)
            if lit == 1.0:
                parts.append(("+", w))
            elif lit == -1.0:
                parts.append(("-", w))
            else:
                parts.append(("+", f"{c} * {w}"))
        if not parts:
            return "0.0"
        s0, e0 = parts[0]
        return (f"-{e0}" if s0 == "-" else e0) + "".join(f" {s} {e}" for s, e in parts[1:])

    def materialise(self, lin: Optional["_Lin"], dest: Optional[str] = None) -> str:
        """Write ``lin`` (None: zero) into row ``dest`` (a new one if None): one loop over the
        lanes, every value it reads computed before the row is written."""
        if dest is None:
            row = _unit_row(lin) if lin is not None else None
            if row is not None:
                return row
            dest = self.temp_row()
        elif lin is not None and _unit_row(lin) == dest:
            return dest
        offs: dict = {}
        pre: list = []
        value = self._lane_value(lin, offs, pre) if lin is not None else "0.0"
        oz = self._fresh("_ad_o")
        self.line(f"{oz} = {dest} * {self.LDW}")
        self.line(f"for {self.C} in range({self.LO}, {self.HI}):")
        for p in pre:
            self.line(f"    {p}")
        self.line(f"    {self.W}[{oz} + {self.C}] = {value}")
        return dest

    def as_row(self, lin: Optional["_Lin"]) -> str:
        """A row holding ``lin`` (the shared zero row for None)."""
        if lin is None:
            return self._zero()
        return self.materialise(lin)

    def vop(self, t: str, prim: str, parts: list, bad: Optional[str]) -> tuple[str, object]:
        """Emit ``t = prim`` and its tangent Σ partial · operand tangent (the vector
        :meth:`emit_op`); on the generic path of the == rule an operation outside its domain
        gives NaN, its tangent too."""
        parts = [(k, lin) for k, lin in parts if lin is not None]
        if not parts:
            return self.emit_op(t, prim, None, bad)
        if bad is not None and self.has_brk_any:
            ks = [self._fresh("_ad_k") for _ in parts]
            self.line(f"if {self.brk} and ({bad}):")
            with self.block():
                self.line(f"{t} = _ad_math.nan")
                for k in ks:
                    self.line(f"{k} = _ad_math.nan")
            self.line("else:")
            with self.block():
                self.line(f"{t} = {prim}")
                for k, (expr, _) in zip(ks, parts):
                    self.line(f"{k} = {expr}")
            return t, self.combine([(k, lin, _guarded(e)) for k, (e, lin) in zip(ks, parts)])
        self.line(f"{t} = {prim}")
        return t, self.combine(parts)

    # -- variables ----------------------------------------------------------------------------
    def _shape_of(self, vt: object, value: Optional[ast.AST]) -> object:
        if vt is None:
            z = self.zero_of(value) if value is not None else SCALAR
            return self._zero_shape(z, value)
        if isinstance(vt, _Lin):
            return LEAF
        if isinstance(vt, _Tup):
            return tuple(self._shape_of(i, None) for i in vt.items)
        return ("record", vt.fields)  # type: ignore[union-attr]

    def _zero_shape(self, z: Zero, node: Optional[ast.AST]) -> object:
        if z == SCALAR:
            return LEAF
        if isinstance(z, tuple):
            return tuple(self._zero_shape(e, node) for e in z)
        raise _Unsupported(node, f"a value of unknown structure ({z}) assigned to a "
                           "differentiated variable (vector tangents)")

    def _alloc(self, shape: object) -> object:
        if shape == LEAF:
            return _unit(self.new_row())
        if isinstance(shape, tuple) and shape and shape[0] == "record":
            return _Rec(shape[1], self._fresh("_ad_rec"))
        return _Tup(self._alloc(s) for s in shape)  # type: ignore[union-attr]

    def _writes(self, storage: object, vt: object, node: Optional[ast.AST], out: list) -> None:
        """(row, combination) pairs storing ``vt`` into a variable's rows ``storage``."""
        if isinstance(storage, _Lin):
            if vt is not None and not isinstance(vt, _Lin):
                raise _Unsupported(node, "a tuple or record assigned where a number was "
                                   "(vector tangents)")
            out.append((_unit_row(storage), vt))
        elif isinstance(storage, _Tup):
            if vt is None:
                for s in storage.items:
                    self._writes(s, None, node, out)
            elif isinstance(vt, _Tup) and len(vt.items) == len(storage.items):
                for s, v in zip(storage.items, vt.items):
                    self._writes(s, v, node, out)
            else:
                raise _Unsupported(node, "values of different structure assigned to one "
                                   "variable (vector tangents)")
        else:
            assert isinstance(storage, _Rec)
            if not isinstance(vt, _Rec) or vt.fields != storage.fields:
                raise _Unsupported(node, "a record variable assigned something other than "
                                   "a record of the same fields (vector tangents)")
            self.line(f"{storage.base} = {vt.base}")

    def _lazy(self, name: str) -> bool:
        """Whether ``name`` keeps its combination: assigned once, at the top of the function."""
        return self.depth == 0 and self.assign_count.get(name, 0) == 1 and \
            name not in self.params

    def _stable(self, vt: object) -> object:
        """``vt`` with every combination reading a row that may still change written into a
        row of its own."""
        if isinstance(vt, _Lin):
            if all(r in self.stable for r in _lin_rows(vt)):
                return vt
            return _unit(self.materialise(vt, self.temp_row()))
        if isinstance(vt, _Tup):
            return _Tup(self._stable(i) for i in vt.items)
        return vt

    def store(self, writes: list) -> None:
        """Store (name, tangent, value node) for each differentiated variable assigned."""
        pending = []
        for name, vt, node in writes:
            if self._lazy(name):
                self.storage[name] = self._stable(vt) if vt is not None else None
                if vt is None:
                    self.storage[name] = self._zero_value(self._shape_of(None, node))
                continue
            st = self.storage.get(name)
            if st is None:
                st = self.storage[name] = self._alloc(self._shape_of(vt, node))
            self._writes(st, vt, node, pending)
        dests = {row for row, _ in pending}
        if len(pending) > 1:  # a swap (a, b = b, a): read every source before writing
            pending = [(row, _unit(self.materialise(lin, self.temp_row())) if lin is not None
                        and (set(_lin_rows(lin)) & (dests - {row})) else lin)
                       for row, lin in pending]
        for row, lin in pending:
            self.materialise(lin, row)

    def _zero_value(self, shape: object) -> object:
        """The tangent of a variable assigned once a value without one."""
        if shape == LEAF:
            return None
        if isinstance(shape, tuple) and shape and shape[0] == "record":  # pragma: no cover
            raise _Unsupported(None, "a record without a tangent (vector tangents)")
        return _Tup(self._zero_value(s) for s in shape)  # type: ignore[union-attr]

    # -- expressions ---------------------------------------------------------------------------------
    def expr(self, node: ast.AST) -> tuple[str, object]:  # type: ignore[override]
        """Emit ``node``: (primal atom, tangent: None when statically zero)."""
        if not self.active(node):
            return self.verbatim(node), None
        if isinstance(node, ast.Name):
            if node.id in self.params and node.id not in self.reassigned_params:
                return node.id, self.param_vt[node.id]
            if node.id not in self.storage:
                raise _Unsupported(node, f"{node.id} read before it is assigned a "
                                   "differentiated value (vector tangents)")
            return node.id, self.storage[node.id]
        if isinstance(node, ast.Attribute):
            base, bvt = self.expr(node.value)
            p = f"{_par(base)}.{node.attr}"
            if bvt is None:
                return p, None
            if not isinstance(bvt, _Rec) or node.attr not in bvt.fields:
                raise _Unsupported(node, f"attribute {node.attr} of something other than a "
                                   "parameter record with that field (vector tangents)")
            row = f"({bvt.base} + {bvt.fields.index(node.attr)})"
            self.stable.add(row)  # a record's rows are an argument's: never written
            return p, _unit(row)
        if isinstance(node, ast.Subscript):
            return self.subscript(node)
        if isinstance(node, ast.Tuple):
            parts = [self.expr(e) for e in node.elts]
            return "(" + "".join(f"{p}, " for p, _ in parts) + ")", _Tup(v for _, v in parts)
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.UnaryOp):
            v, vt = self.expr(node.operand)
            t = self.tmp()
            if vt is not None and not isinstance(vt, _Lin):
                raise _Unsupported(node, "a unary operator on a tuple (vector tangents)")
            if isinstance(node.op, ast.UAdd):
                self.line(f"{t} = +{_par(v)}")
                return t, vt
            return self.vop(t, f"-{_par(v)}", [("-1.0", vt)], None)
        if isinstance(node, ast.IfExp):
            return self.ifexp(node)
        if isinstance(node, ast.Call):
            return self.call(node)
        raise _Unsupported(node, f"a {type(node).__name__} expression")  # pragma: no cover

    def subscript(self, node: ast.Subscript) -> tuple[str, object]:
        base, bvt = self.expr(node.value)
        idx = self.index(node.slice)
        p = f"{_par(base)}[{idx}]"
        if bvt is None:
            return p, None
        if not isinstance(bvt, _Tup):
            raise _Unsupported(node, "a subscript of something other than a tuple (vector "
                               "tangents)")
        s = node.slice
        const = self._literal(s)
        if const is not None and float(const).is_integer():
            try:
                return p, bvt.items[int(const)]
            except IndexError:
                raise _Unsupported(node, "a tuple index out of range") from None
        if isinstance(s, ast.Slice):
            bounds = [self._literal(x) if x is not None else None
                      for x in (s.lower, s.upper, s.step)]
            if any(x is not None and (b is None or not float(b).is_integer())
                   for x, b in zip((s.lower, s.upper, s.step), bounds)):
                raise _Unsupported(node, "a slice of a differentiated tuple with computed "
                                   "bounds (vector tangents)")
            sl = slice(*[int(b) if b is not None else None for b in bounds])
            return p, _Tup(bvt.items[sl])
        if any(not (i is None or isinstance(i, _Lin)) for i in bvt.items):
            raise _Unsupported(node, "a computed index into a tuple of tuples or records "
                               "(vector tangents)")
        rows = [self.as_row(i) for i in bvt.items]
        rt = self._fresh("_ad_rows")
        self.line(f"{rt} = (" + "".join(f"{r}, " for r in rows) + ")")
        row = f"{rt}[{idx}]"
        if all(r in self.stable for r in rows):
            self.stable.add(row)
        return p, _unit(row)

    def binop(self, node: ast.BinOp) -> tuple[str, object]:
        a, av = self.expr(node.left)
        b, bv = self.expr(node.right)
        t = self.tmp()
        op = type(node.op)
        prim = f"{_par(a)} {_OPS[op]} {_par(b)}"
        if isinstance(av, (_Tup, _Rec)) or isinstance(bv, (_Tup, _Rec)):
            return self._tuple_binop(node, t, prim, av, bv)
        parts = []
        bad = None
        if av is not None:
            d, bad = self.binop_rule(node, a, "1.0", b, None, t)
            if d is not None:
                parts.append((d, av))
        if bv is not None:
            d, bad = self.binop_rule(node, a, None, b, "1.0", t)
            if d is not None:
                parts.append((d, bv))
        if av is None and bv is None:
            bad = self.binop_rule(node, a, "1.0", b, None, t)[1]
        return self.vop(t, prim, parts, bad)

    def _tuple_binop(self, node: ast.BinOp, t: str, prim: str, av, bv) -> tuple[str, object]:
        op = type(node.op)

        def items(vt, n: ast.AST) -> list:
            if isinstance(vt, _Tup):
                return vt.items
            if vt is None:
                z = self.zero_of(n)
                if isinstance(z, tuple):
                    return [None] * len(z)
            raise _Unsupported(node, "tuple arithmetic on operands of unknown length (vector "
                               "tangents)")

        if op is ast.Add:
            out = _Tup(items(av, node.left) + items(bv, node.right))
        elif op is ast.Mult:
            tup, n = (av, node.right) if isinstance(av, _Tup) else (bv, node.left)
            k = self._literal(n)
            if not isinstance(tup, _Tup) or k is None or not float(k).is_integer():
                raise _Unsupported(node, "a tuple repeated a computed number of times (vector "
                                   "tangents)")
            out = _Tup(tup.items * int(k))
        else:
            raise _Unsupported(node, f"the operator {_OPS[op]} on tuples")
        self.line(f"{t} = {prim}")
        return t, out

    def ifexp(self, node: ast.IfExp) -> tuple[str, object]:
        t = self.tmp()
        cond = self.test(node.test)
        results = []
        marks = []
        for i, branch in enumerate((node.body, node.orelse)):
            self.line(f"if {cond}:" if i == 0 else "else:")
            with self.block():
                v, vt = self.expr(branch)
                self.line(f"{t} = {v}")
                marks.append(len(self.out))  # where the branch's tangent is stored
                results.append((vt, branch, self.indent))
        vts = [vt for vt, _, _ in results]
        if all(vt is None for vt in vts):
            return t, None
        shape = next(self._shape_of(vt, b) for vt, b, _ in results if vt is not None)
        st = self._alloc(shape)
        for r in _vt_rows(st):
            if self.depth == 0:
                self.stable.add(r)
        # store each branch's tangent at the end of its branch
        for (vt, branch, indent), mark in sorted(zip(results, marks), key=lambda x: -x[1]):
            saved_out, saved_indent = self.out, self.indent
            self.out, self.indent = [], indent
            pending: list = []
            self._writes(st, vt, branch, pending)
            for row, lin in pending:
                self.materialise(lin, row)
            saved_out[mark:mark] = self.out
            self.out, self.indent = saved_out, saved_indent
        return t, st

    def call(self, node: ast.Call) -> tuple[str, object]:
        kind, value = self._callee(node)
        if kind == "helper":
            return self.helper_call(node, value)  # type: ignore[arg-type]
        if node.keywords:
            raise _Unsupported(node, f"keyword arguments to {ast.unparse(node.func)}")
        func = self.verbatim(node.func) if not isinstance(node.func, (ast.Name, ast.Attribute)) \
            else ast.unparse(node.func)
        args = [self.expr(a) for a in node.args]
        for (_, vt), a in zip(args, node.args):
            if vt is not None and not isinstance(vt, _Lin):
                raise _Unsupported(a, f"a tuple or record passed to {ast.unparse(node.func)}")
        t = self.tmp()
        prim = f"{func}({', '.join(p for p, _ in args)})"
        parts = []
        bad = None
        for i, (_, vt) in enumerate(args):
            if vt is None:
                continue
            atoms = [(p, "1.0" if j == i else None) for j, (p, _) in enumerate(args)]
            d, bad = self.call_rule(kind, value, node, atoms, t)
            if d is not None:
                parts.append((d, vt))
        if all(vt is None for _, vt in args) and args:
            atoms = [(p, "1.0" if j == 0 else None) for j, (p, _) in enumerate(args)]
            bad = self.call_rule(kind, value, node, atoms, t)[1]
        return self.vop(t, prim, parts, bad)

    def helper_call(self, node: ast.Call, plain: types.FunctionType  # type: ignore[override]
                    ) -> tuple[str, object]:
        sig_params = inspect.signature(plain).parameters
        if {p.kind for p in sig_params.values()} - {inspect.Parameter.POSITIONAL_OR_KEYWORD}:
            raise _Unsupported(node, f"a call of {_qualified(plain)}, which takes *args, "
                               "**kwargs, keyword-only or positional-only parameters")
        names = list(sig_params)
        bound: dict[str, ast.AST] = {}
        if len(node.args) > len(names):
            raise _Unsupported(node, f"too many arguments to {_qualified(plain)}")
        for name, a in zip(names, node.args):
            bound[name] = a
        for kw in node.keywords:
            if kw.arg is None or kw.arg not in sig_params or kw.arg in bound:
                raise _Unsupported(node, f"keyword argument {kw.arg!r} to {_qualified(plain)}")
            bound[kw.arg] = kw.value
        order = list(node.args) + [kw.value for kw in node.keywords]
        done = {id(a): self.expr(a) for a in order}
        prim, vts = [], []
        for name in names:
            if name in bound:
                p, vt = done[id(bound[name])]
            else:
                default = sig_params[name].default
                if default is inspect.Parameter.empty:
                    raise _Unsupported(node, f"missing argument {name!r} to "
                                       f"{_qualified(plain)}")
                p = repr(default) if _is_number(default) and not isinstance(
                    default, (np.generic,)) and math.isfinite(default) else \
                    self._bind_global(default, "default")
                vt = None
            prim.append(p)
            vts.append(vt)
        t = self.tmp()
        if all(vt is None for vt in vts):  # nothing it computes depends on the inputs
            f = self._bind_global(plain, plain.__name__)
            self.line(f"{t} = {f}({', '.join(prim)})")
            return t, None
        custom = CUSTOM_PARTIALS.get(plain) if self.owner.custom else None
        if custom is not None:
            if any(vt is not None and not isinstance(vt, _Lin) for vt in vts):
                raise _Unsupported(node, f"a tuple or record passed to {_qualified(plain)}")
            f = self._bind_global(custom, custom.__name__.lstrip("_"))
            ks = [self._fresh("_ad_p") for _ in vts]
            self.line(f"{t}, {', '.join(ks)} = {f}({', '.join(prim)})")
            terms = [(k, _Guard(vt if _unit_row(vt) is None else _unit(_unit_row(vt))))
                     for k, vt in zip(ks, vts) if vt is not None]
            return t, _Lin(terms)
        kinds = tuple(_kind_of(vt) for vt in vts)
        try:
            vf = self.owner._vector(plain, kinds, None)
        except NotDifferentiable as exc:
            raise exc.called_from(f"{self.qualname} (line "
                                  f"{self.first_line + node.lineno - 1})") from None
        fname = self._bind_global(vf.function, "vt_" + plain.__name__)
        self.sources.extend(s for s in vf.sources if s not in self.sources)
        self.callees_used = True
        self.callee_rows = max(self.callee_rows, vf.rows)
        self.may_mix = self.may_mix or vf.may_mix
        rows = [self._rows_src(vt) for vt in vts]
        outs = [self.temp_row() for _ in range(_leaves(vf.shape))]
        m = self._fresh("_ad_m")
        self.line(f"{t}, {m} = {fname}({', '.join(prim + rows)}, {self.W}, {self.LDW}, "
                  f"{self.LO}, {self.HI}, {self.TBC}{''.join(', ' + o for o in outs)})")
        if vf.may_mix:
            self.line(f"{self.MIX} = {self.MIX} or {m}")
        it = iter(outs)

        def build(shape):
            if shape == LEAF:
                return _unit(next(it))
            return _Tup(build(s) for s in shape)

        return t, build(vf.shape)

    def _rows_src(self, vt: object) -> str:
        """The runtime structure of rows a vector function takes for an argument."""
        if vt is None:
            return "0"
        if isinstance(vt, _Lin):
            return self.as_row(vt)
        if isinstance(vt, _Tup):
            return "(" + "".join(f"{self._rows_src(i)}, " for i in vt.items) + ")"
        return vt.base  # type: ignore[union-attr]

    # -- the == rule -----------------------------------------------------------------------------
    def compared_tangent(self, d, node: ast.AST):
        return d

    def _flat(self, vt: object, like: object = None) -> list:
        if isinstance(vt, _Lin):
            return [vt]
        if isinstance(vt, _Tup):
            ref = like.items if isinstance(like, _Tup) else [None] * len(vt.items)
            return [x for v, l in zip(vt.items, ref) for x in self._flat(v, l)]
        if vt is None:
            if like is None or isinstance(like, _Lin):
                return [None]
            if isinstance(like, _Tup):
                return [x for l in like.items for x in self._flat(None, l)]
        raise _Unsupported(None, "an equality test of records (vector tangents)")

    def leave_test(self, c: str, pd, qd, is_eq: bool) -> None:
        """The == rule lane by lane: the generic path if every lane leaves the equality, the
        branch taken if none does; otherwise the lanes are recomputed one at a time (the
        ``mixed`` flag the function returns; :func:`_vector_entry`)."""
        ps, qs = self._flat(pd, qd), self._flat(qd, pd)
        n = self._fresh("_ad_leave")
        neg = "" if is_eq else "not "
        self.line(f"if {neg}{c}:")
        with self.block():
            offs: dict = {}
            pre: list = []
            pairs = []
            for p, q in zip(ps, qs):
                wp = self._lane_value(p, offs, pre) if p is not None else "0.0"
                wq = self._lane_value(q, offs, pre) if q is not None else "0.0"
                pairs.append(f"({wp}) != ({wq})")
            self.line(f"{n} = 0")
            self.line(f"for {self.C} in range({self.LO}, {self.HI}):")
            for p in pre:
                self.line(f"    {p}")
            self.line(f"    if {' or '.join(pairs)}:")
            self.line(f"        {n} += 1")
            self.line(f"if {n} > 0 and {n} == {self.HI} - {self.LO}:")
            with self.block():
                self.line(f"{c} = {'False' if is_eq else 'True'}")
                self.line(f"{self.brk} = True")
            self.line(f"elif {n} > 0:")
            with self.block():
                self.line(f"{self.MIX} = True")
        self.may_mix = True

    # -- statements ------------------------------------------------------------------------------
    def stmt(self, s: ast.stmt) -> None:
        if isinstance(s, ast.For):
            if not isinstance(s.target, ast.Name):
                raise _Unsupported(s, "a for loop with a tuple target")
            self._for_zero(s.iter)
            self.line(f"for {s.target.id} in {ast.unparse(s.iter)}:")
            self.depth += 1
            with self.block():
                if s.target.id in self.active_locals:
                    self.store([(s.target.id, None, None)])
                self.stmts(s.body)
            if s.orelse:
                self.line("else:")
                with self.block():
                    self.stmts(s.orelse)
            self.depth -= 1
        elif isinstance(s, (ast.If, ast.While)):
            self.depth += 1
            super().stmt(s)
            self.depth -= 1
        elif isinstance(s, ast.Assign) and len(s.targets) > 1:
            p, vt = self.expr(s.value)
            t = self.tmp()
            self.line(f"{t} = {p}")
            for target in s.targets:
                self._store(target, t, vt, s.value)
        else:
            super().stmt(s)

    def assign(self, target: ast.AST, value: ast.AST) -> None:
        p, vt = self.expr(value)
        self._store(target, p, vt, value)

    def _targets(self, target: ast.AST, vt: object, value: Optional[ast.AST],
                 out: list) -> None:
        """(name, tangent, value node) of every differentiated name ``target`` assigns."""
        if isinstance(target, ast.Name):
            if target.id in self.active_locals:
                out.append((target.id, vt, value))
            return
        if not isinstance(target, (ast.Tuple, ast.List)):  # pragma: no cover - validated
            raise _Unsupported(target, "an assignment to an item or attribute")
        n = len(target.elts)
        values: list = [None] * n
        if isinstance(value, ast.Tuple) and len(value.elts) == n:
            values = list(value.elts)
        if vt is None:
            subs: list = [None] * n
            if values[0] is None and value is not None:
                z = self.zero_of(value)
                if isinstance(z, tuple) and len(z) == n:
                    values = [ast.Constant(0.0) if e == SCALAR else None for e in z]
        elif isinstance(vt, _Tup) and len(vt.items) == n:
            subs = vt.items
        else:
            raise _Unsupported(target, "unpacking something other than a tuple of that "
                               "length (vector tangents)")
        for e, v, nd in zip(target.elts, subs, values):
            self._targets(e, v, nd, out)

    def _store(self, target: ast.AST, p: str, d, value: ast.AST) -> None:  # type: ignore
        writes: list = []
        self._targets(target, d, value, writes)
        self.store(writes)
        self.line(f"{ast.unparse(target)} = {p}")

    def ret(self, s: ast.Return) -> None:
        if s.value is None:
            raise _Unsupported(s, "a return without a value")
        p, vt = self.expr(s.value)
        if self.shape is None:
            self.shape = self._shape_of(vt, s.value)
            if isinstance(self.shape, tuple) and self.shape and self.shape[0] == "record":
                raise _Unsupported(s, "a parameter record returned (vector tangents)")
        try:
            lins = self._leaf_lins(vt, self.shape)
        except _Unsupported as exc:
            raise _Unsupported(s, exc.construct) from None
        for o, lin in zip(self._outs(), lins):
            self.materialise(lin, o)
        if self.has_brk_any:
            self.line(f"return {p}, {self.brk}, {self.MIX}")
        else:
            self.line(f"return {p}, {self.MIX}")

    def _leaf_lins(self, vt: object, shape: object) -> list:
        """The combination of ``vt`` for each leaf of ``shape`` (None: zero)."""
        if shape == LEAF:
            if vt is None or isinstance(vt, _Lin):
                return [vt]
            raise _Unsupported(None, "a tuple or record returned where a number was "
                               "(vector tangents)")
        if isinstance(shape, tuple) and shape and shape[0] == "record":
            raise _Unsupported(None, "a parameter record returned (vector tangents)")
        if vt is None:
            return [x for s in shape for x in self._leaf_lins(None, s)]  # type: ignore
        if not isinstance(vt, _Tup) or len(vt.items) != len(shape):  # type: ignore[arg-type]
            raise _Unsupported(None, "returns of different structure (vector tangents)")
        return [x for v, s in zip(vt.items, shape) for x in self._leaf_lins(v, s)]  # type: ignore

    def _outs(self) -> list:
        while len(self.out_names) < _leaves(self.shape):
            self.out_names.append(self._fresh(f"_ad_out{len(self.out_names)}"))
        return self.out_names

    # -- the function ------------------------------------------------------------------------------
    def _count_assignments(self, fn: ast.FunctionDef) -> dict:
        counts: dict[str, int] = {}

        def names(t: ast.AST) -> list:
            return [n.id for n in ast.walk(t) if isinstance(n, ast.Name)]

        for node in ast.walk(fn):
            targets: list = []
            if isinstance(node, ast.Assign):
                targets = node.targets
            elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
                targets = [node.target]
            elif isinstance(node, ast.For):
                targets = [node.target]
            for t in targets:
                for n in names(t):
                    counts[n] = counts.get(n, 0) + (2 if isinstance(node, ast.AugAssign) else 1)
        return counts

    def build_vector(self) -> _VectorFunction:
        try:
            fn = self._parse()
            self._validate(fn)
            self._check_code(fn)
            self._collect_locals(fn)
            if len(self.kinds) != len(self.params):
                raise _Unsupported(fn, f"it takes {len(self.params)} arguments, not "
                                   f"{len(self.kinds)}")
            self.inactive_params = frozenset(p for p, k in zip(self.params, self.kinds)
                                             if k is None)
            self.assign_count = self._count_assignments(fn)
            self._tnames: dict[str, str] = {}
            self._activity(fn)
            self.brk = self._fresh("_ad_generic")
            self.has_brk_any = self.owner.equality == "generic" and self._any_active_eq(fn.body)
            self.W, self.LDW, self.LO, self.HI, self.TB, self.TBC, self.C, self.MIX = (
                self._fresh(n) for n in ("_ad_W", "_ad_ldw", "_ad_lo", "_ad_hi", "_ad_tmp",
                                         "_ad_tmp2", "_ad_c", "_ad_mixed"))
            rows = [self._fresh(f"{p}_r") for p in self.params]
            self.param_vt = {p: _vt_from_kind(k, r)
                             for p, k, r in zip(self.params, self.kinds, rows)}
            for vt in self.param_vt.values():
                self.stable.update(_vt_rows(vt))
            self._bind_math()
            primal = self._bind_global(self.plain, "primal_" + self.plain.__name__)
            self.depth = 1  # a reassigned parameter: rows of its own, from the argument's
            self.store([(p, self.param_vt[p], None) for p in self.params
                        if p in self.reassigned_params and p in self.active_locals])
            self.depth = 0
            self.stmts(fn.body)
            if self.shape is None:
                raise _Unsupported(fn, "it never returns a value")
        except _Unsupported as exc:
            raise self._error(exc.node, exc.construct) from None
        pre = [f"    {self.MIX} = False"]
        if self.has_brk_any:
            pre.append(f"    {self.brk} = False")
        if self.callees_used:
            pre.append(f"    {self.TBC} = {self.TB} + {self.n_rows}")
        if self.zero_row is not None:
            o = self._fresh("_ad_o")
            pre += [f"    {o} = {self.zero_row} * {self.LDW}",
                    f"    for {self.C} in range({self.LO}, {self.HI}):",
                    f"        {self.W}[{o} + {self.C}] = 0.0"]
        body = pre + self.out
        sig = ", ".join(self.params + rows + [self.W, self.LDW, self.LO, self.HI, self.TB]
                        + self._outs())
        name = self._fresh("vt_" + self.plain.__name__)
        if self.has_brk_any:
            body_name = self._fresh(name + "_body")
            o, g, m = (self._fresh(n) for n in ("_ad_o", "_ad_g", "_ad_m"))
            src = (f"def {body_name}({sig}):\n" + "\n".join(body) + "\n\n\n"
                   f"def {name}({sig}):\n"
                   f"    {o}, {g}, {m} = {body_name}({sig})\n"
                   f"    if {g}:\n"
                   f"        return {primal}({', '.join(self.params)}), {m}\n"
                   f"    return {o}, {m}\n")
        else:
            src = f"def {name}({sig}):\n" + "\n".join(body) + "\n"
        k = next(self.owner._counter)
        filename = f"<musclebench vector tangent of {self.qualname} #{k}>"
        linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
        exec(compile(src, filename, "exec"), self.globs)  # noqa: S102 - our own source
        f = self.globs[name]
        f.__module__ = self.plain.__module__
        f.__qualname__ = self.plain.__qualname__ + "_vt"
        f.__musclebench_source__ = src  # type: ignore[attr-defined]
        f.__musclebench_primal__ = self.plain  # type: ignore[attr-defined]
        if self.has_brk_any:
            self.globs[body_name].__module__ = f.__module__
        rows_total = self.n_rows + (self.callee_rows if self.callees_used else 0)
        return _VectorFunction(f, name, self.shape, rows_total, self.may_mix,
                               self.sources + [src], self.plain)


class VectorTangent:
    """The vector tangent of a function (:func:`vector_tangent`).

    Attributes
    ----------
    function
        ``f(a1, …, an, r1, …, rn, W, ldw, nl, tmp, o1, …, om) -> out``: the primal result (bit
        for bit the function's) and, into rows ``o1 … om`` of the workspace ``W`` (row r, lane
        c at ``W[r * ldw + c]``), the tangents of its ``m`` outputs along ``nl`` lanes, from the
        tangents of the arguments in rows ``r1 … rn`` (an int per float argument, a tuple of
        them per tuple, the first row of a record, its fields in order; anything for an
        inactive one). Rows from ``tmp`` on (:attr:`tmp_rows` of them) hold its intermediate
        values. A plain Python function: compile it with
        :func:`musclebench.kernel.laws.jittable`.
    tmp_rows
        Workspace rows it uses for intermediate values (its helpers' included).
    n_out
        Output rows (scalars of the result, in order).
    shape
        The result's structure: ``"leaf"`` for a number, a tuple of shapes for a tuple.
    source
        Every generated source it runs (its helpers' too), for inspection and cache keys.
    """

    def __init__(self, function, tmp_rows: int, shape, source: str):
        self.function = function
        self.tmp_rows = tmp_rows
        self.shape = shape
        self.n_out = _leaves(shape)
        self.source = source


def _vector_entry(vf: _VectorFunction, owner: Differentiator) -> VectorTangent:
    """The public entry of a vector function: the primal only; where the == rule met lanes
    that leave the equality and lanes that keep it, every lane is recomputed on its own."""
    plain = vf.plain
    params = list(inspect.signature(plain).parameters)
    taken = set(params) | {vf.name}
    names = {}
    for base in ("W", "ldw", "nl", "tmp", "o", "m", "c", "f"):
        n, k = f"_ad_{base}", 1
        while n in taken:
            k += 1
            n = f"_ad_{base}{k}"
        taken.add(n)
        names[base] = n
    rows = [f"_ad_r{i}" for i in range(len(params))]
    outs = [f"_ad_out{i}" for i in range(_leaves(vf.shape))]
    W, ldw, nl, tmp, o, m, c, f = (names[b] for b in ("W", "ldw", "nl", "tmp", "o", "m", "c",
                                                       "f"))
    sig = ", ".join(params + rows + [W, ldw, nl, tmp] + outs)
    all_sig = ", ".join(params + rows + [W, ldw, "0", nl, tmp] + outs)
    lane_sig = ", ".join(params + rows + [W, ldw, c, f"{c} + 1", tmp] + outs)
    name = "vt_" + plain.__name__ + "_lanes"
    src = f"def {name}({sig}):\n    {o}, {m} = {f}({all_sig})\n"
    if vf.may_mix:
        src += (f"    if {m}:\n"
                f"        for {c} in range({nl}):\n"
                f"            {o}, {m} = {f}({lane_sig})\n")
    src += f"    return {o}\n"
    globs = {f: vf.function}
    k = next(owner._counter)
    filename = f"<musclebench vector tangent of {_qualified(plain)} (lanes) #{k}>"
    linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
    exec(compile(src, filename, "exec"), globs)  # noqa: S102 - our own source
    fn = globs[name]
    fn.__module__ = plain.__module__
    fn.__qualname__ = plain.__qualname__ + "_vt"
    fn.__doc__ = (f"Vector tangent of {_qualified(plain)} (forward-mode derivative along "
                  f"lanes, generated by musclebench.kernel.autodiff {GENERATOR_VERSION}).")
    fn.__musclebench_primal__ = plain  # type: ignore[attr-defined]
    source = "\n".join(vf.sources + [src])
    fn.__musclebench_source__ = source  # type: ignore[attr-defined]
    return VectorTangent(fn, vf.rows, vf.shape, source)


def vector_tangent(func: Callable, kinds: Iterable[object], *, out: object = None
                   ) -> VectorTangent:
    """The vector (multi-lane) tangent of ``func``: its primal and its directional derivatives
    along many directions ("lanes") at once, in the rows of a workspace.

    The primal is computed once, in scalars, exactly as :func:`tangent` computes it (bit for
    bit the law's); every value that depends on the inputs has its tangent in a workspace row,
    each tangent operation one loop over the lanes whose partial derivatives are computed
    before it from the same rules as :func:`tangent`'s (safe rules, the == rule, custom
    tangents), so its lanes agree with :func:`tangent` along each direction.

    Parameters
    ----------
    func
        A plain function (or a numba dispatcher of one) whose source is available.
    kinds
        The kind of each positional parameter: ``"float"``, ``"inactive"`` (or None: a
        constant), :func:`tuple_kind` ``(n)`` (a tuple of floats, a state), or
        :func:`record_kind` ``(fields)`` (a parameter record).
    out
        The result's structure if known: ``"float"`` or ``n`` (a tuple of n floats); None
        takes it from the returns.

    Returns
    -------
    VectorTangent

    Raises
    ------
    NotDifferentiable
        For what :func:`tangent` cannot differentiate, and for what the vector tangent does
        not support on top: recursion, structures whose size is only known at run time.
    """
    return Differentiator().vector(func, kinds, out)
