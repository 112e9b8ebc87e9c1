"""Reading, checking and writing ``trials.csv`` (long format: ``trial,l_mtc,time,force``).

One row per sample; a trial is every row with the same ``trial`` id (rows of one trial are in
time order; trials keep the order in which they first appear). Floats are written with
``repr`` so that a write → read round trip is exact.
"""
from __future__ import annotations

import contextlib
import csv
import io
import math
import re
from dataclasses import dataclass, field
from typing import Iterable, Iterator, Optional

import numpy as np

from .schema import (
    CSV_HEADER, CSV_NAME, FORCE_MAX, FORCE_NEG_ABS, FORCE_NEG_REL, L_MTC_MAX, L_MTC_MIN,
    MIN_POINTS,
)

#: At most this many problems of one kind are listed per trial; the rest are counted.
MAX_PER_KIND = 5
#: Largest CSV field read [characters]: any field of a file within the size limit
#: (:data:`musclebench.data.dataset.MAX_FILE_BYTES`), not the csv module's default 128 KiB.
MAX_FIELD = 256 * 1024 * 1024


@contextlib.contextmanager
def csv_fields_up_to(limit: int = MAX_FIELD) -> Iterator[None]:
    """Within the block the csv module reads fields of up to ``limit`` characters (its limit
    is process-wide; the previous one is restored afterwards)."""
    old = csv.field_size_limit()
    csv.field_size_limit(max(old, limit))
    try:
        yield
    finally:
        csv.field_size_limit(old)


def split_lines(text: str) -> list[str]:
    """``text`` split at ``\\r\\n``, ``\\r`` (old Mac and some lab software) and ``\\n``
    only; unlike :meth:`str.splitlines` not at form feeds, ``\\x85`` (``…`` in Windows-1252
    read as Latin-1) or other Unicode separators, which may stand inside a field."""
    lines = _EOL.split(text)
    if lines and lines[-1] == "":
        lines.pop()
    return lines


_EOL = re.compile(r"\r\n|\r|\n")


def shown(cell: str, limit: int = 60) -> str:
    """``repr`` of a cell for a message, a long one cut (``'1111…' (140000 characters)``)."""
    if len(cell) <= limit:
        return repr(cell)
    return f"{cell[:limit]!r}… ({len(cell)} characters)"


@dataclass
class _Rows:
    lines: list[int] = field(default_factory=list)
    l_mtc: list[float] = field(default_factory=list)
    time: list[float] = field(default_factory=list)
    force: list[float] = field(default_factory=list)


@dataclass(frozen=True)
class ParsedTrial:
    """One trial as read from the file, before it becomes a :class:`~musclebench.data.dataset.Trial`."""

    id: str
    l_mtc: float
    time: np.ndarray
    force: np.ndarray


class _Collector:
    """Problems grouped so that one systematic fault does not bury the others."""

    def __init__(self) -> None:
        self.items: list[str] = []
        self._counts: dict[tuple[str, str], int] = {}
        self.total = 0

    def add(self, kind: str, trial: str, message: str) -> None:
        n = self._counts.get((kind, trial), 0) + 1
        self._counts[(kind, trial)] = n
        self.total += 1
        if n <= MAX_PER_KIND:
            self.items.append(message)

    def finish(self) -> list[str]:
        for (kind, trial), n in self._counts.items():
            if n > MAX_PER_KIND:
                where = f" in trial {trial!r}" if trial else ""
                self.items.append(f"{CSV_NAME}: … and {n - MAX_PER_KIND} more {kind} problems"
                                  f"{where} (first {MAX_PER_KIND} listed above)")
        return self.items


def _number(text: str) -> Optional[float]:
    try:
        return float(text)
    except ValueError:
        return None


def parse_trials(text: str, where: str = CSV_NAME
                 ) -> tuple[list[ParsedTrial], list[str], list[str]]:
    """Parse and check ``trials.csv``.

    Returns
    -------
    trials
        The trials without problems, in order of first appearance.
    problems
        Every problem found, each naming the file and line (``trials.csv line 12: ...``) or
        the trial.
    ids
        Every trial id seen (also those with problems).
    """
    with csv_fields_up_to():
        return _parse(text, where)


