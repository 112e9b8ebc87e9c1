"""Helpers shared by the command modules: output formats and parameter options."""
from __future__ import annotations

import csv
import io
import json
import sys
from typing import Any, Iterable, Mapping, Optional, Sequence

from ..errors import ParameterError
from ..parameters import as_float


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
        out[name.strip()] = as_float(value.strip(), name.strip())
    return out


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


def format_csv(rows: Sequence[Mapping[str, Any]], columns: Optional[Sequence[str]] = None) -> str:
    buf = io.StringIO()
    columns = list(columns or (rows[0].keys() if rows else []))
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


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
