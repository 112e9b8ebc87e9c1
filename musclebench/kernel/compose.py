"""Composing one compiled ICE kernel per combination from the laws of its sub-models.

The kernel of a combination is a generated Python module: a short glue section (the parameter
tuples of the four groups, the state layout, which closed forms the plugins declared) followed
by the template source of :mod:`~musclebench.kernel.status`,
:mod:`~musclebench.kernel.equilibrium` and :mod:`~musclebench.kernel.interface`. The laws of
the three sub-models and of the core are bound into its namespace under fixed names, and every
function is compiled with numba in nopython mode — built-in and third-party laws alike. Its
four interface functions enter the integrator (:mod:`~musclebench.kernel.integrator`,
compiled once for all combinations) as first-class functions. The same source also runs
uncompiled (``compiled=False``): the identical code, integrator included, with the laws called
on plain Python floats (so that they compute as compiled: ``x / 0.0`` raises ZeroDivisionError
rather than warning and returning inf as numpy's floats do) — a debugging aid and a
cross-check, not a second implementation.

Caching (:mod:`musclebench.kernel.cache`): the module is written to
``<cache>/kernels/mbk_<hash>.py`` and numba caches its machine code in ``mbk_<hash>/`` beside
it. The hash covers the glue and template source, every law's fingerprint
(:func:`musclebench.kernel.laws.fingerprint`: its source, helpers and the values it reads), the
plugins' distribution versions and the musclebench, numba and Python versions, so editing a law
or a table it reads yields a new kernel and stale code is never reused (a law reading a value
that cannot be fingerprinted is compiled anew in every process, without a disk cache). Spawned
processes and Dask workers on the same machine share the cache directory, and a cluster shares
it by pointing ``$MUSCLEBENCH_CACHE_DIR`` at a shared directory (otherwise each worker compiles
once). A cache that cannot be loaded (a truncated or overwritten file) is removed and the kernel
compiled again. A law that numba cannot compile makes the combination run uncompiled, with one
warning naming the sub-model, the function and the compiler's reason.
"""
from __future__ import annotations

import atexit
import hashlib
import importlib.metadata as md
import os
import shutil
import sys
import tempfile
import threading
import types
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

from ..model import elements
from ..model.roles import ROLES
from . import cache, equilibrium, integrator, interface, jit, status
from .cache import cache_dir  # noqa: F401 - re-exported (musclebench.kernel.cache_dir)
from .contract import require_valid
from .laws import fingerprint, jittable, laws_of

#: Template modules, in the order their source is copied into a kernel.
TEMPLATES = (status, equilibrium, interface)
#: Kernel functions compiled as calls; every other one (the laws, the glue, the small helpers
#: of the equilibrium) is inlined by numba into its caller, which takes about half the time per
#: ICE of compiling each as a call (docs/fitting.md, "Benchmarks", has the measured timings).
NOT_INLINED = ("root_on_side", "ce_velocity", "initial_length")
#: The interface functions of a kernel and their signatures (compiled eagerly, cached on disk).
ENTRY_POINTS = {"rhs": integrator.RHS_SIG, "outputs": integrator.OUTPUTS_SIG,
                "initial": integrator.INITIAL_SIG, "activity": integrator.ACTIVITY_SIG}


class KernelCompileWarning(UserWarning):
    """A law could not be compiled; its combination runs on the uncompiled path."""


def _stub_force(v, q, fisom, a_rel, b_rel, ce, p):
    return 0.0


def _stub_hyperbola(q, fisom, a_rel, b_rel, ce, p):
    return 0.0, 0.0


def _stub_damping(ce, p):
    return 0.0, 1.0


def _stub_sde_force(dv, f_ce_pee, ce, p):
    return 0.0


#: kernel name → (role, law name, stub used when the optional law is not declared)
_BINDINGS = {
    "act_initial_state": ("activation", "initial_state", None),
    "act_derivative": ("activation", "derivative", None),
    "act_activity": ("activation", "activity", None),
    "ecc_force": ("eccentric", "force", _stub_force),
    "ecc_hyperbola": ("eccentric", "hyperbola", _stub_hyperbola),
    "see_force": ("series", "see_force", None),
    "see_slack_length": ("series", "slack_length", None),
    "ser_damping": ("series", "damping", _stub_damping),
    "ser_sde_force": ("series", "sde_force", _stub_sde_force),
}
_GROUP_TUPLES = {"ce": "CE", "activation": "ActivationP", "eccentric": "EccentricP",
                 "series": "SeriesP"}


