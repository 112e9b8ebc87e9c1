"""Where compiled code is kept: the generated kernels and numba's machine code, all of it in
the cache directory, never in the package.

``<cache>`` is ``$MUSCLEBENCH_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/musclebench`` (default
``~/.cache/musclebench``); if it cannot be written, a directory of the user's in the system's
temporary directory. It holds

- ``kernels/mbs_<hash>.py``: the generated wrappers of one sub-model's laws
  (:mod:`musclebench.kernel.submodel`), and ``kernels/mbs_<hash>/`` numba's cache of them;
- ``numba/<module>-<hash>/``: numba's cache of musclebench's own compiled modules (the
  template, the integrator, :mod:`musclebench.kernel.guard`), the hash covering every source
  file of the module's package directory and the core laws it compiles in
  (``model/elements.py``): a changed status code in ``status.py`` invalidates the integrator
  that copied it, not only a changed ``integrator.py``; installs of different versions can
  share one cache directory.

numba decides where cache files go with *locators*; musclebench registers one that claims only
these files (:func:`install_locator`) instead of setting ``NUMBA_CACHE_DIR``, which would move
every other package's numba cache too. So an editable install writes nothing into its checkout
and a read-only install works. A cache file that cannot be loaded (truncated, overwritten) makes
the compiler remove that unit's files and compile it again (:func:`clear`), once.
"""
from __future__ import annotations

import functools
import hashlib
import os
import re
import tempfile
from pathlib import Path
from typing import Optional

#: The musclebench package directory: numba caches of modules below it are redirected.
PACKAGE = Path(__file__).resolve().parents[1]
#: Cache files numba writes (index and data).
SUFFIXES = (".nbi", ".nbc")
_KERNEL_FILE = re.compile(r"mb[ks]_[0-9a-f]+\.py")


def cache_dir() -> Path:
    """Where generated kernels and numba's machine code are kept (see the module docstring)."""
    env = os.environ.get("MUSCLEBENCH_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "musclebench"


def writable_dir(name: str) -> Path:
    """``<cache>/name``, created; ``<tmp>/musclebench-<uid>/name`` if the cache directory cannot
    be written."""
    d = cache_dir() / name
    try:
        d.mkdir(parents=True, exist_ok=True)
        probe = d / f".probe-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return d
    except OSError:
        uid = os.getuid() if hasattr(os, "getuid") else "user"
        d = Path(tempfile.gettempdir()) / f"musclebench-{uid}" / name
        d.mkdir(parents=True, exist_ok=True)
        return d


#: Sources compiled into every module of the kernel package beside its own directory's.
_ALSO = (PACKAGE / "model" / "elements.py",)


@functools.lru_cache(maxsize=None)
def _package_stamp(directory: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(directory.glob("*.py")) + list(_ALSO):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def module_dir(py_file: str | os.PathLike) -> Path:
    """The directory of numba's cache of a musclebench module (see the module docstring)."""
    path = Path(py_file).resolve()
    return writable_dir("numba") / f"{path.stem}-{_package_stamp(path.parent)}"


def kernel_dir(kernel_file: str | os.PathLike) -> Path:
    """The directory of numba's cache of a generated kernel module ``.../mbk_<hash>.py``."""
    return Path(kernel_file).with_suffix("")


def _claim(py_file: str) -> Optional[Path]:
    """Where numba should cache the functions of ``py_file``, if musclebench owns it."""
    try:
        path = Path(py_file).resolve()
    except (OSError, RuntimeError):
        return None
    if _KERNEL_FILE.fullmatch(path.name) and path.parent.name == "kernels":
        return kernel_dir(path)
    if PACKAGE in path.parents and path.suffix == ".py":
        return module_dir(path)
    return None


def files_in(directory: Path) -> list[Path]:
    """numba's cache files in ``directory``."""
    try:
        return sorted(p for p in directory.iterdir() if p.suffix in SUFFIXES)
    except OSError:
        return []


def clear(directory: Path) -> bool:
    """Remove numba's cache files from ``directory``; whether there were any."""
    found = files_in(directory)
    for p in found:
        try:
            p.unlink()
        except FileNotFoundError:
            pass
    return bool(found)


_installed = False


def install_locator() -> None:
    """Register with numba (first in its list) a cache locator for musclebench's own modules and
    generated kernels; every other file keeps numba's usual locators."""
    global _installed
    if _installed:
        return
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")
    base = getattr(caching, "_CacheLocator")
    mixin = getattr(caching, "_SourceFileBackedLocatorMixin")

    class MusclebenchCacheLocator(mixin, base):
        """numba's cache of musclebench's modules and kernels, in the cache directory."""

        def __init__(self, py_func, py_file, path):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._path = str(path)

        def get_cache_path(self):
            return self._path

        @classmethod
        def from_function(cls, py_func, py_file):
            path = _claim(py_file)
            if path is None:
                return None
            self = cls(py_func, py_file, path)
            try:
                self.ensure_cache_path()
            except OSError:
                return None
            return self

    classes = impl._locator_classes
    classes.insert(0, MusclebenchCacheLocator)
    _installed = True


_scratch: Optional[Path] = None


def scratch_dir() -> Path:
    """This process's directory for compiled code that must not be cached (a law reads a value
    its fingerprint cannot cover); removed at exit."""
    global _scratch
    if _scratch is None:
        import atexit
        import shutil

        _scratch = Path(tempfile.mkdtemp(prefix="musclebench-kernels-"))
        atexit.register(shutil.rmtree, _scratch, ignore_errors=True)
    return _scratch
