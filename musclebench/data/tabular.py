"""Bring your own data: a dataset from lab-style tables and MATLAB files (``datasets new``).

Lab recordings rarely come as ``trials.csv``. :func:`new_dataset` reads the usual shapes and
writes a validated dataset directory:

- **wide**: a time column and one force column per trial, in one table (a column per MTC
  length) or in one file per trial; the MTC length of each force column from ``lengths``
  (in file and column order) or, one trial per file, from a length column;
- **long**: a time and a force column plus a trial column and/or a length column; rows with
  the same trial id (or, without a trial column, the same length) form one trial;
- **MATLAB** ``.mat`` files (:func:`scipy.io.loadmat`, format v4-v7.2): variables play the
  role of columns; a matrix variable holds one trial per column (or per row, whichever
  matches the time vector), a length variable may be a scalar or one value per force column.

Text tables: the delimiter (comma, semicolon, tab or whitespace) is sniffed unless given;
lines starting with ``#`` are comments; a header row is required unless ``header=False``, in
which case columns are given by 1-based index; lines end in LF, CRLF or CR. A unit in a header
(``"time (ms)"``, ``"F [mN]"``, ``"time_ms"``, ``"t / ms"``; ``.mat`` variable names like
``"t_ms"``) is used when no unit is given, and a given unit that contradicts it is an error;
header text in brackets that is not a unit of the column's quantity is refused (unless a
unit option is given and the text is no unit at all, like ``"(ch1)"``), never dropped (see
:data:`UNITS`). Values are converted to the dataset's SI units (s, N, m) by an exact division
where possible (1500 mN -> 1.5 N, 250 ms -> 0.25 s).

Metadata (name, description, citation, species, muscle, protocol, fixed parameters, ...)
come from a mapping, typically read from a metadata TOML (:func:`read_metadata`; a commented
template is :data:`TEMPLATE`, written by :func:`write_template`).

Every problem raises :class:`~musclebench.errors.DatasetError` naming the file and the
column, line or field; nothing is left at the destination then (the dataset is written to a
temporary directory beside it, loaded back with :func:`~musclebench.data.load_dataset` and
only then renamed into place).
"""
from __future__ import annotations

import csv
import math
import os
import re
import shutil
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from .. import __version__
from ..errors import DatasetError, DatasetWarning
from .dataset import PathLike, Trial, read_input, write_dataset
from .importers import ImportReport
from ..files import sha256_file
from .model_checks import require_consistent, unfitted_ranges
from .schema import CSV_NAME, TOML_NAME, metadata_problems
from .trials_csv import csv_fields_up_to, shown, split_lines

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

#: Units accepted per quantity → (multiplier, divisor) to SI: ``si = value * mul / div``.
UNITS: dict[str, dict[str, tuple[int, int]]] = {
    "time": {"s": (1, 1), "ms": (1, 1000), "us": (1, 1_000_000)},
    "force": {"N": (1, 1), "mN": (1, 1000), "kN": (1000, 1)},
    "length": {"m": (1, 1), "cm": (1, 100), "mm": (1, 1000)},
}
#: Delimiter names accepted by ``delimiter`` (``None``: sniffed).
DELIMITERS = {"comma": ",", "semicolon": ";", "tab": "\t", "whitespace": None}
#: Metadata fields a metadata file may set (those of ``dataset.toml`` but the units, the
#: format and the truth of synthetic data, which ``datasets new`` does not write).
METADATA_FIELDS = ("name", "description", "synthetic", "citation", "licence", "provenance",
                   "species", "muscle", "preset", "protocol", "fixed_parameters", "fit_bounds",
                   "notes")
#: Required metadata: field → command-line option.
REQUIRED = {"name": "--name", "description": "--description", "citation": "--citation",
            "species": "--species", "muscle": "--muscle", "protocol.t_on": "--t-on",
            "protocol.t_off": "--t-off"}
_TIME_NAMES = ("time", "t")
#: Spellings of units (in headers and unit options) besides the canonical ones; the micro
#: sign U+00B5 and the Greek mu U+03BC look alike and are both accepted.
_ALIASES = {"sec": "s", "secs": "s", "msec": "ms", "msecs": "ms", "usec": "us",
            "\u00b5s": "us", "\u03bcs": "us", "mn": "mN"}
#: Header text of a relative force (``%``, ``% F_max``, ``norm``, ``a.u.``).
_RELATIVE = r"^%|percent|norm|^rel|^a\.?u\.?$|f_?max|f_?0$"
#: Header text that looks like a unit musclebench does not read (a prefix and a symbol, a
#: common non-SI unit, a relative force): in conflict with any unit option given for it.
_UNIT_LIKE = re.compile(r"^(?:[pnu\u00b5\u03bcmcdkMG]?(?:s|N|m|g|gf|V|A|Pa|Hz)|sec|min|h|hr|"
                        r"kgf|lbf?|lbs|ozf?|dyn|in|ft)$|" + _RELATIVE, re.IGNORECASE)
#: Unread units recognised after an underscore (``F_g``), per quantity: only unambiguous
#: spellings, so that a trial column ``ice_A`` is not taken for amperes.
_UNREAD_SUFFIX = {"time": {"ns", "min"},
                  "force": {"g", "gf", "kgf", "lbf", "uN", "\u00b5N", "\u03bcN", "cN", "mV", "V"},
                  "length": {"um", "\u00b5m", "\u03bcm", "nm"}}
#: ``name (unit)`` or ``name [unit]``: any text in the final brackets is the unit text.
_UNIT_RE = re.compile(r"^(.*?)\s*[\(\[]\s*([^\(\)\[\]]*?)\s*[\)\]]\s*$")
#: ``name_unit`` or ``name / unit`` (ISO 80000), when the suffix spells a unit.
_SUFFIX_RE = re.compile(r"^(.*?[^_\s/])(?:_|\s*/\s*)([^_\s/]+)$")
Column = Union[str, int]


