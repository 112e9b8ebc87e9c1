"""A combination's ICE kernel: the compiled laws of its three sub-models in one address table.

The integrator (:mod:`~musclebench.kernel.integrator`) and the ICE template
(:mod:`~musclebench.kernel.template`: CE velocity, static equilibrium, outputs, the core laws)
are compiled once for every combination. Each sub-model's laws are compiled once, with that
sub-model (:mod:`~musclebench.kernel.submodel`), into C callbacks; a combination is the table of
their addresses and a layout vector (:mod:`~musclebench.kernel.abi`), so a combination of
compiled sub-models is ready at once and adding a plugin compiles only its sub-models —
built-in and third-party laws alike. The same source also runs uncompiled (``compiled=False``):
template, integrator and laws as plain Python on arrays — a debugging aid and a cross-check,
not a second implementation.

Caching: compiled output lives in ``<cache>``, ``$MUSCLEBENCH_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/musclebench`` (default ``~/.cache/musclebench``); spawned processes and Dask
workers on the same machine share it, and a cluster shares it by pointing the variable at a
shared directory (otherwise each worker compiles once). A sub-model whose laws numba cannot
compile runs uncompiled inside the compiled integrator (its wrappers become C callbacks into
Python), with one warning naming the sub-model, the function and the compiler's reason.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import sys
import tempfile
import threading
import types
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from ..model.roles import ROLES
from . import abi, integrator, jit, status, template
from . import cache
from .cache import cache_dir  # noqa: F401 - re-exported (musclebench.kernel.cache_dir)
from .contract import require_valid
from .submodel import (
    CORE, STUBS, CompiledSubModel, TangentWarning, slots_of, submodel_digest, wrappers_for,
)


class KernelCompileWarning(UserWarning):
    """A law could not be compiled; its sub-model runs on the uncompiled path."""


@dataclass
class CombinationKernel:
    """The kernel of one combination.

    Attributes
    ----------
    table, layout
        The address table of its laws (:data:`~musclebench.kernel.abi.SLOTS`; Python wrappers
        uncompiled) and its layout vector (:data:`~musclebench.kernel.abi.LAYOUT`).
    integrate
        The integrator they are passed to.
    compiled
        True if everything is compiled; False uncompiled, or when a sub-model numba cannot
        compile runs uncompiled inside the compiled integrator (``reason`` says why).
    n_state
        Number of activation states.
    reason
        Why a requested compiled sub-model runs uncompiled, else ``None``.
    laws
        ``{slot: the plugin's (or core's) Python function}`` for messages.
    """

    name: str
    table: object
    layout: np.ndarray
    integrate: Callable
    compiled: bool
    n_state: int
    digest: str
    laws: dict
    submodels: tuple
    reason: Optional[str] = None
    raised: Optional[str] = None  # the first exception a law raised, diagnosed uncompiled
    entry: Optional[types.ModuleType] = None  # the template (compiled, or its Python module)

    @property
    def python(self) -> bool:
        """Whether it runs entirely uncompiled (the integrator and template too), so that a
        law's exception reaches the caller directly."""
        return self.entry is not template
    def simulate(self, p, l_mtc, t_on, t_off, t_end, times, rtol, atol_l, atol_x, max_steps,
                 out, info, dirs=None, dF=None) -> int:
        """Integrate one ICE (see :func:`musclebench.kernel.integrator.simulate`); ``p`` is the
        parameter vector (:attr:`musclebench.model.combination.ModelParameters.vector`). With
        ``dirs`` (int64: parameter-vector indices, -1 for t_on, -2 for t_off) also the
        derivatives of F_MTC along them into ``dF`` (len(dirs) × samples)."""
        if dirs is None:
            dirs, dF = _NO_DIRS, _NO_DF
        return self.integrate(self.table, self.layout, self.n_state + 1, p, l_mtc, t_on, t_off,
                              t_end, times, rtol, atol_l, atol_x, max_steps, out, info, dirs, dF,
                              self._scratch())

    # -- the template's entry points at one state (tests, diagnostics) ----------------------
    def _scratch(self) -> np.ndarray:
        return np.empty(max(16, 4 * (self.n_state + 1) + 4))

    def initial(self, l_mtc: float, p: np.ndarray, y: np.ndarray, res: np.ndarray) -> int:
        """The state at rest into ``y`` (see :func:`musclebench.kernel.template.initial`)."""
        return int(self.entry.initial_at(self.table, self.layout, float(l_mtc), p, y, res,
                                         self._scratch()))

    def rhs(self, y, sigma, l_mtc, p, guess, dy, res) -> int:
        """dy/dt at state y into ``dy`` (see :func:`musclebench.kernel.template.rhs`)."""
        return int(self.entry.rhs_at(self.table, self.layout, y, float(sigma), float(l_mtc), p,
                                     float(guess), dy, res, self._scratch()))

    def outputs(self, y, l_mtc, p, guess, col, res) -> int:
        """Every output at state y into ``col`` (see
        :func:`musclebench.kernel.template.outputs`)."""
        return int(self.entry.outputs_at(self.table, self.layout, y, float(l_mtc), p,
                                         float(guess), col, res, self._scratch()))

    def activity(self, y, p) -> float:
        """The activity q at state y."""
        return float(self.entry.activity_at(self.table, self.layout, y, p, self._scratch()))


