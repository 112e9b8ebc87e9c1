"""Atomic file output and result provenance.

Everything musclebench writes goes through :func:`atomic_write`: the content is written to a
temporary file in the same directory and renamed into place, so an interrupted run never leaves
a half-written file.
"""
from __future__ import annotations

import hashlib
import json
import os
import platform
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Union

PathLike = Union[str, os.PathLike]


@contextmanager
def atomic_open(path: PathLike, mode: str = "w", **kwargs: Any) -> Iterator[Any]:
    """Open a temporary sibling of ``path`` for writing; rename it to ``path`` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write(path: PathLike, data: Union[str, bytes]) -> None:
    """Write text or bytes to ``path`` atomically."""
    if isinstance(data, bytes):
        with atomic_open(path, "wb") as fh:
            fh.write(data)
    else:
        with atomic_open(path, "w", encoding="utf-8", newline="") as fh:
            fh.write(data)


def strict_json(obj: Any) -> Any:
    """A copy of ``obj`` that is valid RFC 8259 JSON: NaN and ±inf become ``null``."""
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {k: strict_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict_json(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def dumps(obj: Any) -> str:
    """Strict JSON text (no NaN/Infinity) of ``obj``."""
    return json.dumps(strict_json(obj), indent=2, sort_keys=False, default=_json_default,
                      allow_nan=False) + "\n"


def write_json(path: PathLike, obj: Any) -> None:
    """Write ``obj`` as strict JSON, atomically."""
    atomic_write(path, dumps(obj))


def _json_default(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"cannot serialise {type(o).__name__}")


def sha256_file(path: PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def provenance(settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """Versions of musclebench, its plugins and key dependencies, plus the given settings."""
    import importlib.metadata as md

    from .. import __version__
    from ..registry import get_registry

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