@dataclass
class CombinationKernel:
    """The composed kernel of one combination.

    Attributes
    ----------
    functions
        Its interface functions ``rhs``, ``outputs``, ``initial``, ``activity``
        (:mod:`musclebench.kernel.interface`).
    integrate
        The integrator they are passed to.
    compiled
        True if numba compiled it; False for the uncompiled path.
    n_state
        Number of activation states.
    reason
        Why a requested compiled kernel fell back to the uncompiled path, else ``None``.
    path
        The generated module's file (compiled kernels).
    laws
        ``{kernel name: the plugin's (or core's) Python function}`` for messages.
    """

    name: str
    functions: tuple  # rhs, outputs, initial, activity
    integrate: Callable
    compiled: bool
    n_state: int
    digest: str
    laws: dict
    reason: Optional[str] = None
    path: Optional[Path] = None

    def simulate(self, p, l_mtc, t_on, t_off, t_end, times, rtol, atol_l, atol_x, max_steps,
                 out, info) -> int:
        """Integrate one ICE (see :func:`musclebench.kernel.integrator.simulate`); ``p`` is the
        parameter vector (:attr:`musclebench.model.combination.ModelParameters.vector`)."""
        return self.integrate(*self.functions, self.n_state + 1, p, l_mtc, t_on, t_off, t_end,
                              times, rtol, atol_l, atol_x, max_steps, out, info)


def _glue(comb, models: dict, n_state: int, has_hyperbola: bool, has_damping: bool) -> str:
    lines = [
        f"# musclebench ICE kernel of {comb.name}: generated by musclebench.kernel.compose",
        "# from the template modules below and the laws bound into its namespace. Do not edit.",
        "import math",
        "from collections import namedtuple",
        "",
    ]
    unpack = []
    offset = 0
    for group in ("ce",) + ROLES:
        fields = list(models[group].model_fields) or ["unused_"]
        name = _GROUP_TUPLES[group]
        lines.append(f"{name} = namedtuple({name!r}, {tuple(fields)!r})")
        if models[group].model_fields:
            args = ", ".join(f"float(p[{offset + i}])" for i in range(len(fields)))
            offset += len(fields)
        else:
            args = "0.0"
        unpack.append(f"{name}({args})")
    lines += [
        f"N_STATE = {n_state}",
        f"N_PARAMETERS = {offset}",
        f"HAS_HYPERBOLA = {has_hyperbola}",
        f"HAS_DAMPING = {has_damping}",
        "",
        "",
        "def unpack(p):",
        f"    return ({', '.join(unpack)})",
        "",
        "",
        "def get_state(y):",
        f"    return ({''.join(f'float(y[{i + 1}]), ' for i in range(n_state))})",
        "",
        "",
        "def put_state(x, y):",
    ]
    lines += [f"    y[{i + 1}] = x[{i}]" for i in range(n_state)]
    return "\n".join(lines) + "\n\n\n"


_dist_cache: dict[str, str] = {}


def _distribution_version(module: str) -> str:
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
                # distribution twice when run from there, which gave another kernel digest
                _dist_cache[pkg] = ",".join(sorted(set(versions)))
        except Exception:  # noqa: BLE001 - metadata is an extra safeguard, not essential
            _dist_cache["?"] = "?"
    return _dist_cache.get(top, "(no distribution)")


def _source_and_laws(comb):
    laws = {"f_isom": elements.f_isom, "f_pee": elements.f_pee,
            "hill_constants": elements.hill_constants}
    declared = {}
    for role in ROLES:
        require_valid(comb.submodel(role))  # what registration checks, for hand-built ones
        declared[role] = laws_of(comb.submodel(role))
    for kname, (role, law, stub) in _BINDINGS.items():
        f = declared[role][law]
        laws[kname] = f if f is not None else stub
    n_state = len(comb.activation.state_names)
    has_hyp = declared["eccentric"]["hyperbola"] is not None
    has_damp = declared["series"]["damping"] is not None
    models = comb.parameter_models()
    src = _glue(comb, models, n_state, has_hyp, has_damp)
    for mod in TEMPLATES:
        with open(mod.__file__, encoding="utf-8") as fh:
            src += f"# ---- {mod.__name__} ----\n" + fh.read() + "\n\n"
    h = hashlib.sha256(src.encode())
    for mod in (integrator, jit):  # the signatures and pointer helpers the interface relies on
        with open(mod.__file__, "rb") as fh:
            h.update(fh.read())
    from .. import __version__

    import numba

    h.update(f"musclebench {__version__} numba {numba.__version__} "
             f"python {sys.version_info[:3]}".encode())
    volatile: list[str] = []
    for kname in sorted(laws):
        f = laws[kname]
        h.update(f"{kname}:{fingerprint(f, volatile=volatile)}:"
                 f"{_distribution_version(f.__module__)}".encode())
    return src, laws, n_state, h.hexdigest()[:24], volatile


