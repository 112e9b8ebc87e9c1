"""The kernel compiler: each sub-model's laws compiled once, one ICE kernel for all combinations.

- :mod:`~musclebench.kernel.laws` finds a sub-model's laws and fingerprints their source;
- :mod:`~musclebench.kernel.submodel` compiles and caches one sub-model's laws as C callbacks;
- :mod:`~musclebench.kernel.abi` is the interface between them and the template (signatures,
  address-table slots, layout);
- :mod:`~musclebench.kernel.template` (CE velocity from the force equilibrium, static
  equilibrium, outputs, the core laws) and :mod:`~musclebench.kernel.integrator` (explicit and
  stiff integration, dense output) are compiled once for every combination and name no
  sub-model;
- :mod:`~musclebench.kernel.compose` puts a combination together (its address table);
- :mod:`~musclebench.kernel.status` holds the status codes.
"""
from .compose import CombinationKernel, KernelCompileWarning, cache_dir, kernel_for

__all__ = ["CombinationKernel", "KernelCompileWarning", "cache_dir", "kernel_for"]
