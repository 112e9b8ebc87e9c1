"""The numba pieces the integrator and the composed kernels share.

``array_ptr`` gives the data pointer of a float array and ``carray`` views a pointer as an
array again: the interface functions of a combination take raw pointers, so a call through
a first-class function type passes plain values and does no reference counting (passing
arrays costs several atomic operations per call, which doubled the time per ICE).

Importing it registers musclebench's cache locator with numba
(:func:`musclebench.kernel.cache.install_locator`) before any ``cache=True`` function of the
package is defined, so that numba's cache of them goes to the cache directory.
"""
from numba import carray, njit, types
from numba.extending import intrinsic

from .cache import install_locator

install_locator()

__all__ = ["array_ptr", "carray", "njit"]


@intrinsic
def array_ptr(typingctx, arr):
    """The data pointer of a contiguous array (valid while the array is alive)."""
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return ary.data

    return sig, codegen


def python_array_ptr(arr):
    """Uncompiled stand-in of :func:`array_ptr`: the array itself."""
    return arr


def python_carray(ptr, shape):
    """Uncompiled stand-in of :func:`numba.carray`: the array itself."""
    return ptr
