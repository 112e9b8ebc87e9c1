"""The numba pieces the integrator, the ICE template and the sub-model wrappers share.

``array_ptr`` gives the data pointer of a float array and ``carray`` views a pointer as an
array again. A sub-model's laws are compiled into C callbacks (``numba.cfunc``) whose arguments
are plain floats and pointers; the template calls them through their addresses with
:func:`address_caller` (an LLVM indirect call: no Python object is converted per call, which a
first-class function argument costs — about 15 µs per function per call from Python).

Every name the template and the integrator import from here has an uncompiled stand-in in
:data:`PYTHON_NAMES`, so the same source also runs as plain Python (``backend="python"``): a
"pointer" is then the array itself and an "address" the Python function.

Importing it registers musclebench's cache locator with numba
(:func:`musclebench.kernel.cache.install_locator`) before any ``cache=True`` function of the
package is defined, so that numba's cache of them goes to the cache directory.
"""
from __future__ import annotations

from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic

from .cache import install_locator

install_locator()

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