def _module(name: str, src: str, path: str, laws: dict, carray: Callable) -> types.ModuleType:
    mod = types.ModuleType(name)
    mod.__file__ = path
    mod.__dict__.update(laws)
    mod.__dict__["carray"] = carray
    sys.modules[name] = mod  # numba's cache re-imports the module of cached functions by name
    exec(compile(src, path, "exec"), mod.__dict__)
    return mod


def _own_functions(mod: types.ModuleType, path: str) -> list[str]:
    return [k for k, v in vars(mod).items()
            if isinstance(v, types.FunctionType) and v.__code__.co_filename == path]


def kernel_digest(comb) -> str:
    """The hash identifying ``comb``'s kernel: its laws' sources, their helpers and constants,
    the plugins' distribution versions and the core's source (nothing is compiled)."""
    return _source_and_laws(comb)[3]


_lock = threading.Lock()
_kernels: dict[tuple, CombinationKernel] = {}
_warned: set[str] = set()


def kernel_for(comb, compiled: bool = True) -> CombinationKernel:
    """The composed kernel of ``comb`` (built once per process; compiled ones cached on disk).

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


def _build(comb, compiled: bool) -> CombinationKernel:
    src, laws, n_state, digest, volatile = _source_and_laws(comb)
    if not compiled:
        return _python_kernel(comb, src, laws, n_state, digest)
    try:
        return _compiled_kernel(comb, src, laws, n_state, digest, volatile)
    except Exception as exc:  # noqa: BLE001 - any compiler failure falls back, with a warning
        reason = _diagnose(comb, laws, n_state, exc)
        if reason not in _warned:
            _warned.add(reason)
            warnings.warn(reason, KernelCompileWarning, stacklevel=3)
        k = _python_kernel(comb, src, laws, n_state, digest)
        k.reason = reason
        return k


def _identity_jit(*args, **kwargs):
    if args and callable(args[0]):
        return args[0]
    return lambda f: f


_python_integrator: Optional[types.ModuleType] = None


def _uncompiled_integrator() -> types.ModuleType:
    """The integrator's own source executed as plain Python (``njit`` a no-op)."""
    global _python_integrator
    if _python_integrator is None:
        with open(integrator.__file__, encoding="utf-8") as fh:
            src = fh.read()
        marker = "from .jit import array_ptr, njit\n"
        if marker not in src:
            raise RuntimeError("musclebench.kernel.integrator must import " + marker)
        mod = types.ModuleType("musclebench_kernel_integrator_py")
        mod.__dict__["njit"] = _identity_jit
        mod.__dict__["array_ptr"] = jit.python_array_ptr
        mod.__dict__["__package__"] = "musclebench.kernel"
        exec(compile(src.replace(marker, ""), integrator.__file__, "exec"), mod.__dict__)
        _python_integrator = mod
    return _python_integrator


def _compiled_integrator():
    """The integrator compiled once, for first-class combination functions (cached on disk; a
    cache that cannot be loaded is removed and the integrator compiled again)."""
    if not integrator.simulate.signatures:
        try:
            integrator.simulate.compile(integrator.signature())
        except Exception:  # noqa: BLE001 - a damaged cache: compile again, once
            if not cache.clear(cache.module_dir(integrator.__file__)):
                raise
            integrator.simulate.compile(integrator.signature())
        # calls then convert each combination's dispatchers to the function type instead of
        # specialising the integrator on them
        integrator.simulate.disable_compile()
    return integrator.simulate


def _interface(mod) -> tuple:
    return tuple(getattr(mod, name) for name in ENTRY_POINTS)


def _python_kernel(comb, src, laws, n_state, digest) -> CombinationKernel:
    name = f"musclebench_kernel_py_{digest}"
    mod = _module(name, src, f"<musclebench kernel {comb.name}>", laws, jit.python_carray)
    return CombinationKernel(comb.name, _interface(mod), _uncompiled_integrator().simulate,
                             False, n_state, digest, laws)


_scratch: Optional[Path] = None


def _scratch_dir() -> Path:
    """This process's directory for kernels that must not be cached (removed at exit)."""
    global _scratch
    if _scratch is None:
        _scratch = Path(tempfile.mkdtemp(prefix="musclebench-kernels-"))
        atexit.register(shutil.rmtree, _scratch, ignore_errors=True)
    return _scratch


