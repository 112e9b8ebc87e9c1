"""musclebench: which Hill-type sub-models explain isometric contraction experiments best.

Public API
----------
- plugins: :func:`get_registry`, :func:`combinations`, :func:`combination`
- writing plugins: :data:`hookimpl`, :func:`param`, :class:`ParameterSet`,
  :class:`ActivationModel`, :class:`EccentricBranch`, :class:`SeriesElement`
- simulation: :class:`Protocol`, :func:`simulate_ice`
- data and comparison: :func:`load_dataset`, :class:`Dataset`, :func:`compare`,
  :class:`Ranking`, :class:`FitProblem` (one combination's fit: free parameters, residuals)
- identifiability: :func:`profile` (profile likelihoods), :func:`recover` (model recovery)

The subpackages and modules (``musclebench.data``, ``musclebench.fit``, ...) are attributes
too, imported on first use.
"""
from __future__ import annotations

__version__ = "0.1.0"

from .errors import (  # noqa: E402
    DatasetError, FitError, IllPosedStateError, LawRaisedError, MusclebenchError, ParameterError,
    PluginError, ProtocolError, SimulationError,
)
from .hookspecs import hookimpl  # noqa: E402
from .model.roles import ActivationModel, EccentricBranch, SeriesElement  # noqa: E402
from .parameters import ParameterSet, param  # noqa: E402

__all__ = [
    "__version__", "hookimpl", "param", "ParameterSet", "ActivationModel", "EccentricBranch",
    "SeriesElement", "MusclebenchError", "ParameterError", "ProtocolError", "PluginError",
    "DatasetError", "SimulationError", "IllPosedStateError", "LawRaisedError",
    "FitError",
    "get_registry", "build_registry", "combinations", "combination", "Combination",
    "ModelParameters", "Protocol", "simulate_ice", "ICEResult", "load_dataset", "Dataset",
    "Trial", "compare", "Ranking", "FitProblem", "profile", "recover",
]

#: Subpackages, reachable as attributes (``mb.data``) and imported on first use.
SUBPACKAGES = ("analyses", "cli", "data", "fit", "kernel", "model", "report")


def __getattr__(name: str):
    # Lazy imports keep ``import musclebench`` light for plugin modules.
    if name in ("get_registry", "build_registry", "combinations", "combination"):
        from . import registry
        return getattr(registry, name)
    if name in ("Combination", "ModelParameters"):
        from .model import combination as _c
        return getattr(_c, name)
    if name in ("Protocol", "simulate_ice", "ICEResult"):
        from . import simulate
        return getattr(simulate, name)
    if name in ("load_dataset", "Dataset", "Trial"):
        from .data import dataset as _d
        return getattr(_d, name)
    if name in ("compare", "Ranking"):
        import importlib

        return getattr(importlib.import_module(f"{__name__}.comparison"), name)
    if name == "FitProblem":
        from .fit.problem import FitProblem
        return FitProblem
    if name == "profile":
        from .profile_likelihood import profile
        return profile
    if name == "recover":
        from .recovery import recover
        return recover
    if not name.startswith("_"):
        import importlib
        import importlib.util

        if name in SUBPACKAGES or importlib.util.find_spec(f"{__name__}.{name}") is not None:
            return importlib.import_module(f"{__name__}.{name}")  # mb.data, mb.comparison, ...
    raise AttributeError(f"module 'musclebench' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(SUBPACKAGES))
