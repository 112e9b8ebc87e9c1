"""A tiny TOML writer for ``dataset.toml`` (stdlib ``tomllib`` reads it back).

Only what dataset metadata needs: strings, booleans, integers, finite floats (written with
``repr`` so that reading gives back the identical float) and nested tables. Keys that are not
bare TOML keys (for example the qualified parameter name ``ce.F_max``) are quoted, so a dot in a
key never turns into a dotted key.
"""
from __future__ import annotations

import math
import re
from typing import Any, Mapping

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")
_ESC = {"\\": "\\\\", '"': '\\"', "\b": "\\b", "\t": "\\t", "\f": "\\f", "\r": "\\r"}


def key(k: str) -> str:
    """A TOML key: bare if possible, otherwise a quoted basic string."""
    if not isinstance(k, str) or not k:
        raise TypeError(f"TOML keys must be non-empty strings, got {k!r}")
    return k if _BARE.match(k) else _basic(k, multiline=False)


def _escape_char(c: str, multiline: bool) -> str:
    if c in _ESC:
        return _ESC[c]
    if c == "\n":
        return "\n" if multiline else "\\n"
    if ord(c) < 0x20 or ord(c) == 0x7F:
        return f"\\u{ord(c):04X}"
    return c


def _basic(s: str, multiline: bool) -> str:
    body = "".join(_escape_char(c, multiline) for c in s)
    if multiline:
        # The newline right after the opening delimiter is trimmed by TOML readers.
        return '"""\n' + body + '"""'
    return '"' + body + '"'


def value(v: Any) -> str:
    """One TOML value (no tables)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write non-finite float {v!r} to dataset.toml")
        return repr(v)
    if isinstance(v, str):
        return _basic(v, multiline="\n" in v)
    if hasattr(v, "item") and not isinstance(v, (list, tuple, dict)):  # numpy scalar
        return value(v.item())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} {v!r} to TOML")


def dumps(data: Mapping[str, Any]) -> str:
    """Render a mapping as a TOML document (scalars first, then sub-tables, in given order).

    ``None`` values are omitted (TOML has no null).
    """
    lines: list[str] = []
    _table(data, [], lines)
    return "\n".join(lines).strip("\n") + "\n"


def _table(data: Mapping[str, Any], prefix: list[str], lines: list[str]) -> None:
    scalars = [(k, v) for k, v in data.items() if v is not None and not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in data.items() if isinstance(v, Mapping)]
    if prefix and (scalars or not tables):
        lines.append("")
        lines.append("[" + ".".join(key(p) for p in prefix) + "]")
    for k, v in scalars:
        lines.append(f"{key(k)} = {value(v)}")
    for k, v in tables:
        _table(v, prefix + [k], lines)