def _compiled_kernel(comb, src, laws, n_state, digest, volatile=()) -> CombinationKernel:
    d = _scratch_dir() if volatile else cache.writable_dir("kernels")
    path = d / f"mbk_{digest}.py"
    if not path.exists():
        tmp = d / f".mbk_{digest}.{os.getpid()}.tmp"
        tmp.write_text(src, encoding="utf-8")
        os.replace(tmp, path)
    marker = d / f"mbk_{digest}.ok"
    if not marker.exists():
        why = "first use" if not volatile else (
            f"compiled in every process: {volatile[0]} cannot be fingerprinted")
        print(f"musclebench: compiling the ICE kernel of {comb.name} ({why}; cached in {d})",
              file=sys.stderr, flush=True)
    try:
        mod = _compile_module(src, laws, path, digest, cached=not volatile)
        integrate = _compiled_integrator()
    except Exception:  # noqa: BLE001 - a damaged cache: remove it and compile again, once
        if not cache.clear(cache.kernel_dir(path)):
            raise
        mod = _compile_module(src, laws, path, digest, cached=not volatile)
        integrate = _compiled_integrator()
    if not marker.exists():
        try:
            marker.write_text(comb.name + "\n")
        except OSError:
            pass
    return CombinationKernel(comb.name, _interface(mod), integrate, True, n_state, digest, laws,
                             path=path)


def _compile_module(src: str, laws: dict, path: Path, digest: str, cached: bool
                    ) -> types.ModuleType:
    import numba

    # The laws, the glue and the small equilibrium helpers are inlined by numba
    # (inline="always") into their callers; the functions of NOT_INLINED stay calls, because
    # inlining the whole call tree makes compilation far slower. Everything ends up in the
    # machine code of the interface functions below.
    memo: dict = {}
    inline = numba.njit(inline="always")
    jitted = {k: jittable(f, inline, memo) for k, f in laws.items()}
    mod = _module(f"musclebench_kernel_{digest}", src, str(path), jitted, numba.carray)
    for fname in _own_functions(mod, str(path)):
        if fname not in ENTRY_POINTS:
            jit_ = numba.njit if fname in NOT_INLINED else inline
            setattr(mod, fname, jit_(getattr(mod, fname)))
    # The interface functions become C callbacks: the integrator calls them through their
    # addresses (a dispatcher passed as a function type is resolved through Python on every
    # call, which makes an ICE about four times slower).
    for fname, sig in ENTRY_POINTS.items():
        setattr(mod, fname, numba.cfunc(sig, cache=cached)(getattr(mod, fname)))
    return mod


def _law_types(comb, n_state):
    """numba argument types of every law, for pinpointing one that does not compile."""
    from collections import namedtuple

    import numba
    from numba import types as nt

    models = comb.parameter_models()
    tup = {}
    for group in ("ce",) + ROLES:
        fields = list(models[group].model_fields) or ["unused_"]
        tup[group] = numba.typeof(namedtuple(_GROUP_TUPLES[group], fields)(*[0.0] * len(fields)))
    f8 = nt.float64
    x = nt.UniTuple(f8, n_state)
    ce, pa, pe, ps = tup["ce"], tup["activation"], tup["eccentric"], tup["series"]
    return {
        "f_isom": (f8, ce), "f_pee": (f8, ce), "hill_constants": (f8, f8, ce),
        "act_initial_state": (pa,), "act_derivative": (x, f8, f8, ce, pa),
        "act_activity": (x, f8, ce, pa),
        "ecc_force": (f8, f8, f8, f8, f8, ce, pe), "ecc_hyperbola": (f8, f8, f8, f8, ce, pe),
        "see_force": (f8, ps), "see_slack_length": (ps,), "ser_damping": (ce, ps),
        "ser_sde_force": (f8, f8, ce, ps),
    }


def _first_lines(exc: BaseException, n: int = 6) -> str:
    text = str(exc).strip().splitlines()
    keep = [ln for ln in text if ln.strip() and not ln.startswith(("During:", "File "))][:n]
    return " ".join(s.strip() for s in keep) or type(exc).__name__


def _diagnose(comb, laws, n_state, exc) -> str:
    import numba

    try:
        types_ = _law_types(comb, n_state)
    except Exception:  # noqa: BLE001
        types_ = {}
    for kname, sig in types_.items():
        f = laws[kname]
        role = _BINDINGS.get(kname, ("core", kname, None))[0]
        try:
            jittable(f, numba.njit, {}).compile(sig)
        except Exception as law_exc:  # noqa: BLE001
            owner = comb.submodel(role).name if role in ROLES else "core"
            return (f"{role} sub-model {owner!r}: law {f.__module__}.{f.__qualname__} cannot be "
                    f"compiled by numba ({_first_lines(law_exc)}); {comb.name} runs on the "
                    "uncompiled path (same laws, much slower)")
    return (f"{comb.name}: the combination kernel cannot be compiled by numba "
            f"({_first_lines(exc)}); it runs on the uncompiled path (same laws, much slower)")