def _parse(text: str, where: str) -> tuple[list[ParsedTrial], list[str], list[str]]:
    col = _Collector()
    # newline=None: universal newlines, so CR-only line ends (old Mac exports) read as lines
    reader = csv.reader(io.StringIO(text, newline=None))
    try:
        header = next(reader)
    except StopIteration:
        return [], [f"{where} line 1: file is empty (expected header {','.join(CSV_HEADER)})"], []
    except csv.Error as exc:
        return [], [f"{where} line 1: not readable as CSV: {exc}"], []
    header = [h.strip() for h in header]
    if tuple(header) != CSV_HEADER:
        missing = [c for c in CSV_HEADER if c not in header]
        extra = [c for c in header if c not in CSV_HEADER]
        parts = []
        if missing:
            parts.append("missing column(s) " + ", ".join(repr(c) for c in missing))
        if extra:
            parts.append("unexpected column(s) " + ", ".join(repr(c) for c in extra))
        if not parts:
            parts.append("columns in the wrong order")
        return [], [f"{where} line 1: header is {','.join(header)!r}, expected exactly "
                    f"{','.join(CSV_HEADER)!r}: {'; '.join(parts)}"], []
    rows: dict[str, _Rows] = {}
    seen: dict[str, None] = {}
    line = 1
    try:
        for rec in reader:
            line = reader.line_num
            if not rec or (len(rec) == 1 and not rec[0].strip()):
                continue  # blank line
            if len(rec) != len(CSV_HEADER):
                col.add("column-count", "", f"{where} line {line}: {len(rec)} fields, expected "
                        f"{len(CSV_HEADER)} ({','.join(CSV_HEADER)})")
                continue
            tid = rec[0].strip()
            if not tid:
                col.add("empty-id", "", f"{where} line {line}: empty trial id")
                continue
            seen[tid] = None
            vals = []
            ok = True
            for name, cell in zip(CSV_HEADER[1:], rec[1:]):
                v = _number(cell.strip())
                if v is None:
                    col.add("non-numeric", tid,
                            f"{where} line {line}: {name} {shown(cell)} is not a number")
                    ok = False
                elif not math.isfinite(v):
                    col.add("non-finite", tid,
                            f"{where} line {line}: {name} is {shown(cell.strip())} (NaN or infinite)")
                    ok = False
                vals.append(v)
            if not ok:
                continue
            r = rows.setdefault(tid, _Rows())
            r.lines.append(line)
            r.l_mtc.append(vals[0])
            r.time.append(vals[1])
            r.force.append(vals[2])
    except csv.Error as exc:
        col.add("csv", "", f"{where} line {reader.line_num}: not readable as CSV: {exc}")
    if not rows and not col.items:
        col.add("empty", "", f"{where}: no data rows after the header")
    trials = []
    for tid, r in rows.items():
        trial_ok = _check_trial(tid, r, col, where)
        if trial_ok:
            trials.append(ParsedTrial(tid, r.l_mtc[0], np.array(r.time), np.array(r.force)))
    return trials, col.finish(), list(seen)


def _check_trial(tid: str, r: _Rows, col: _Collector, where: str) -> bool:
    n0 = col.total
    t, f = r.time, r.force
    if len(r.time) < MIN_POINTS:
        col.add("too-few", tid, f"{where}: trial {tid!r} has {len(r.time)} points "
                f"(lines {r.lines[0]}-{r.lines[-1]}); at least {MIN_POINTS} are needed")
    l0 = r.l_mtc[0]
    for ln, l in zip(r.lines, r.l_mtc):
        if l != l0:
            col.add("l_mtc-not-constant", tid,
                    f"{where} line {ln}: l_mtc {l!r} m differs from {l0!r} m on line "
                    f"{r.lines[0]}; l_mtc must be constant within trial {tid!r}")
    if not (L_MTC_MIN <= l0 <= L_MTC_MAX):
        col.add("l_mtc-range", tid,
                f"{where} line {r.lines[0]}: trial {tid!r} l_mtc {l0!r} m is outside the "
                f"plausible range [{L_MTC_MIN:g}, {L_MTC_MAX:g}] m (lengths are in metres)")
    for ln, x in zip(r.lines, t):
        if x < 0:
            col.add("negative-time", tid, f"{where} line {ln}: time {x!r} s is negative")
    for i in range(1, len(t)):
        if t[i] == t[i - 1]:
            col.add("duplicate-time", tid,
                    f"{where} line {r.lines[i]}: duplicate time {t[i]!r} s in trial {tid!r} "
                    f"(also on line {r.lines[i - 1]})")
        elif t[i] < t[i - 1]:
            col.add("decreasing-time", tid,
                    f"{where} line {r.lines[i]}: time {t[i]!r} s is before {t[i - 1]!r} s on "
                    f"line {r.lines[i - 1]}; times must increase within trial {tid!r}")
    peak = max(f) if f else 0.0
    floor = -max(FORCE_NEG_ABS, FORCE_NEG_REL * max(peak, 0.0))
    for ln, x in zip(r.lines, f):
        if x > FORCE_MAX:
            col.add("force-range", tid, f"{where} line {ln}: force {x!r} N is above the "
                    f"plausible maximum {FORCE_MAX:g} N (forces are in newtons)")
        elif x < floor:
            col.add("force-range", tid, f"{where} line {ln}: force {x!r} N is below the "
                    f"plausible minimum {floor:.6g} N (-max({FORCE_NEG_ABS:g} N, "
                    f"{FORCE_NEG_REL:.0%} of the trial's peak {peak:.6g} N))")
    return col.total == n0


def render_trials(trials: Iterable[ParsedTrial]) -> str:
    """The text of ``trials.csv`` for the given trials (floats as ``repr``; ``\\n`` line ends)."""
    out = [",".join(CSV_HEADER)]
    seen: set[str] = set()
    for tr in trials:
        if tr.id in seen:
            raise ValueError(f"trial id {tr.id!r} is used by more than one trial")
        seen.add(tr.id)
        if any(c in tr.id for c in ',"\n\r') or tr.id != tr.id.strip() or not tr.id:
            raise ValueError(f"trial id {tr.id!r} must be non-empty, without commas, quotes, "
                             "line breaks or surrounding spaces")
        lm = repr(float(tr.l_mtc))
        for t, f in zip(np.asarray(tr.time, float).tolist(), np.asarray(tr.force, float).tolist()):
            out.append(f"{tr.id},{lm},{t!r},{f!r}")
    return "\n".join(out) + "\n"