@dataclass(frozen=True)
class TableOptions:
    """How to read the source files.

    Attributes
    ----------
    time_column, force_columns, trial_column, length_column
        Columns by header name or 1-based index (``"2"`` or ``2``); for ``.mat`` files,
        variable names. Defaults: time is the column named ``time`` or ``t`` (a unit in
        brackets allowed), else the first; force is every other column; no trial or length
        column (wide layout). A trial or length column selects the long layout.
    lengths
        MTC length of every trial, in ``length_unit``, in the order of the files and of
        their force columns (wide) or of first appearance (long, without length column).
    trial_ids
        Ids for the trials in the same order (default: the force column's name, or the file
        name when each file holds one trial, or the trial column's values).
    time_unit, force_unit, length_unit
        Units of the source (``s``/``ms``/``us``, ``N``/``mN``/``kN``, ``m``/``cm``/``mm``;
        also the spellings of :data:`_ALIASES`, e.g. ``µs``); ``None``: from the header, else
        SI.
    delimiter
        ``"comma"``, ``"semicolon"``, ``"tab"``, ``"whitespace"`` or ``None`` (sniffed).
    header
        Whether text tables have a header row (without one, columns by index).
    skip_rows
        Lines to skip before the header (a preamble of a lab export).
    decimal_comma
        Numbers are written with a decimal comma (``1,5``).
    """

    time_column: Optional[Column] = None
    force_columns: Optional[Sequence[Column]] = None
    trial_column: Optional[Column] = None
    length_column: Optional[Column] = None
    lengths: Optional[Sequence[float]] = None
    trial_ids: Optional[Sequence[str]] = None
    time_unit: Optional[str] = None
    force_unit: Optional[str] = None
    length_unit: Optional[str] = None
    delimiter: Optional[str] = None
    header: bool = True
    skip_rows: int = 0
    decimal_comma: bool = False


# -- tables ------------------------------------------------------------------------------------
@dataclass
class Table:
    """One source file as columns.

    Attributes
    ----------
    source
        File name, for messages.
    names
        Column names (``"column 3"`` without a header).
    units
        Unit text read from each column's header (``None`` if none), whatever its quantity.
    lines
        Source line of every row (text files) or ``None`` (``.mat``).
    groups
        ``.mat`` only: variable name → its column indices (a matrix has several).
    scalars
        ``.mat`` only: numeric variables that are not columns (scalars, short vectors).
    heads
        The text a column's unit is read from: its header, or the ``.mat`` variable name
        (``None``: no header).
    """

    source: str
    names: list[str]
    units: list[Optional[str]]
    n_rows: int
    lines: Optional[list[int]] = None
    groups: dict[str, list[int]] = field(default_factory=dict)
    scalars: dict[str, np.ndarray] = field(default_factory=dict)
    _cells: Optional[list[list[str]]] = None
    _arrays: Optional[list[np.ndarray]] = None
    decimal_comma: bool = False
    header: bool = True
    heads: list[Optional[str]] = field(default_factory=list)

    def where(self, row: int) -> str:
        """``"file line 12"`` (text) or ``"file row 12"`` (``.mat``) of a 0-based row."""
        if self.lines is not None:
            return f"{self.source} line {self.lines[row]}"
        return f"{self.source} row {row + 1}"

    def label(self, j: int) -> str:
        if self._arrays is not None:
            return f"variable {self.names[j]!r}"
        return f"column {self.names[j]!r}" if self.header else self.names[j]

    def text(self, j: int) -> list[str]:
        """Column ``j`` as text."""
        if self._arrays is not None:
            return [_num_text(x) for x in self._arrays[j]]
        return [r[j].strip() if j < len(r) else "" for r in self._cells or []]

    def numeric(self, j: int) -> np.ndarray:
        """Column ``j`` as floats; empty cells (and ``NaN``) become NaN.

        Raises
        ------
        DatasetError
            For a cell that is not a number, naming file, line and column.
        """
        if self._arrays is not None:
            return np.asarray(self._arrays[j], dtype=float)
        out = np.empty(self.n_rows)
        for i, r in enumerate(self._cells or []):
            cell = r[j].strip() if j < len(r) else ""
            if not cell:
                out[i] = math.nan
                continue
            v = _parse_number(cell, self.decimal_comma)
            if v is None:
                hint = ""
                if not self.decimal_comma and re.fullmatch(r"[+-]?\d+,\d+([eE][+-]?\d+)?", cell):
                    hint = " (a decimal comma? pass --decimal-comma)"
                raise DatasetError(f"{self.where(i)}, {self.label(j)}: {shown(cell)} is not a "
                                   f"number{hint}")
            out[i] = v
        return out


def _num_text(x: float) -> str:
    x = float(x)
    return str(int(x)) if x.is_integer() else repr(x)


def _parse_number(cell: str, decimal_comma: bool) -> Optional[float]:
    if decimal_comma:
        cell = cell.replace(".", "").replace(",", ".") if "," in cell else cell
    try:
        return float(cell)
    except ValueError:
        return None


def _suffix_unit(text: str, quantity: Optional[str]) -> bool:
    """Whether a header suffix (``time_ms``) spells a unit: of ``quantity`` (read or in
    :data:`_UNREAD_SUFFIX`), or, with ``quantity`` ``None``, a unit musclebench reads."""
    if quantity is None:
        return any(canonical_unit(text, q) is not None for q in UNITS)
    return canonical_unit(text, quantity) is not None or text in _UNREAD_SUFFIX[quantity]


def _split_unit(name: str, quantity: Optional[str] = None) -> tuple[str, Optional[str]]:
    """``(base, unit text)`` of a header: ``time (ms)``, ``F [mN]`` (any text in the final
    brackets), ``time_ms`` or ``t / s`` (a suffix spelling a unit of ``quantity``, or of any
    quantity if ``None``); the unit text is ``None`` if there is none."""
    m = _UNIT_RE.match(name)
    if m and m.group(1).strip():
        return m.group(1).strip(), m.group(2).strip()
    m = _SUFFIX_RE.match(name.strip())
    if m and _suffix_unit(m.group(2), quantity):
        return m.group(1).strip(), m.group(2)
    return name.strip(), None


def canonical_unit(text: Optional[str], quantity: str) -> Optional[str]:
    """The canonical name of a unit of ``quantity`` (``"µs"`` → ``"us"``), or ``None``."""
    if text is None:
        return None
    text = _ALIASES.get(text.strip(), text.strip())
    return text if text in UNITS[quantity] else None


def _unit_names(quantity: str) -> str:
    return ", ".join("us (also µs, μs)" if u == "us" else u for u in UNITS[quantity])


def _sniff(lines: Sequence[str]) -> Optional[str]:
    """The delimiter that splits the sample lines into the same number (> 1) of fields."""
    sample = lines[:50]
    for d in ("\t", ";", ","):
        counts = {len(next(csv.reader([ln], delimiter=d))) for ln in sample}
        if len(counts) == 1 and counts.pop() > 1:
            return d
    counts = {len(ln.split()) for ln in sample}
    if len(counts) == 1 and counts.pop() > 1:
        return None
    for d in ("\t", ";", ","):  # ragged (empty trailing cells): the most common delimiter
        if all(d in ln for ln in sample[:1]) and sum(d in ln for ln in sample) > len(sample) / 2:
            return d
    return None


