"""The numba pieces the integrator, the ICE template and the sub-model wrappers share.

``array_ptr`` gives the data pointer of a float array and ``carray`` views a pointer as an
array again. A sub-model's laws are compiled into C callbacks (``numba.cfunc``) whose arguments
are plain floats and pointers; the template calls them through their addresses with
:func:`address_caller` (an LLVM indirect call: no Python object is converted per call, which a
first-class function argument costs — about 15 µs per function per call from Python).

Every name the template and the integrator import from here has an uncompiled stand-in in
:data:`PYTHON_NAMES`, so the same source also runs as plain Python (``backend="python"``): a
"pointer" is then the array itself and an "address" the Python function.
"""
from __future__ import annotations

from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

__all__ = ["array_ptr", "carray", "njit", "address_caller", "offset", "PYTHON_NAMES"]


@intrinsic
def array_ptr(typingctx, arr):
    """The data pointer of a contiguous array (valid while the array is alive)."""
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return ary.data

    return sig, codegen


@intrinsic
def offset(typingctx, ptr, k):
    """``ptr + k`` for a data pointer (``&ptr[k]``)."""
    sig = ptr(ptr, types.intp)

    def codegen(context, builder, signature, args):
        idx = context.cast(builder, args[1], signature.args[1], types.intp)
        return builder.gep(args[0], [idx])

    return sig, codegen


def address_caller(sig: types.Signature):
    """An intrinsic ``call(address, *args)`` that calls the C function at ``address`` (an int64,
    e.g. ``cfunc.address``) with signature ``sig``; usable in nopython code only."""
    n = len(sig.args)
    params = ", ".join(f"a{i}" for i in range(n))
    src = (f"def call(typingctx, address, {params}):\n"
           f"    return _typed(address, ({params},))\n")

    def _typed(address, args):
        outsig = sig.return_type(types.int64, *sig.args)

        def codegen(context, builder, signature, llargs):
            ret = context.get_value_type(sig.return_type)
            fnty = ir.FunctionType(ret, [context.get_value_type(a) for a in sig.args])
            fn = builder.inttoptr(llargs[0], fnty.as_pointer())
            return builder.call(fn, llargs[1:])

        return outsig, codegen

    ns: dict = {"_typed": _typed}
    exec(src, ns)  # a fixed arity: numba's intrinsics take no *args
    return intrinsic(ns["call"])


def python_array_ptr(arr):
    """Uncompiled stand-in of :func:`array_ptr`: the array itself."""
    return arr


def python_carray(ptr, shape):
    """Uncompiled stand-in of :func:`numba.carray`: the array itself."""
    return ptr


def python_offset(ptr, k):
    """Uncompiled stand-in of :func:`offset`: the view ``ptr[k:]`` of the array ``ptr``."""
    return ptr[k:]


def python_call(function, *args):
    """Uncompiled stand-in of an :func:`address_caller`: ``function`` is the Python law
    wrapper itself."""
    return function(*args)


def _identity_jit(*args, **kwargs):
    if args and callable(args[0]):
        return args[0]
    return lambda f: f


#: The uncompiled stand-ins, by the names compiled code uses.
PYTHON_NAMES = {"njit": _identity_jit, "array_ptr": python_array_ptr,
                "carray": python_carray, "offset": python_offset}


# -- where numba caches the machine code of musclebench's own compiled modules -----------------
def cache_dir():
    """Where compiled output is kept: ``$MUSCLEBENCH_CACHE_DIR`` if set, else
    ``$XDG_CACHE_HOME/musclebench`` (default ``~/.cache/musclebench``)."""
    import os
    from pathlib import Path

    env = os.environ.get("MUSCLEBENCH_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "musclebench"


def _kernel_sources_digest() -> str:
    """A hash of every source file the template and the integrator are compiled from (this
    package and the core laws) and of the numba version: numba's own cache checks only the
    file of each function, so a change in an imported module (a status code, a core law)
    would otherwise reuse stale machine code."""
    import hashlib
    import os

    import numba

    here = os.path.dirname(os.path.abspath(__file__))
    files = sorted(os.path.join(here, f) for f in os.listdir(here) if f.endswith(".py"))
    files.append(os.path.join(os.path.dirname(here), "model", "elements.py"))
    h = hashlib.sha256(numba.__version__.encode())
    for path in files:
        with open(path, "rb") as fh:
            h.update(os.path.basename(path).encode() + b"\0" + fh.read())
    return h.hexdigest()[:24]


def _install_cache_locator() -> None:
    import os

    from numba.core import caching

    here = os.path.dirname(os.path.abspath(__file__))
    digest = _kernel_sources_digest()

    class KernelCacheLocator(caching._CacheLocator):
        """Numba's cache for the functions of ``musclebench/kernel/*.py``: in the
        musclebench cache directory (never in the installed package, which may be read-only),
        in a subdirectory named by :func:`_kernel_sources_digest`, with that digest as the
        source stamp."""

        def __init__(self, py_func, py_file):
            self._lineno = py_func.__code__.co_firstlineno
            self._path = os.path.join(str(cache_dir()), "numba", f"kernel-{digest}")

        def get_cache_path(self):
            return self._path

        def get_source_stamp(self):
            return digest

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            if os.path.dirname(os.path.abspath(py_file)) != here:
                return None
            self = cls(py_func, py_file)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    if not any(getattr(c, "__name__", "") == "KernelCacheLocator"
               for c in caching.CacheImpl._locator_classes):
        caching.CacheImpl._locator_classes.insert(0, KernelCacheLocator)


_install_cache_locator()
