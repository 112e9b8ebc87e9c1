"""The kernel compiler: each sub-model's laws compiled once, one ICE kernel for all combinations.

- :mod:`~musclebench.kernel.laws` finds a sub-model's laws and fingerprints their source;
- :mod:`~musclebench.kernel.submodel` compiles and caches one sub-model's laws as C callbacks,
  with their tangents (:mod:`~musclebench.kernel.autodiff`);
- :mod:`~musclebench.kernel.abi` is the interface between them and the template (signatures,
  address-table slots, layout);
- :mod:`~musclebench.kernel.template` (CE velocity from the force equilibrium, static
  equilibrium, outputs, the core laws, the role contracts and the tangents of all of them) and
  :mod:`~musclebench.kernel.integrator` (explicit and stiff integration, dense output, forward
  sensitivities) are compiled once for every combination and name no sub-model;
- :mod:`~musclebench.kernel.compose` puts a combination together (its address table);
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