def read_table(path: PathLike, options: TableOptions = TableOptions()) -> Table:
    """Read one source file (text table or ``.mat``) into a :class:`Table`.

    Raises
    ------
    DatasetError
        If the file cannot be read or has no usable rows (naming the file).
    """
    p = Path(path)
    if p.suffix.lower() == ".mat":
        return _read_mat(p)
    try:
        raw = read_input(p, p.name)
    except FileNotFoundError:
        raise DatasetError(f"{p}: no such file") from None
    except ValueError as exc:
        raise DatasetError(str(exc)) from None
    except OSError as exc:
        raise DatasetError(f"{p.name}: cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")  # lab software often writes Windows-1252; numbers are ASCII
    try:
        with csv_fields_up_to():  # a field may be longer than the csv module's 128 KiB
            return _read_text(p, text, options)
    except csv.Error as exc:  # nothing known raises it now; a message, never a traceback
        raise DatasetError(f"{p.name}: not readable as a table: {exc}") from None


def _read_text(p: Path, text: str, options: TableOptions) -> Table:
    numbered = [(i, ln) for i, ln in enumerate(split_lines(text), start=1)
                if i > options.skip_rows and ln.strip() and not ln.lstrip().startswith("#")]
    if not numbered:
        raise DatasetError(f"{p.name}: no data (the file is empty or only comments)")
    if options.delimiter is not None:
        if options.delimiter not in DELIMITERS:
            raise DatasetError(f"delimiter {options.delimiter!r}: expected one of "
                               f"{', '.join(DELIMITERS)}")
        delim = DELIMITERS[options.delimiter]
    else:
        delim = _sniff([ln for _, ln in numbered])
    if delim is None:
        rows = [ln.split() for _, ln in numbered]
    else:
        rows = [next(csv.reader([ln], delimiter=delim)) for _, ln in numbered]
    lines = [i for i, _ in numbered]
    if options.header:
        if delim is None and len(rows) > 1:
            # whitespace: a header with spaces in its names ("time (ms)") split at 2+ spaces
            width = max(len(r) for r in rows[1:])
            wide_split = re.split(r"\s{2,}|\t", numbered[0][1].strip())
            if len(rows[0]) != width and len(wide_split) == width:
                rows[0] = wide_split
        head = [h.strip() for h in rows[0]]
        if all(_parse_number(h, options.decimal_comma) is not None for h in head if h):
            raise DatasetError(f"{p.name} line {lines[0]}: the first row {','.join(head)!r} "
                               "looks like data, not a header; pass --no-header and give "
                               "columns by index (1 = first column)")
        rows, lines = rows[1:], lines[1:]
        names, units = [], []
        for j, h in enumerate(head):
            base, unit = _split_unit(h)
            names.append(h or f"column {j + 1}")
            units.append(unit)
        seen: set[str] = set()
        for n in names:
            if n in seen:
                raise DatasetError(f"{p.name} line {numbered[0][0]}: column name {n!r} "
                                   "appears twice; rename one or give columns by index")
            seen.add(n)
    else:
        width = max(len(r) for r in rows)
        names, units = [f"column {j + 1}" for j in range(width)], [None] * width
    if not rows:
        raise DatasetError(f"{p.name}: no data rows after the header")
    delim_name = {",": "comma", ";": "semicolon", "\t": "tab"}.get(delim or "", "whitespace")
    for r, ln in zip(rows, lines):
        if len(r) > len(names):
            raise DatasetError(f"{p.name} line {ln}: {len(r)} fields, the header has "
                               f"{len(names)} (delimiter {delim_name}; choose another with "
                               "--delimiter)")
    heads = [h or None for h in head] + [None] * (len(names) - len(head)) if options.header \
        else [None] * len(names)
    return Table(p.name, names, units, len(rows), lines=lines, _cells=rows,
                 decimal_comma=options.decimal_comma, header=options.header, heads=heads)


def _read_mat(p: Path) -> Table:
    from scipy.io import loadmat

    try:
        read_input(p, p.name)  # regular file, size limit
        data = loadmat(str(p), squeeze_me=False)
    except FileNotFoundError:
        raise DatasetError(f"{p}: no such file") from None
    except NotImplementedError:
        raise DatasetError(f"{p.name}: MATLAB v7.3 (HDF5) files cannot be read by "
                           "scipy.io.loadmat; save with save(..., '-v7')") from None
    except Exception as exc:  # MatReadError, ValueError, struct.error, ...: unreadable
        raise DatasetError(f"{p.name}: not a readable MATLAB file ({exc})") from None
    variables = {k: v for k, v in data.items() if not k.startswith("__")}
    arrays: dict[str, np.ndarray] = {}
    for k, v in variables.items():
        if isinstance(v, np.ndarray) and v.dtype.kind in "biuf" and v.size:
            arrays[k] = np.asarray(v, dtype=float)
    if not arrays:
        raise DatasetError(f"{p.name}: no numeric variables (found: "
                           f"{', '.join(variables) or 'none'})")
    return Table(p.name, [], [], 0, _arrays=[], scalars=arrays)


def _mat_columns(t: Table, time_var: Optional[str]) -> None:
    """Lay out the numeric variables of a ``.mat`` table as columns of the time vector's size."""
    arrays = t.scalars
    if time_var is None:
        time_var = next((n for n in arrays if _split_unit(n, "time")[0].lower() in _TIME_NAMES),
                        None)
        if time_var is None:
            raise DatasetError(f"{t.source}: no variable 'time' or 't'; name the time vector "
                               f"with --time-column (variables: {', '.join(arrays)})")
    if time_var not in arrays:
        raise DatasetError(f"{t.source}: no numeric variable {time_var!r} for the time "
                           f"(variables: {', '.join(arrays)})")
    tv = arrays[time_var]
    if tv.ndim > 2 or min(tv.shape) != 1:
        raise DatasetError(f"{t.source}: variable {time_var!r} is a {'x'.join(map(str, tv.shape))}"
                           " array; the time must be a vector")
    n = tv.size
    names, cols, groups, rest = [time_var], [tv.ravel()], {time_var: [0]}, {}
    heads = [time_var]
    for k, v in arrays.items():
        if k == time_var:
            continue
        if v.ndim == 2 and min(v.shape) == 1 and v.size == n:
            groups[k] = [len(cols)]
            names.append(k)
            cols.append(v.ravel())
            heads.append(k)
        elif v.ndim == 2 and n in v.shape:
            m = v if v.shape[0] == n else v.T
            groups[k] = list(range(len(cols), len(cols) + m.shape[1]))
            for c in range(m.shape[1]):
                names.append(f"{k}_{c + 1}")
                cols.append(m[:, c])
                heads.append(k)
        else:
            rest[k] = v
    t.names, t.n_rows, t._arrays, t.groups, t.scalars, t.heads = (
        names, n, cols, groups, rest, heads)
    t.units = [_split_unit(h)[1] for h in heads]


