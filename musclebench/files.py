"""File output below every layer: atomic writes, strict JSON, CSV, printable names, locks.

Everything musclebench writes goes through :func:`atomic_write`: the content is written to a
temporary file in the same directory and renamed into place, so an interrupted run never leaves
a half-written file.
"""
from __future__ import annotations

import csv
import errno
import hashlib
import io
import json
import os
import re
import socket
import tempfile
import threading
import unicodedata
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional, Sequence, Union

from .errors import MusclebenchError

PathLike = Union[str, os.PathLike]


class OutputError(MusclebenchError):
    """A result file could not be written (disk full, file too large, permissions, ...)."""

    exit_code = 1


def _describe(exc: OSError, path: Path) -> str:
    what = exc.strerror or str(exc)
    hint = {errno.ENOSPC: " (the disk is full)", errno.EFBIG: " (file size limit reached)",
            errno.EDQUOT: " (disk quota exceeded)", errno.EROFS: " (read-only file system)",
            errno.EACCES: " (permission denied)"}.get(exc.errno or 0, "")
    return f"cannot write {path}: {what}{hint}"


_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process umask (read without changing it where /proc allows)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


@contextmanager
def atomic_open(path: PathLike, mode: str = "w", **kwargs: Any) -> Iterator[Any]:
    """Open a temporary sibling of ``path`` for writing; rename it to ``path`` on success.

    The file gets the normal mode of a new file (0666 minus the umask, e.g. 0644), not the
    0600 of :func:`tempfile.mkstemp`. Any :class:`OSError` becomes an :class:`OutputError`
    naming the file; the temporary file is removed.
    """
    path = Path(path)
    tmp: Optional[str] = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            os.fchmod(fd, 0o666 & ~current_umask())
        except OSError:  # pragma: no cover - e.g. file systems without modes
            pass
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise OutputError(_describe(exc, path)) from None
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass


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


def format_csv(rows: Sequence[Mapping[str, Any]], columns: Optional[Sequence[str]] = None) -> str:
    """CSV text of ``rows`` (floats written with ``repr``, so they round-trip exactly)."""
    buf = io.StringIO()
    columns = list(columns or (rows[0].keys() if rows else []))
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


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


def digest(parts: Any) -> str:
    """SHA-256 of a JSON-able value (keys sorted, other values as ``str``): the fingerprint of
    what a saved result depends on."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def sha256_file(path: PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# -- names -------------------------------------------------------------------------------------
_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def printable(text: Any) -> str:
    """``text`` safe to print on a terminal: control and format characters (newline, NUL, ESC,
    bidi overrides, ...) are shown as escapes such as ``\\n`` or ``\\x1b``, so a hostile name
    cannot move the cursor, clear the screen or forge output lines."""
    s = str(text)
    out = []
    for c in s:
        if _CONTROL.match(c) or unicodedata.category(c) in ("Cf", "Zl", "Zp"):
            out.append(c.encode("unicode_escape").decode("ascii"))
        else:
            out.append(c)
    return "".join(out)


def safe_filename(name: str, default: str = "unnamed") -> str:
    """A single path component made from ``name``: no directory separators, no ``..``, no
    control characters, no leading dot (so it can never escape the directory it is joined to)."""
    s = re.sub(r"[^0-9A-Za-z_.+-]", "_", str(name).replace("/", "__"))
    s = s.lstrip(".") or default
    return s[:200]


# -- output locks ------------------------------------------------------------------------------
LOCK_NAME = ".musclebench.lock"


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class OutputLock:
    """An exclusive lock on an output directory: ``DIR/.musclebench.lock`` created with
    ``O_EXCL`` holding the owner's pid and host. A second run writing the same directory is
    refused; a lock left by a process that no longer exists (on this host) is stale and
    taken over.
    """

    def __init__(self, directory: PathLike):
        self.dir = Path(directory)
        self.path = self.dir / LOCK_NAME
        self.held = False
        self.created = False

    def _info(self) -> str:
        return json.dumps({"pid": os.getpid(), "host": socket.gethostname()})

    def acquire(self) -> "OutputLock":
        try:
            self.created = not self.dir.exists()
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(_describe(exc, self.dir)) from None
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                if self._stale():
                    try:
                        os.unlink(self.path)
                    except FileNotFoundError:
                        pass
                    continue
                raise OutputError(self._busy_message()) from None
            except OSError as exc:
                raise OutputError(_describe(exc, self.path)) from None
            with os.fdopen(fd, "w") as fh:
                fh.write(self._info())
            self.held = True
            return self
        raise OutputError(self._busy_message())

    def _owner(self) -> Optional[dict]:
        try:
            blob = json.loads(self.path.read_text())
            return blob if isinstance(blob, dict) else None
        except (OSError, ValueError):
            return None

    def _stale(self) -> bool:
        owner = self._owner()
        if owner is None:
            # unreadable or half-written: stale if older than a few seconds
            try:
                import time

                return time.time() - self.path.stat().st_mtime > 5.0
            except OSError:
                return True
        if owner.get("host") != socket.gethostname():
            return False  # cannot tell: refuse rather than share
        pid = owner.get("pid")
        return not (isinstance(pid, int) and _pid_alive(pid))

    def _busy_message(self) -> str:
        owner = self._owner() or {}
        who = f"process {owner.get('pid')} on {owner.get('host')}" if owner else "another run"
        return (f"output directory {self.dir} is in use by {who} (lock file {self.path}); "
                "wait for it to finish or choose another directory (remove the lock file "
                "only if that run is gone)")

    def release(self) -> None:
        if self.held:
            self.held = False
            owner = self._owner()
            if owner is None or owner.get("pid") == os.getpid():
                try:
                    os.unlink(self.path)
                except OSError:
                    pass
            if self.created:  # a run that wrote nothing leaves no empty directory behind
                try:
                    self.dir.rmdir()
                except OSError:
                    pass

    def __enter__(self) -> "OutputLock":
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()
