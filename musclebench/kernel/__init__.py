"""The kernel compiler: one compiled ICE kernel per combination, composed from its laws.

- :mod:`~musclebench.kernel.laws` finds a sub-model's laws and fingerprints their source;
- :mod:`~musclebench.kernel.compose` generates, compiles and caches the combination kernel;
- :mod:`~musclebench.kernel.equilibrium` and :mod:`~musclebench.kernel.integrator` are the
  template source every kernel is made of (CE velocity from the force equilibrium; explicit and
  stiff integration, dense output, output assembly); they name no sub-model;
- :mod:`~musclebench.kernel.status` holds the status codes;
- :mod:`~musclebench.kernel.guard` recovers a law's exception from compiled code and stops it on
  Ctrl-C; :mod:`~musclebench.kernel.cache` says where compiled code is kept.

The names below are imported on first use, so that the command line can use the light modules
(``guard``, ``status``) without loading numba.
"""
from __future__ import annotations

__all__ = ["CombinationKernel", "KernelCompileWarning", "cache_dir", "kernel_for"]


def __getattr__(name: str):
    if name in __all__:
        from . import compose

        return getattr(compose, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