def _resolve(t: Table, spec: Column, option: str) -> list[int]:
    """Column indices named by ``spec`` (a matrix variable of a ``.mat`` file names several)."""
    s = str(spec).strip()
    if t.groups and s in t.groups:
        return list(t.groups[s])
    if s in t.names:
        return [t.names.index(s)]
    lower = [n.lower() for n in t.names]
    if s.lower() in lower and lower.count(s.lower()) == 1:
        return [lower.index(s.lower())]
    bases = [_split_unit(n)[0].lower() for n in t.names]
    if s.lower() in bases and bases.count(s.lower()) == 1:
        return [bases.index(s.lower())]
    if s.isdigit() and not t.groups:
        j = int(s)
        if j < 1:
            raise DatasetError(f"{option} {s}: column indices start at 1 (the first column)")
        if j > len(t.names):
            raise DatasetError(f"{t.source}: {option} {s}: the file has only {len(t.names)} "
                               "columns")
        return [j - 1]
    if t._arrays is not None and s in t.scalars:  # a numeric variable of another size
        v = t.scalars[s]
        tv = t.names[0]
        shape = "x".join(map(str, v.shape))
        raise DatasetError(f"{t.source}: variable {s!r} for {option} is a {shape} array, but "
                           f"the time vector {tv!r} has {t.n_rows} values; a force (or "
                           "length) variable needs one value per time, a matrix one row or "
                           "column per time")
    what = "variable" if t._arrays is not None else "column"
    known = list(t.groups) if t.groups else t.names
    raise DatasetError(f"{t.source}: no {what} {s!r} for {option} ({what}s: "
                       f"{', '.join(repr(n) for n in known)})")


def _unit(t: Table, j: Optional[int], given: Optional[str], quantity: str,
          option: str) -> tuple[str, tuple[int, int], str]:
    """(unit, (mul, div), where it came from) of a column.

    The unit text of the header (``time (ms)``, ``time_ms``) is never dropped: a unit of
    ``quantity`` is used (and must agree with ``given``); anything else in brackets is refused
    unless ``given`` names the unit and the text does not look like a unit (``(ch1)``)."""
    allowed = UNITS[quantity]
    source = t.heads[j] if j is not None and j < len(t.heads) else None
    text = _split_unit(source, quantity)[1] if source else None
    head = canonical_unit(text, quantity)
    where = f"{t.source}, {t.label(j)}" if j is not None else t.source
    if given is not None:
        given_c = canonical_unit(given, quantity)
        if given_c is None:
            raise DatasetError(f"{option} {given!r}: expected one of {_unit_names(quantity)}")
        if text is not None and head != given_c and (head is not None
                                                     or _UNIT_LIKE.match(text)):
            raise DatasetError(f"{where}: the header says {text!r} but {option} is {given!r}; "
                               "correct one of them")
        if text is not None and head is None:
            return given_c, allowed[given_c], f"{option}; header text {text!r} is not a unit"
        return given_c, allowed[given_c], option
    if head is not None:
        return head, allowed[head], "header"
    if text is not None:
        raise DatasetError(f"{where}: unit {text!r} in the header is not a {quantity} unit "
                           f"musclebench reads ({_unit_names(quantity)}){_unit_hint(text)}; "
                           f"if the column is in one of them, give it with {option}")
    si = next(iter(allowed))
    return si, allowed[si], "default"


def _unit_hint(text: str) -> str:
    """What to do about a unit musclebench does not read."""
    if re.fullmatch(r"k?gf?", text):
        return " (if it is gram-force: 1 gf = 9.80665 mN; convert the column to mN or N first)"
    if re.fullmatch(r"[m\u00b5\u03bcu]?V", text):
        return " (a transducer voltage: convert it to force with its calibration first)"
    if re.search(_RELATIVE, text, re.IGNORECASE):
        return " (a relative force: musclebench fits absolute forces)"
    return ""


def _convert(x: np.ndarray, factor: tuple[int, int]) -> np.ndarray:
    mul, div = factor
    out = np.asarray(x, dtype=float)
    if mul != 1:
        out = out * mul
    if div != 1:
        out = out / div
    return out


# -- trials ------------------------------------------------------------------------------------
@dataclass
class _Raw:
    """A trial before its length and id are settled."""

    id: Optional[str]
    origin: str
    file: str
    name: str
    time: np.ndarray
    force: np.ndarray
    l_mtc: Optional[float] = None


def _safe_id(text: str) -> str:
    s = re.sub(r'[,"\r\n\t]', "_", str(text)).strip()
    return s


