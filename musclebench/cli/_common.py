"""Helpers shared by the command modules: output formats, list-valued and parameter options,
and the quiet switch (progress and informational lines on stderr)."""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from typing import Any, Iterable, Mapping, Optional, Sequence

from ..errors import ParameterError
from ..parameters import as_float
from ..files import format_csv  # noqa: F401 - the CLI's CSV is the library's


def add_format(parser, choices: Sequence[str] = ("table", "json", "csv"), default: str = "table"):
    parser.add_argument("--format", choices=choices, default=default,
                        help=f"output format (default {default})")


# -- list-valued options ---------------------------------------------------------------------
#: A comma that starts another item of an assignment list: not one followed by a number, which
#: belongs to a value (``--bounds ce.A_rel0=0.05,0.5,activation.beta=0.1,1``).
_ITEM_COMMA = re.compile(r",(?!\s*[-+.\d])")


def split_items(text: str, assignments: bool = False) -> list[str]:
    """The items of one comma-separated value, stripped (empty ones dropped).

    ``assignments``: the items are ``NAME`` or ``NAME=VALUE[,VALUE]``, so a comma followed by a
    number stays inside its value (``a=0.1,1,b=2`` is ``["a=0.1,1", "b=2"]``).
    """
    parts = _ITEM_COMMA.split(text) if assignments else text.split(",")
    return [x.strip() for x in parts if x.strip()]


class ListOption(argparse.Action):
    """One list from repeated flags, comma-separated values and (with ``nargs="+"``) several
    values after one flag: ``--activation hatze --activation zajac``, ``--activation
    hatze,zajac`` and ``--fit a b`` give the same list. A flag given again extends the list
    (the default, if any, is replaced). A value that names nothing (``--series ,``) is noted in
    ``namespace._empty_lists`` for :func:`musclebench.cli._validate.names_given` to refuse."""

    def __init__(self, option_strings, dest, assignments: bool = False, **kwargs):
        self.assignments = assignments
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        current = getattr(namespace, self.dest, None)
        items = [] if current is None or current is self.default else list(current)
        for value in [values] if isinstance(values, str) else values:
            parts = split_items(value, self.assignments)
            if not parts:
                empty = dict(getattr(namespace, "_empty_lists", None) or {})
                empty[self.dest] = value
                namespace._empty_lists = empty
            items += parts
        setattr(namespace, self.dest, items)


def add_list(parser, *flags: str, assignments: bool = False, **kwargs):
    """Add a list-valued option (see :class:`ListOption`); ``kwargs`` as for
    ``add_argument`` (``nargs="+"`` to take several values after one flag)."""
    return parser.add_argument(*flags, action=ListOption, assignments=assignments, **kwargs)


def as_list(value) -> list[str]:
    """A list option's value as a list: the items of a :class:`ListOption` as they are, a
    plain comma-separated string split, ``[]`` for ``None``."""
    if value is None:
        return []
    if isinstance(value, str):
        return split_items(value)
    return [str(v) for v in value]


# -- the quiet switch -------------------------------------------------------------------------
_QUIET = False


def set_quiet(on: bool) -> None:
    """``--quiet``: no progress and no informational lines on stderr (warnings and errors
    stay)."""
    global _QUIET
    _QUIET = bool(on)


def is_quiet() -> bool:
    return _QUIET


def info(message: str) -> None:
    """An informational line on stderr (``musclebench: wrote out/``), unless ``--quiet``."""
    if not _QUIET:
        print(message, file=sys.stderr, flush=True)


class Progress:
    """Progress of ``total`` tasks on stderr: a bar on a terminal, otherwise one line per
    finished task (``[3/12] LABEL (4.8 s)``); nothing with ``--quiet``. Called as
    ``progress(done, total, result)``; ``label(result)`` is the text shown (default: the
    result's combination and status). ``total=None``: not known in advance, lines only."""

    def __init__(self, total: Optional[int], label=None):
        from ..files import printable
        from ..progress import TextProgress

        self.total = total or 0
        self.label = label or (lambda res: f"{res.combination} {res.status}")
        self.lines = TextProgress(lambda res: printable(self.label(res)))
        self.t0 = time.perf_counter()
        self.tty = total is not None and sys.stderr.isatty()
        if self.tty and not _QUIET:
            self._draw(0, "")

    def _draw(self, done: int, label: str) -> None:
        width = 24
        fill = int(width * done / max(self.total, 1))
        sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{self.total} "
                         f"{time.perf_counter() - self.t0:6.1f} s  {label[:50]:<50}")
        sys.stderr.flush()

    def __call__(self, done: int, total: int, res) -> None:
        if _QUIET:
            return
        if not self.tty:
            self.lines(done, total, res)
            return
        from ..files import printable

        self._draw(done, printable(self.label(res)))
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


# -- parameter values -------------------------------------------------------------------------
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


#: Where a command's machine output goes (the real stdout; see :func:`machine_output`).
_OUTPUT = None


def emit(text: str) -> None:
    """Write a command's output: to stdout, which :func:`machine_output` keeps for it alone."""
    out = _OUTPUT if _OUTPUT is not None else sys.stdout
    out.write(text)
    out.flush()


class machine_output:
    """For the duration of a command, stdout carries only what :func:`emit` writes.

    Anything else written to stdout goes to stderr: ``print()`` in law code (``sys.stdout`` is
    stderr meanwhile), numba's ``print`` in compiled laws (which writes to ``sys.stdout``) and
    writes to file descriptor 1 from C code or ``os.write`` (descriptor 1 is a copy of 2
    meanwhile; the real stdout is kept on a descriptor of its own for :func:`emit`). A
    ``simulate --format json`` stays valid JSON whatever a plugin prints.
    """

    def __enter__(self):
        global _OUTPUT
        self.stdout = sys.stdout
        self.saved_fd = None
        self.fd = None
        out = sys.stdout
        try:
            fd, err = sys.stdout.fileno(), sys.stderr.fileno()
            sys.stdout.flush()
            sys.stderr.flush()
            saved = os.dup(fd)
        except (AttributeError, OSError, ValueError):  # not a real file (captured, closed)
            pass
        else:
            os.dup2(err, fd)
            self.fd, self.saved_fd = fd, saved
            out = open(saved, "w", encoding=getattr(self.stdout, "encoding", None) or "utf-8",
                       errors=getattr(self.stdout, "errors", None) or "strict", closefd=False)
        _OUTPUT = out
        sys.stdout = sys.stderr
        return self

    def __exit__(self, *exc):
        global _OUTPUT
        out, _OUTPUT = _OUTPUT, None
        sys.stdout = self.stdout
        if self.saved_fd is not None:
            try:
                out.close()
            except (OSError, ValueError):
                pass
            try:
                sys.stderr.flush()
            except (OSError, ValueError):
                pass
            os.dup2(self.saved_fd, self.fd)
            os.close(self.saved_fd)
        return False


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