_NO_DIRS = np.zeros(0, dtype=np.int64)
_NO_DF = np.zeros((0, 0))


def _layout(comb, parts: dict) -> np.ndarray:
    models = comb.parameter_models()
    sizes = [len(models[g].model_fields) for g in ("ce",) + ROLES]
    off = np.cumsum([0] + sizes)
    lay = np.zeros(abi.N_LAYOUT, dtype=np.int64)
    lay[abi.L_NSTATE] = len(comb.activation.state_names)
    lay[abi.L_OFF_A], lay[abi.L_OFF_E], lay[abi.L_OFF_S] = off[1], off[2], off[3]
    lay[abi.L_NPAR] = off[4]
    lay[abi.L_HAS_HYP] = "ecc_hyperbola" in parts["eccentric"].declared
    lay[abi.L_HAS_DAMP] = "ser_damping" in parts["series"].declared
    lay[abi.L_LAW_TMP] = max(part.tmp_rows for part in parts.values())
    return lay


def kernel_digest(comb) -> str:
    """The hash identifying ``comb``'s kernel: its sub-models' digests (their laws' sources,
    helpers and constants, and distribution versions) and the template's and integrator's
    source (nothing is compiled)."""
    h = hashlib.sha256()
    for mod in (template, integrator, abi, jit, status):
        with open(mod.__file__, "rb") as fh:
            h.update(fh.read())
    for role in ROLES:
        h.update(f"{role}:{submodel_digest(comb.submodel(role))}".encode())
    h.update(f"core:{submodel_digest(CORE)}".encode())
    return h.hexdigest()[:24]


_lock = threading.Lock()
_kernels: dict[tuple, CombinationKernel] = {}
_warned: set[str] = set()


def kernel_for(comb, compiled: bool = True) -> CombinationKernel:
    """The kernel of ``comb`` (built once per process; compiled sub-models cached on disk).

    Parameters
    ----------
    comb
        A :class:`musclebench.model.combination.Combination`.
    compiled
        False for the uncompiled path (same source, plain Python).
    """
    key = (tuple(type(comb.submodel(r)) for r in ROLES),
           tuple(comb.submodel(r).name for r in ROLES), compiled)
    with _lock:
        k = _kernels.get(key)
        if k is None:
            k = _build(comb, compiled)
            _kernels[key] = k
        return k