def _series(t: Table, rows: np.ndarray, time: np.ndarray, force: np.ndarray, origin: str,
            tcol: int, fcol: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Time and force of the given rows, empty force cells dropped, checked (source lines)."""
    tt, ff = time[rows], force[rows]
    missing_f = np.isnan(ff)
    bad_t = np.isnan(tt) & ~missing_f
    if bad_t.any():
        i = int(rows[np.argmax(bad_t)])
        raise DatasetError(f"{t.where(i)}, {t.label(tcol)}: empty or NaN time where "
                           f"{t.label(fcol)} has a value")
    keep = ~missing_f
    rows, tt, ff = rows[keep], tt[keep], ff[keep]
    for arr, j, what in ((tt, tcol, "time"), (ff, fcol, "force")):
        inf = ~np.isfinite(arr)
        if inf.any():
            i = int(rows[np.argmax(inf)])
            raise DatasetError(f"{t.where(i)}, {t.label(j)}: {what} is infinite")
    if tt.size == 0:
        raise DatasetError(f"{origin}: no values")
    neg = tt < 0
    if neg.any():
        i = int(rows[np.argmax(neg)])
        raise DatasetError(f"{t.where(i)}, {t.label(tcol)}: time {float(tt[np.argmax(neg)])!r}"
                           " s is negative (dataset times start at 0 s; shift the times so the "
                           "recording starts at 0)")
    step = np.diff(tt)
    if (step <= 0).any():
        k = int(np.argmax(step <= 0))
        i, i0 = int(rows[k + 1]), int(rows[k])
        what = "repeats" if step[k] == 0 else "goes back from"
        raise DatasetError(f"{t.where(i)}, {t.label(tcol)}: time {what} "
                           f"{float(tt[k])!r} s ({t.where(i0)}); times must increase within "
                           f"{origin}")
    return tt, ff, int(missing_f.sum())


def read_trials(sources: Sequence[PathLike], options: TableOptions = TableOptions()
                ) -> tuple[list[Trial], list[str], dict[str, str]]:
    """Read the trials of every source file, converted to s, N, m.

    Parameters
    ----------
    sources
        Text tables (``.csv``, ``.txt``, ``.tsv``, ...) and ``.mat`` files, in order.
    options
        Columns, units and reading options (:class:`TableOptions`).

    Returns
    -------
    trials
        In file order, then column order (wide) or order of first appearance (long).
    actions
        Human-readable lines, one per file and decision (units, columns, dropped cells).
    origin
        Trial id → ``"file, column 'x'"`` (for messages and the provenance).

    Raises
    ------
    DatasetError
        Naming the file and the column, line or option of the first problem found.
    """
    if not sources:
        raise DatasetError("no source files (give one or more with --from FILE ...)")
    long = options.trial_column is not None or options.length_column is not None
    raws: list[_Raw] = []
    actions: list[str] = []
    for src in sources:
        t = read_table(src, options)
        if t._arrays is not None:
            _mat_columns(t, None if options.time_column is None else str(options.time_column))
        raws += _file_trials(t, options, long, actions)
    _assign_lengths(raws, options, long)
    if options.lengths is not None:
        actions.append(f"MTC lengths from --lengths in {options.length_unit or 'm'}: "
                       + ", ".join(f"{v:g}" for v in options.lengths))
    _assign_ids(raws, options, len(sources))
    trials, origin = [], {}
    for r in raws:
        trials.append(Trial(r.id, float(r.l_mtc), r.time, r.force))
        origin[r.id] = r.origin
    return trials, actions, origin


def _file_trials(t: Table, o: TableOptions, long: bool, actions: list[str]) -> list[_Raw]:
    mat = t._arrays is not None
    if o.time_column is not None:
        tcol = _resolve(t, o.time_column, "--time-column")
    else:
        bases = [_split_unit(n)[0].lower() for n in t.names]
        tcol = [next((j for j, b in enumerate(bases) if b in _TIME_NAMES), 0)]
    if len(tcol) != 1:
        raise DatasetError(f"{t.source}: --time-column {o.time_column!r} names {len(tcol)} "
                           "columns; the time is one column")
    tc = tcol[0]
    trial_c = _one(t, o.trial_column, "--trial-column")
    length_c: Optional[int] = None
    file_lengths: Optional[np.ndarray] = None
    if o.length_column is not None:
        if mat and str(o.length_column) in t.scalars:
            file_lengths = t.scalars[str(o.length_column)].ravel()
        else:
            length_c = _one(t, o.length_column, "--length-column")
    roles = [("time", tc), ("trial", trial_c), ("length", length_c)]
    given = [(r, c) for r, c in roles if c is not None]
    for i, (r1, c1) in enumerate(given):
        for r2, c2 in given[i + 1:]:
            if c1 == c2:
                raise DatasetError(f"{t.source}: {t.label(c1)} is given as the {r1} and the "
                                   f"{r2} column")
    used = {c for _, c in given}
    if o.force_columns:
        fcols: list[int] = []
        for spec in o.force_columns:
            fcols += _resolve(t, spec, "--force-columns")
    else:
        fcols = [j for j in range(len(t.names)) if j not in used]
        if not mat:  # skip columns with no numbers at all (a comment column)
            fcols = [j for j in fcols if any(c for c in t.text(j))]
    if not fcols:
        other = [f"{k!r} ({'x'.join(map(str, v.shape))})" for k, v in t.scalars.items()
                 if v.size > 1] if mat else []
        if other:  # vectors of another length than the time: say so, not "no force"
            raise DatasetError(f"{t.source}: no force variable with one value per time (the "
                               f"time vector {t.names[tc]!r} has {t.n_rows} values; other "
                               f"variables: {', '.join(other)})")
        raise DatasetError(f"{t.source}: no force column (columns: "
                           f"{', '.join(repr(n) for n in t.names)}); name it with "
                           "--force-columns")
    for j in fcols:
        if j in used:
            raise DatasetError(f"{t.source}: {t.label(j)} is given as a force column and as "
                               "the time, trial or length column")
    t_unit, t_fac, t_from = _unit(t, tc, o.time_unit, "time", "--time-unit")
    f_units = [_unit(t, j, o.force_unit, "force", "--force-unit") for j in fcols]
    time = _convert(t.numeric(tc), t_fac)
    kind = "long" if long else "wide"
    desc = (f"{t.source}: {kind} layout, time {t.label(tc)} in {t_unit} ({t_from})")
    out: list[_Raw] = []
    if long and (file_lengths is None or length_c is not None or trial_c is not None):
        if len(fcols) != 1:
            raise DatasetError(f"{t.source}: long layout (a trial or length column) needs "
                               f"exactly one force column, found {len(fcols)} ("
                               f"{', '.join(t.names[j] for j in fcols)}); name it with "
                               "--force-columns")
        fc = fcols[0]
        force = _convert(t.numeric(fc), f_units[0][1])
        keys: list[str]
        if trial_c is not None:
            keys = t.text(trial_c)
        lengths_col = None
        if length_c is not None:
            l_unit, l_fac, l_from = _unit(t, length_c, o.length_unit, "length",
                                          "--length-unit")
            lengths_col = _convert(t.numeric(length_c), l_fac)
            if trial_c is None:
                keys = [_num_text(x) if not math.isnan(x) else "" for x in
                        t.numeric(length_c)]
            desc += f", length {t.label(length_c)} in {l_unit} ({l_from})"
        desc += f", force {t.label(fc)} in {f_units[0][0]} ({f_units[0][2]})"
        if trial_c is not None:
            desc += f", trials by {t.label(trial_c)}"
        groups: dict[str, list[int]] = {}
        for i, k in enumerate(keys):
            if not k:
                if not math.isnan(force[i]):
                    col = trial_c if trial_c is not None else length_c
                    raise DatasetError(f"{t.where(i)}, {t.label(col)}: empty "
                                       f"{'trial id' if trial_c is not None else 'length'}")
                continue
            groups.setdefault(k, []).append(i)
        n_drop = 0
        for k, idx in groups.items():
            rows = np.array(idx)
            key_col = t.label(trial_c if trial_c is not None else length_c)
            origin = f"{t.source}, {key_col} = {k}"
            tt, ff, dropped = _series(t, rows, time, force, origin, tc, fc)
            n_drop += dropped
            l_val = None
            if lengths_col is not None:
                lv = lengths_col[rows]
                if np.isnan(lv).any() or not np.all(lv == lv[0]):
                    bad = int(rows[np.argmax(np.isnan(lv) | (lv != lv[0]))])
                    raise DatasetError(
                        f"{t.where(bad)}, {t.label(length_c)}: length differs from the one "
                        f"on {t.where(int(rows[0])).split(' ', 1)[1]} within {origin}; the MTC "
                        "length must be constant within a trial (give nominal lengths with "
                        "--lengths instead)")
                l_val = float(lv[0])
            tid = _safe_id(k) if trial_c is not None else None
            if trial_c is None:
                mm = l_val * 1000
                tid = f"l{mm:.6g}mm"
            out.append(_Raw(tid, origin, t.source, k, tt, ff, l_val))
        desc += f": {len(out)} trial(s)"
        if n_drop:
            desc += f"; {n_drop} empty force cell(s) skipped"
        actions.append(desc)
        return out
    # wide
    if file_lengths is not None:
        l_unit, l_fac, _ = _unit(t, None, o.length_unit, "length", "--length-unit")
        fl = _convert(file_lengths, l_fac)
        if fl.size not in (1, len(fcols)):
            raise DatasetError(f"{t.source}: variable {o.length_column!r} holds {fl.size} "
                               f"values for {len(fcols)} force columns (one, or one per "
                               "force column)")
        fl = np.broadcast_to(fl, (len(fcols),)) if fl.size == 1 else fl
        desc += f", lengths from variable {o.length_column!r} in {l_unit}"
    n_drop = 0
    for k, (j, fu) in enumerate(zip(fcols, f_units)):
        force = _convert(t.numeric(j), fu[1])
        origin = f"{t.source}, {t.label(j)}"
        tt, ff, dropped = _series(t, np.arange(t.n_rows), time, force, origin, tc, j)
        n_drop += dropped
        l_val = float(fl[k]) if file_lengths is not None else None
        name = _split_unit(t.names[j], "force")[0] or t.names[j]
        out.append(_Raw(None, origin, t.source, name, tt, ff, l_val))
    units_used = sorted({f"{fu[0]} ({fu[2]})" for fu in f_units})
    desc += (f", force {', '.join(t.names[j] for j in fcols)} in {', '.join(units_used)}: "
             f"{len(out)} trial(s)")
    if n_drop:
        desc += f"; {n_drop} empty force cell(s) skipped (columns of different lengths)"
    actions.append(desc)
    return out


def _one(t: Table, spec: Optional[Column], option: str) -> Optional[int]:
    if spec is None:
        return None
    cols = _resolve(t, spec, option)
    if len(cols) != 1:
        raise DatasetError(f"{t.source}: {option} {spec!r} names {len(cols)} columns; expected "
                           "one")
    return cols[0]


def _assign_lengths(raws: list[_Raw], o: TableOptions, long: bool) -> None:
    if o.lengths is not None:
        if any(r.l_mtc is not None for r in raws):
            raise DatasetError("--lengths and --length-column both give the MTC lengths; "
                               "use one of them")
        if len(o.lengths) != len(raws):
            where = "; ".join(r.origin for r in raws)
            raise DatasetError(f"--lengths: {len(o.lengths)} value(s) for {len(raws)} "
                               f"trial(s) ({where}); give one length per trial, in this order")
        unit = canonical_unit(o.length_unit or "m", "length")
        if unit is None:
            raise DatasetError(f"--length-unit {o.length_unit!r}: expected one of "
                               f"{_unit_names('length')}")
        for r, v in zip(raws, o.lengths):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise DatasetError(f"--lengths: {v!r} is not a positive number")
            r.l_mtc = float(_convert(np.array([v], float), UNITS["length"][unit])[0])
        return
    missing = [r.origin for r in raws if r.l_mtc is None]
    if missing:
        raise DatasetError(f"no MTC length for {missing[0]}"
                           + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
                           + ": give one per trial with --lengths (in --length-unit) or a "
                           "length column with --length-column")


def _assign_ids(raws: list[_Raw], o: TableOptions, n_files: int) -> None:
    if o.trial_ids is not None:
        if len(o.trial_ids) != len(raws):
            raise DatasetError(f"--trial-ids: {len(o.trial_ids)} id(s) for {len(raws)} "
                               "trial(s); give one per trial")
        for r, i in zip(raws, o.trial_ids):
            r.id = str(i)
    else:
        per_file: dict[str, int] = {}
        for r in raws:
            per_file[r.file] = per_file.get(r.file, 0) + 1
        for r in raws:
            if r.id is not None:
                continue
            stem = Path(r.file).stem
            if per_file[r.file] == 1 and n_files > 1:
                r.id = _safe_id(stem)
            elif n_files == 1:
                r.id = _safe_id(r.name)
            else:
                r.id = _safe_id(f"{stem}-{r.name}")
    seen: dict[str, str] = {}
    for r in raws:
        if not r.id or r.id != r.id.strip() or any(c in r.id for c in ',"\n\r'):
            raise DatasetError(f"--trial-ids: {r.id!r} ({r.origin}) must be non-empty, "
                               "without commas, quotes, line breaks or surrounding spaces")
        if r.id in seen:
            raise DatasetError(f"trial id {r.id!r} is used by {seen[r.id]} and by {r.origin}; "
                               "give distinct ids with --trial-ids")
        seen[r.id] = r.origin


# -- metadata ----------------------------------------------------------------------------------
#: The commented metadata template written by ``musclebench datasets new --template FILE``.
TEMPLATE = '''\
# musclebench dataset metadata: fill in, then
#   musclebench datasets new DEST --from FILE ... --metadata THIS_FILE
# Options given on the command line override the values here. The fields are those of
# dataset.toml (docs/datasets.md); units, format and the sample data come from the source
# files and the unit options. Lines starting with # are comments.

# REQUIRED: a short identifier of the dataset (e.g. "rat-edl-2024-03")
name = ""
# REQUIRED: what the data are: animal, preparation, how many trials at which lengths, sampling
description = ""
# REQUIRED: whom to cite for the data (paper, lab, or "unpublished, <lab>, <year>")
citation = ""
# REQUIRED: e.g. "rat"
species = ""
# REQUIRED: e.g. "extensor digitorum longus (EDL)"
muscle = ""
# true only if the data were simulated, not measured
synthetic = false

# optional: the licence of the data, or that there is none
# licence = "CC-BY-4.0"

# optional: where the data came from and what was done to them (filtering, offset removal).
# musclebench appends what `datasets new` did (files, columns, unit conversions).
# provenance = ""

# optional: a registered parameter preset giving start values (`musclebench plugins` lists
# them), e.g. "piglet" or "cat-soleus"
# preset = "piglet"

[protocol]
# REQUIRED: nominal stimulation on and off, in SECONDS (whatever --time-unit the files use)
# t_on = 0.1
# t_off = 1.1
# optional: end of the trials in seconds (default: the last sample time)
# t_end = 1.5

[fixed_parameters]
# optional: parameters held fixed when fitting, qualified names, quoted (`musclebench plugins`
# lists every parameter with its unit and bounds), e.g.
# "ce.F_max" = 30.0
# "series.l_SEE0" = 0.045

[fit_bounds]
# optional: narrower fit ranges, e.g. physiological ones
# "ce.A_rel0" = [0.1, 0.5]

[notes]
# optional: a remark per trial id, e.g.
# h085 = "starts after the rise began"
'''


def write_template(path: PathLike, overwrite: bool = False) -> Path:
    """Write :data:`TEMPLATE` to ``path`` (atomically; an existing file only if ``overwrite``).

    Raises
    ------
    DatasetError
        If ``path`` exists and ``overwrite`` is false, or is a directory.
    """
    from ..files import atomic_write

    p = Path(path)
    if p.is_dir():
        raise DatasetError(f"--template {p}: is a directory; expected a file name")
    if p.exists() and not overwrite:
        raise DatasetError(f"--template {p}: exists; pass --force to overwrite it")
    atomic_write(p, TEMPLATE)
    return p


def read_metadata(path: PathLike) -> dict[str, Any]:
    """Read a metadata TOML (the filled-in :data:`TEMPLATE`).

    Empty strings count as not given. Unknown fields are errors naming the file and field.

    Raises
    ------
    DatasetError
        Malformed TOML or unknown fields, naming the file.
    """
    p = Path(path)
    try:
        raw = read_input(p, p.name)
    except FileNotFoundError:
        raise DatasetError(f"--metadata {p}: no such file") from None
    except (ValueError, OSError) as exc:
        raise DatasetError(f"--metadata {p}: {exc}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise DatasetError(f"{p.name}: not UTF-8 text ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise DatasetError(f"{p.name}: malformed TOML: {exc}") from None
    unknown = [k for k in data if k not in METADATA_FIELDS]
    if unknown:
        hint = (" (units are options: --time-unit, --force-unit, --length-unit)"
                if "units" in unknown else "")
        raise DatasetError(f"{p.name}: unknown field {unknown[0]!r}{hint} (fields: "
                           f"{', '.join(METADATA_FIELDS)})")
    out: dict[str, Any] = {}
    for k, v in data.items():
        if isinstance(v, str) and not v.strip():
            continue
        if isinstance(v, dict):
            v = {kk: vv for kk, vv in v.items() if not (isinstance(vv, str) and not vv.strip())}
        out[k] = v
    return out


def merge_metadata(base: Optional[Mapping[str, Any]], overrides: Mapping[str, Any]
                   ) -> dict[str, Any]:
    """``base`` with ``overrides`` on top (``None`` values ignored; tables merged key by key)."""
    out: dict[str, Any] = {k: (dict(v) if isinstance(v, Mapping) else v)
                           for k, v in (base or {}).items()}
    for k, v in overrides.items():
        if v is None:
            continue
        if isinstance(v, Mapping):
            out.setdefault(k, {})
            if not isinstance(out[k], dict):
                out[k] = {}
            out[k].update({kk: vv for kk, vv in v.items() if vv is not None})
        else:
            out[k] = v
    return out


def _missing(meta: Mapping[str, Any]) -> list[str]:
    out = []
    for fld in REQUIRED:
        head, _, sub = fld.partition(".")
        v = meta.get(head)
        if sub:
            v = v.get(sub) if isinstance(v, Mapping) else None
        if v is None or (isinstance(v, str) and not v.strip()):
            out.append(fld)
    return out


# -- the dataset ------------------------------------------------------------------------------
def _dest_state(dest: Path, overwrite: bool) -> Optional[Path]:
    """Check the destination; return it if an existing dataset is to be replaced."""
    if dest.exists() or dest.is_symlink():
        if not dest.is_dir():
            raise DatasetError(f"DEST {dest}: exists and is not a directory")
        entries = [e.name for e in dest.iterdir()]
        if not entries:
            return None
        if not overwrite:
            raise DatasetError(f"DEST {dest}: exists and is not empty; pass --force to replace "
                               "the dataset there")
        other = [e for e in entries if e not in (TOML_NAME, CSV_NAME)]
        if other:
            raise DatasetError(f"DEST {dest}: holds {other[0]!r}, not only {TOML_NAME} and "
                               f"{CSV_NAME}; --force replaces a dataset directory only")
        return dest
    return None


def new_dataset(sources: Sequence[PathLike], dest: PathLike,
                metadata: Optional[Mapping[str, Any]] = None,
                options: TableOptions = TableOptions(), *, overwrite: bool = False,
                metadata_source: Optional[str] = None) -> ImportReport:
    """Make a dataset directory from lab-style tables or ``.mat`` files.

    Parameters
    ----------
    sources
        Source files (text tables and/or ``.mat``), read with :func:`read_trials`.
    dest
        Dataset directory to write. It must not exist or be empty, unless ``overwrite``, which
        replaces an existing dataset directory (one holding only ``dataset.toml`` and
        ``trials.csv``).
    metadata
        ``dataset.toml`` fields: ``name``, ``description``, ``citation``, ``species``,
        ``muscle``, ``protocol = {t_on, t_off[, t_end]}`` (required; times in s) and optionally
        ``synthetic`` (default false), ``licence``, ``provenance`` (musclebench appends what it
        did), ``preset``, ``fixed_parameters``, ``fit_bounds``, ``notes``. ``protocol.t_end``
        defaults to the last sample time.
    options
        Columns, units and reading options.
    overwrite
        Replace an existing dataset at ``dest``.
    metadata_source
        Name of the metadata file, for messages.

    Returns
    -------
    ImportReport
        The dataset as loaded back from ``dest``, the actions taken and points per trial.

    Raises
    ------
    DatasetError
        Naming the file and column or field of every problem; nothing is written then.

    Examples
    --------
    >>> new_dataset(["ice.csv"], "out/mine", {"name": "mine", ...},
    ...             TableOptions(lengths=[52.3, 56.0], length_unit="mm", force_unit="mN",
    ...                          time_unit="ms"))            # doctest: +SKIP
    """
    out = Path(dest)
    replace = _dest_state(out, overwrite)
    trials, actions, origin = read_trials(sources, options)
    meta = dict(metadata or {})
    where = f"metadata ({metadata_source} and options)" if metadata_source else "metadata"
    unknown = [k for k in meta if k not in METADATA_FIELDS]
    if unknown:
        raise DatasetError(f"{where}: unknown field {unknown[0]!r} (fields: "
                           f"{', '.join(METADATA_FIELDS)})")
    missing = _missing(meta)
    if missing:
        src = f" or set it in {metadata_source}" if metadata_source else \
            " or give --metadata FILE (datasets new --template FILE writes one to fill in)"
        raise DatasetError([f"{where}: missing required field '{m}': pass {REQUIRED[m]}{src}"
                            for m in missing])
    protocol = dict(meta["protocol"])
    t_last = max(float(tr.time[-1]) for tr in trials)
    if protocol.get("t_end") is None:
        protocol["t_end"] = t_last
        actions.append(f"protocol.t_end = {t_last!r} s: the last sample time (not given)")
    meta["protocol"] = protocol
    meta.setdefault("synthetic", False)
    meta["units"] = {"time": "s", "force": "N", "length": "m"}
    sums = []
    for s in sources:
        try:
            sums.append(f"{Path(s).name} (sha256 {sha256_file(Path(s))[:16]}…)")
        except OSError:
            sums.append(Path(s).name)
    made = (f"Made by musclebench {__version__} (musclebench datasets new) from: "
            + ", ".join(sums) + ". " + " ".join(a.rstrip(".") + "." for a in actions)
            + " Converted to s, N, m; no resampling, no filtering.")
    meta["provenance"] = (str(meta["provenance"]).rstrip() + " " + made) \
        if meta.get("provenance") else made
    for k, v in list(meta.items()):
        if isinstance(v, Mapping):
            meta[k] = {kk: (float(vv) if isinstance(vv, int) and not isinstance(vv, bool)
                            and k in ("protocol", "fixed_parameters") else vv)
                       for kk, vv in v.items()}
    ok, problems = metadata_problems(meta, where)
    if ok is None:
        raise DatasetError([p + ("; --t-on, --t-off and --t-end are in seconds"
                                 if "field 'protocol" in p else "") for p in problems])

    parent = out.parent
    created: list[Path] = []
    anc = parent
    while not anc.exists():
        created.append(anc)
        anc = anc.parent
    tmp: Optional[Path] = None
    old: Optional[Path] = None
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}.new-"))
        from ..files import current_umask

        os.chmod(tmp, 0o777 & ~current_umask())
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", DatasetWarning)
            try:
                ds = write_dataset((meta, trials), tmp)
                require_consistent(ds, path=out)  # names, preset, forces against the model
                for w in unfitted_ranges(ds.metadata):
                    warnings.warn(f"dataset {out}: {w}", DatasetWarning, stacklevel=2)
            except DatasetError as exc:
                raise DatasetError([_with_origin(p, origin) for p in exc.problems],
                                   out) from None
        if replace is not None:
            old = Path(tempfile.mkdtemp(dir=parent, prefix=f".{out.name}.old-"))
            os.rename(out, old / "dataset")
        elif out.is_dir():
            os.rmdir(out)  # empty: checked above
        os.rename(tmp, out)
        tmp = None
    except OSError as exc:
        if old is not None and not out.exists():
            os.rename(old / "dataset", out)
        raise DatasetError(f"DEST {out}: cannot write: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
            for c in created:
                try:
                    c.rmdir()
                except OSError:
                    break
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    for w in caught:
        msg = str(w.message).replace(str(ds.path), str(out))
        warnings.warn(_with_origin(msg, origin), DatasetWarning, stacklevel=2)
    from .dataset import load_dataset

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DatasetWarning)  # already passed on above
        final = load_dataset(out)
    counts = {tr.id: {"kept": tr.n_points} for tr in final.trials}
    actions.append(f"wrote {len(final)} trials, {final.n_points} points to {out}")
    actions += [f"  {tr.id}: {origin[tr.id]}, l_mtc = {tr.l_mtc * 1000:.6g} mm, "
                f"{tr.n_points} points, t {tr.time[0]:.6g}..{tr.time[-1]:.6g} s, "
                f"peak {tr.peak_force:.6g} N" for tr in final.trials]
    return ImportReport(final, actions, counts)


#: Hints appended to the loader's unit-related problems (phrase in the message → hint).
_HINTS = {"lengths are in metres": "give --length-unit mm (or cm) if the source is not in m",
          "forces must be in newtons": "give --force-unit mN if the source is in mN",
          "forces are in newtons": "give --force-unit mN or kN if the source is not in N",
          "are the times in ms": "--t-on/--t-off/--t-end are in s; give --time-unit ms "
                                 "(or us) if the source times are not in s"}
_LOADER_PREFIX = re.compile(r"^(?:dataset [^:]*: )?trials\.csv(?: line \d+)?: ")


def _with_origin(problem: str, origin: Mapping[str, str]) -> str:
    """A loader problem in the terms of the sources: no reference to lines of the written
    ``trials.csv``, the source of the trials it names appended, a hint for unit mistakes."""
    problem = _LOADER_PREFIX.sub("", problem).replace(f"{TOML_NAME} field", "metadata field")
    problem = re.sub(r" \(lines \d+-\d+\)", "", problem)  # lines of the written trials.csv
    for phrase, hint in _HINTS.items():
        if phrase in problem:
            problem += f"; {hint}"
    found = [f"{tid!r} = {src}" for tid, src in origin.items() if f"{tid!r}" in problem]
    if not found:
        return problem
    return problem + " [trial " + "; ".join(found) + "]"
