"""Helpers shared by the command modules: output formats and parameter options."""
from __future__ import annotations

import json
import sys
from typing import Any, Iterable, Mapping, Optional, Sequence

from ..errors import ParameterError
from ..parameters import as_float
from ..report.files import format_csv  # noqa: F401 - the CLI's CSV is the library's


def add_format(parser, choices: Sequence[str] = ("table", "json", "csv"), default: str = "table"):
    parser.add_argument("--format", choices=choices, default=default,
                        help=f"output format (default {default})")


def parse_assignments(items: Optional[Iterable[str]], option: str = "--set") -> dict[str, float]:
    """``["activation.m=12", ...]`` → ``{"activation.m": 12.0}`` with clear errors."""
    out: dict[str, float] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise ParameterError(f"{option} {item!r}: expected NAME=VALUE, e.g. activation.m=12")
        text = value.strip()
        v = as_float(text, name.strip())
        if v == 0.0 and _nonzero_literal(text):
            raise ParameterError(f"{option} {item!r}: {text} underflows to 0.0 in double "
                                 "precision (smallest positive value is about 5e-324)")
        if v != 0.0 and abs(v) < 2.2250738585072014e-308:
            raise ParameterError(f"{option} {item!r}: {text} is below the normal double "
                                 "precision range (about 2.2e-308) and would lose precision")
        out[name.strip()] = v
    return out


def _nonzero_literal(text: str) -> bool:
    """Whether a number literal has a non-zero digit in its mantissa (``1e-400``, not ``0e5``)."""
    mantissa = text.lower().split("e")[0]
    return any(c in "123456789" for c in mantissa)


def format_table(rows: Sequence[Mapping[str, Any]], columns: Optional[Sequence[str]] = None,
                 floatfmt: str = ".6g") -> str:
    """A plain fixed-width text table."""
    if not rows:
        return "(no rows)\n"
    columns = list(columns or rows[0].keys())

    def fmt(v: Any) -> str:
        if isinstance(v, float):
            return format(v, floatfmt)
        return "" if v is None else str(v)

    cells = [[fmt(r.get(c)) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths)),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines) + "\n"


def emit(text: str) -> None:
    sys.stdout.write(text)
    sys.stdout.flush()


def emit_rows(rows: Sequence[Mapping[str, Any]], fmt: str, columns=None, extra: Any = None) -> None:
    """Print rows as a table, JSON (``{"rows": [...], **extra}``) or CSV."""
    if fmt == "json":
        payload = {"rows": list(rows)}
        if extra:
            payload.update(extra)
        emit(json.dumps(payload, indent=2, default=float) + "\n")
    elif fmt == "csv":
        emit(format_csv(rows, columns))
    else:
        emit(format_table(rows, columns))