def _announce(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _build(comb, compiled: bool) -> CombinationKernel:
    parts: dict[str, CompiledSubModel] = {}
    reasons = []
    for role in ROLES:
        require_valid(comb.submodel(role))  # what registration checks, for hand-built ones
    for role in ROLES + ("core",):
        sub = comb.submodel(role) if role != "core" else CORE
        if not compiled:
            parts[role] = wrappers_for(sub, False)
            continue
        try:
            parts[role] = wrappers_for(sub, True, cache.writable_dir("kernels"), _announce)
        except Exception as exc:  # noqa: BLE001 - any compiler failure falls back, with a warning
            reason = _diagnose(sub, exc)
            if reason not in _warned:
                _warned.add(reason)
                warnings.warn(reason, KernelCompileWarning, stacklevel=3)
            parts[role] = _callback_wrappers(sub)
            reasons.append(reason)
    laws = {}
    for role in ROLES:
        laws.update(parts[role].laws)
    layout = _layout(comb, parts)
    n_state = len(comb.activation.state_names)
    if compiled:
        table = np.zeros(abi.N_SLOTS, dtype=np.int64)
        for role in ROLES + ("core",):
            for slot, addr in parts[role].addresses.items():
                table[abi.SLOTS[slot]] = addr
        integrate, entry = _compiled_integrator(), template
    else:
        table = [None] * abi.N_SLOTS
        for role in ROLES + ("core",):
            for slot, fn in parts[role].functions.items():
                table[abi.SLOTS[slot]] = fn
        mod_t, mod_i = _python_modules()
        integrate, entry = mod_i.simulate, mod_t
    return CombinationKernel(comb.name, table, layout, integrate, compiled and not reasons, n_state,
                             kernel_digest(comb), laws, tuple(parts[r] for r in ROLES + ("core",)),
                             reason="; ".join(reasons) or None, entry=entry)


def _compiled_integrator():
    """The integrator compiled (cached on disk) for the argument types of
    :meth:`CombinationKernel.simulate`; a cache that cannot be loaded is removed and the
    integrator compiled again, once."""
    if not integrator.simulate.signatures:
        try:
            integrator.simulate.compile(integrator.SIGNATURE)
        except Exception:  # noqa: BLE001 - a damaged cache: compile again, once
            if not (cache.clear(cache.module_dir(integrator.__file__))
                    | cache.clear(cache.module_dir(template.__file__))):
                raise
            integrator.simulate.compile(integrator.SIGNATURE)
    return integrator.simulate


_python: Optional[tuple] = None
#: The integrator's import of the template, replaced by the uncompiled template's functions.
_TEMPLATE_IMPORT = """from .template import (
    activity, initial, outputs, rhs, sensitivity_force, sensitivity_initial, sensitivity_rhs,
    tangent_seeds, workspace_rows,
)
"""
_TEMPLATE_NAMES = ("activity", "initial", "outputs", "rhs", "sensitivity_force",
                   "sensitivity_initial", "sensitivity_rhs", "tangent_seeds", "workspace_rows")


def _exec_python(module: types.ModuleType, name: str, replacements: dict,
                 names: dict) -> types.ModuleType:
    with open(module.__file__, encoding="utf-8") as fh:
        src = fh.read()
    for old, new in replacements.items():
        if old not in src:
            raise RuntimeError(f"{module.__name__} must contain the line {old!r}")
        src = src.replace(old, new)
    mod = types.ModuleType(name)
    mod.__dict__.update(names)
    mod.__dict__["__package__"] = "musclebench.kernel"
    exec(compile(src, module.__file__, "exec"), mod.__dict__)
    return mod


def _python_modules() -> tuple:
    """The template and the integrator executed as plain Python (their own source, with the
    compiled names of :mod:`musclebench.kernel.jit` replaced by stand-ins)."""
    global _python
    if _python is None:
        names = dict(jit.PYTHON_NAMES, address_caller=lambda sig: jit.python_call)
        mod_t = _exec_python(template, "musclebench_kernel_template_py", {
            "from .jit import address_caller, array_ptr, njit, offset  # compiled (compose._python_modules)\n": ""},
            names)
        mod_i = _exec_python(integrator, "musclebench_kernel_integrator_py", {
            "from .jit import array_ptr, njit, offset\n": "",
            _TEMPLATE_IMPORT: ""},
            dict(jit.PYTHON_NAMES, **{k: getattr(mod_t, k) for k in _TEMPLATE_NAMES}))
        _python = (mod_t, mod_i)
    return _python


# -- the role contract of one sub-model, uncompiled (registration, messages) -------------------
def role_contract_check(submodel) -> Callable:
    """``check(ce, own) -> (status, value, a, b, c)``: the template's role contract of
    ``submodel`` (``<role>_contract``, the check every ICE starts with) run uncompiled, for the
    core parameters ``ce`` and the sub-model's own ``own`` (records or parameter models)."""
    role = submodel.role
    py = wrappers_for(submodel, False)
    mod_t, _ = _python_modules()
    table = [None] * abi.N_SLOTS
    for slot, fn in py.functions.items():
        table[abi.SLOTS[slot]] = fn
    fields = list(submodel.Parameters.model_fields)
    n_ce = len(abi.CE_FIELDS)
    lay = np.zeros(abi.N_LAYOUT, dtype=np.int64)
    lay[abi.L_NSTATE] = len(submodel.state_names) if role == "activation" else 1
    lay[abi.L_OFF_A] = lay[abi.L_OFF_E] = lay[abi.L_OFF_S] = n_ce + len(fields)
    lay[{"activation": abi.L_OFF_A, "eccentric": abi.L_OFF_E, "series": abi.L_OFF_S}[role]] = n_ce
    lay[abi.L_NPAR] = n_ce + len(fields)
    lay[abi.L_HAS_HYP] = "ecc_hyperbola" in py.declared
    lay[abi.L_HAS_DAMP] = "ser_damping" in py.declared
    check = getattr(mod_t, f"{role}_contract")

    def run(ce, own):
        ce_vals = [float(getattr(ce, f)) for f in abi.CE_FIELDS]
        p = np.array(ce_vals + [float(getattr(own, f)) for f in fields] + [0.0])
        scr = np.zeros(16 + 4 * int(lay[abi.L_NSTATE]))
        return check(table, lay, mod_t.CE(*ce_vals), mod_t.pointers(lay, p, scr))

    return run


# -- a sub-model numba cannot compile: its Python wrappers as C callbacks ---------------------
_CT = {"float64": ctypes.c_double, "int64": ctypes.c_int64, "float64*": ctypes.c_void_p,
       "int64*": ctypes.c_void_p}


def _callback_wrappers(sub) -> CompiledSubModel:
    """The sub-model's uncompiled wrappers, each made a C callback (ctypes) that the compiled
    template calls like a compiled law; pointers are viewed as arrays."""
    py = wrappers_for(sub, False)
    callbacks, addresses = {}, {}
    sigs = {**{s: spec[2] for s, spec in abi.LAW_ABI.items()}, **abi.TANGENT_ABI}
    for slot, fn in py.functions.items():
        sig = sigs[slot]
        argtypes = [_CT[str(a)] for a in sig.args]
        proto = ctypes.CFUNCTYPE(ctypes.c_int64, *argtypes)
        ptr = [(ctypes.c_int64 if str(a) == "int64*" else ctypes.c_double)
               if str(a).endswith("*") else None for a in sig.args]

        def musclebench_law_callback(*args, fn=fn, ptr=ptr):
            # an exception here goes to sys.unraisablehook, which kernel.guard recognises
            # by this function's name, and the callback returns 0 (LAW_RAISED)
            return int(fn(*(_PointerView(a, t) if t else a for a, t in zip(args, ptr))))

        cb = proto(musclebench_law_callback)
        callbacks[slot] = cb
        addresses[slot] = ctypes.cast(cb, ctypes.c_void_p).value
    out = CompiledSubModel(sub.role, sub.name, py.digest, callbacks, addresses, py.laws,
                           py.declared, False, py.n_state, tmp_rows=py.tmp_rows,
                           tangent_fallbacks=py.tangent_fallbacks)
    return out


class _PointerView:
    """A pointer from compiled code, indexable like the array the Python wrappers expect."""

    __slots__ = ("_p",)

    def __init__(self, address, ctype=ctypes.c_double):
        self._p = ctypes.cast(address, ctypes.POINTER(ctype))

    def __getitem__(self, i):
        return self._p[i]

    def __setitem__(self, i, value):
        self._p[i] = value


def _law_types(sub):
    """numba argument types of every law of ``sub``, for pinpointing one that does not
    compile."""
    from collections import namedtuple

    import numba
    from numba import types as nt

    fields = list(sub.Parameters.model_fields) or ["unused_"]
    p = numba.typeof(namedtuple("P", fields)(*[0.0] * len(fields)))
    ce = numba.typeof(namedtuple("CE", abi.CE_FIELDS)(*[0.0] * len(abi.CE_FIELDS)))
    f8 = nt.float64
    n = len(getattr(sub, "state_names", ())) or 1
    x = nt.UniTuple(f8, n)
    return {
        "act_initial_state": (p,), "act_derivative": (x, f8, f8, ce, p),
        "act_activity": (x, f8, ce, p),
        "ecc_force": (f8, f8, f8, f8, f8, ce, p), "ecc_hyperbola": (f8, f8, f8, f8, ce, p),
        "see_force": (f8, p), "see_slack_length": (p,), "ser_damping": (ce, p),
        "ser_sde_force": (f8, f8, ce, p),
    }


def _first_lines(exc: BaseException, n: int = 6) -> str:
    text = str(exc).strip().splitlines()
    keep = [ln for ln in text if ln.strip() and not ln.startswith(("During:", "File "))][:n]
    return " ".join(s.strip() for s in keep) or type(exc).__name__


def _diagnose(sub, exc) -> str:
    import numba

    from .laws import jittable

    py = wrappers_for(sub, False)
    try:
        types_ = _law_types(sub)
    except Exception:  # noqa: BLE001
        types_ = {}
    for slot in slots_of(sub.role):
        f = py.laws[slot]
        if slot not in py.declared:
            continue
        try:
            jittable(f, numba.njit, {}).compile(types_[slot])
        except Exception as law_exc:  # noqa: BLE001
            return (f"{sub.role} sub-model {sub.name!r}: law {f.__module__}.{f.__qualname__} "
                    f"cannot be compiled by numba ({_first_lines(law_exc)}); it runs on the "
                    "uncompiled path (same laws, much slower)")
    return (f"{sub.role} sub-model {sub.name!r}: its laws cannot be compiled by numba "
            f"({_first_lines(exc)}); it runs on the uncompiled path (same laws, much slower)")


__all__ = ["CombinationKernel", "KernelCompileWarning", "TangentWarning", "cache_dir",
           "kernel_for", "kernel_digest", "STUBS"]
