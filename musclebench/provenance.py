"""What a result file records about how it was made: versions of musclebench, Python, the key
dependencies and every plugin package, with the settings of the run."""
from __future__ import annotations

import platform
from typing import Any

__all__ = ["provenance"]


def provenance(settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """Versions of musclebench, its plugins and key dependencies, plus the given settings."""
    import importlib.metadata as md

    from . import __version__
    from .registry import get_registry

    reg = get_registry()
    deps = {}
    for name in ("numpy", "scipy", "lmfit", "numba", "pydantic", "pluggy"):
        try:
            deps[name] = md.version(name)
        except md.PackageNotFoundError:
            deps[name] = None
    plugins = sorted({f"{p.package}=={p.version}" for p in reg.providers.values()})
    return {
        "musclebench": __version__,
        "python": platform.python_version(),
        "dependencies": deps,
        "plugin_packages": plugins,
        "settings": settings or {},
    }
