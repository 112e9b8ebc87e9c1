"""The kernel compiler: one compiled ICE kernel per combination, composed from its laws.

- :mod:`~musclebench.kernel.laws` finds a sub-model's laws and fingerprints their source;
- :mod:`~musclebench.kernel.compose` generates, compiles and caches the combination kernel;
- :mod:`~musclebench.kernel.equilibrium` and :mod:`~musclebench.kernel.integrator` are the
  template source every kernel is made of (CE velocity from the force equilibrium; explicit and
  stiff integration, dense output, output assembly); they name no sub-model;
- :mod:`~musclebench.kernel.status` holds the status codes.
"""
from .compose import CombinationKernel, KernelCompileWarning, cache_dir, kernel_for

__all__ = ["CombinationKernel", "KernelCompileWarning", "cache_dir", "kernel_for"]
