"""Datasets of isometric contraction experiments: :class:`Trial`, :class:`Dataset`, load and write.

>>> ds = load_dataset("datasets/piglet")           # doctest: +SKIP
>>> ds.name, len(ds.trials), ds.protocol            # doctest: +SKIP
('piglet-synthetic', 8, Protocol(t_on=0.1, t_off=1.1, t_end=1.5))

Loading validates both files and raises one :class:`~musclebench.errors.DatasetError` listing
every problem (file and line or field), never a traceback. The format is described in
``docs/datasets.md`` and :mod:`musclebench.data.schema`.
"""
from __future__ import annotations

import hashlib
import os
import re
import stat
import unicodedata
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional, Sequence, Union

import numpy as np

from ..errors import DatasetError, DatasetWarning
from .schema import CSV_NAME, TOML_NAME, DatasetMetadata, Truth, metadata_problems
from .tomlwriter import dumps as toml_dumps
from .trials_csv import ParsedTrial, parse_trials, render_trials

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser as the third-party package ``tomli``
    import tomli as tomllib  # type: ignore[no-redef]

PathLike = Union[str, os.PathLike]


def _frozen_array(x: Any) -> np.ndarray:
    a = np.array(x, dtype=float)  # a copy, so nobody else holds a writable view
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Trial:
    """One isometric contraction: a constant MTC length and the measured force over time.

    Attributes
    ----------
    id
        Trial identifier, unique within its dataset (e.g. ``"h100"``).
    l_mtc
        MTC length [m], constant during the trial.
    time
        Strictly increasing sample times [s] (read-only array; irregular spacing allowed).
    force
        MTC force at those times [N] (read-only array).
    """

    id: str
    l_mtc: float
    time: np.ndarray
    force: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "l_mtc", float(self.l_mtc))
        object.__setattr__(self, "time", _frozen_array(self.time))
        object.__setattr__(self, "force", _frozen_array(self.force))
        if self.time.shape != self.force.shape or self.time.ndim != 1:
            raise ValueError(f"trial {self.id!r}: time and force must be 1-D arrays of equal "
                             f"length, got shapes {self.time.shape} and {self.force.shape}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Trial):
            return NotImplemented
        return (self.id == other.id and self.l_mtc == other.l_mtc
                and np.array_equal(self.time, other.time)
                and np.array_equal(self.force, other.force))

    def __hash__(self) -> int:
        return hash((self.id, self.l_mtc, self.time.tobytes(), self.force.tobytes()))

    def __repr__(self) -> str:
        if self.time.size:
            span = f", t {self.time[0]:.4g}..{self.time[-1]:.4g} s"
        else:
            span = ""
        return f"Trial(id={self.id!r}, l_mtc={self.l_mtc!r}, {self.n_points} points{span})"

    @property
    def n_points(self) -> int:
        """Number of samples."""
        return int(self.time.size)

    @property
    def t_range(self) -> tuple[float, float]:
        """First and last sample time [s]."""
        return float(self.time[0]), float(self.time[-1])

    @property
    def peak_force(self) -> float:
        """Largest force [N]."""
        return float(np.max(self.force))


@dataclass(frozen=True, eq=False)
class Dataset:
    """A validated dataset: metadata and trials.

    Attributes
    ----------
    path
        Directory it was loaded from (``None`` if built in memory).
    metadata
        The validated contents of ``dataset.toml``.
    trials
        Trials in file order.
    """

    path: Optional[Path]
    metadata: DatasetMetadata
    trials: tuple[Trial, ...]
    _digest: Optional[str] = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "trials", tuple(self.trials))
        if self.path is not None:
            object.__setattr__(self, "path", Path(self.path))

    # -- convenience -------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.metadata.name

    @property
    def protocol(self):
        """The nominal protocol as a :class:`musclebench.simulate.Protocol`."""
        from ..protocol import Protocol

        p = self.metadata.protocol
        return Protocol(t_on=p.t_on, t_off=p.t_off, t_end=p.t_end)

    def trial_protocol(self, trial_id: str):
        """The nominal protocol of one trial (:class:`musclebench.simulate.Protocol`): its
        ``[trial_protocols]`` entry over the dataset's ``[protocol]``."""
        from ..protocol import Protocol

        p = self.metadata.trial_protocol(trial_id)
        return Protocol(t_on=p.t_on, t_off=p.t_off, t_end=p.t_end)

    @property
    def fixed_parameters(self) -> dict[str, float]:
        """Qualified parameter name → value held fixed when fitting (a copy)."""
        return dict(self.metadata.fixed_parameters)

    @property
    def fit_bounds(self) -> dict[str, tuple[float, float]]:
        """Narrower fit ranges from ``dataset.toml`` ``[fit_bounds]`` (name → (lower, upper))."""
        return {k: (float(v[0]), float(v[1])) for k, v in self.metadata.fit_bounds.items()}

    @property
    def preset(self) -> Optional[str]:
        """Name of the registered parameter preset giving start/default values."""
        return self.metadata.preset

    @property
    def truth(self) -> Optional[Truth]:
        """What generated the data (synthetic datasets only), else ``None``."""
        return self.metadata.truth

    @property
    def synthetic(self) -> bool:
        return self.metadata.synthetic

    @property
    def n_points(self) -> int:
        """Total number of samples over all trials."""
        return sum(t.n_points for t in self.trials)

    @property
    def trial_ids(self) -> tuple[str, ...]:
        return tuple(t.id for t in self.trials)

    def trial(self, trial_id: str) -> Trial:
        """The trial with this id (:class:`DatasetError` naming the ids if unknown)."""
        for t in self.trials:
            if t.id == trial_id:
                return t
        raise DatasetError(f"no trial {trial_id!r} (trials: {', '.join(self.trial_ids)})",
                           self.path)

    def subset(self, trial_ids: Sequence[str]) -> "Dataset":
        """A dataset (in memory) with only the given trials, in the given order.

        Per-trial metadata (``notes``, ``truth.switching``) is restricted to those trials.
        """
        trials = tuple(self.trial(i) for i in trial_ids)
        keep = set(trial_ids)
        update: dict[str, Any] = {"notes": {k: v for k, v in self.metadata.notes.items()
                                            if k in keep}}
        if self.metadata.truth is not None:
            sw = {k: v for k, v in self.metadata.truth.switching.items() if k in keep}
            update["truth"] = self.metadata.truth.model_copy(update={"switching": sw})
        return Dataset(None, self.metadata.model_copy(update=update), trials)

    def __iter__(self) -> Iterator[Trial]:
        return iter(self.trials)

    def __len__(self) -> int:
        return len(self.trials)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Dataset):
            return NotImplemented
        return self.metadata == other.metadata and self.trials == other.trials

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (f"Dataset(name={self.name!r}, path={str(self.path) if self.path else None!r}, "
                f"{len(self.trials)} trials, {self.n_points} points, "
                f"synthetic={self.synthetic})")

    # -- serialisation -----------------------------------------------------------------------
    def to_files(self) -> dict[str, bytes]:
        """The bytes of ``dataset.toml`` and ``trials.csv`` for this dataset."""
        return render(self.metadata, self.trials)

    def sha256(self) -> str:
        """SHA-256 of the dataset files: ``dataset.toml`` bytes, one NUL byte, ``trials.csv`` bytes.

        For a loaded dataset these are the bytes read from disk; for one built in memory, the
        bytes :func:`write_dataset` would write.
        """
        if self._digest is not None:
            return self._digest
        files = self.to_files()
        return _digest(files[TOML_NAME], files[CSV_NAME])


def _digest(toml_bytes: bytes, csv_bytes: bytes) -> str:
    return hashlib.sha256(toml_bytes + b"\0" + csv_bytes).hexdigest()


def render(metadata: DatasetMetadata, trials: Sequence[Trial]) -> dict[str, bytes]:
    """Serialise metadata and trials to the bytes of the two dataset files."""
    toml_text = "# musclebench dataset metadata (format: docs/datasets.md)\n" + toml_dumps(
        metadata.to_toml_dict())
    csv_text = render_trials(ParsedTrial(t.id, t.l_mtc, t.time, t.force) for t in trials)
    return {TOML_NAME: toml_text.encode("utf-8"), CSV_NAME: csv_text.encode("utf-8")}


def _toml_problem(exc: tomllib.TOMLDecodeError) -> str:
    msg = str(exc)
    return f"{TOML_NAME}: malformed TOML: {msg}"


#: Largest accepted size of either dataset file [bytes] (a 1 kHz ICE is ~40 kB per second).
MAX_FILE_BYTES = 256 * 1024 * 1024


def read_input(path: PathLike, what: Optional[str] = None, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Devices (``/dev/zero``), FIFOs, sockets and directories are refused without being opened
    for reading (so nothing blocks or reads forever); symbolic links to regular files are fine.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        With a message naming the file, for anything else.
    """
    p = Path(path)
    what = what or str(p)
    st = os.stat(p)  # FileNotFoundError passes through
    if not stat.S_ISREG(st.st_mode):
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO (named pipe)"
                if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode)
                or stat.S_ISBLK(st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode)
                else "not a regular file")
        raise ValueError(f"{what}: is {kind}; expected a regular file")
    if st.st_size > limit:
        raise ValueError(f"{what}: {st.st_size:,} bytes is larger than the limit of "
                         f"{limit:,} bytes")
    fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{what}: larger than the limit of {limit:,} bytes")
    return data


_ID_KEY = re.compile(r"[^0-9a-zA-Z_]")


def _bad_chars(text: str) -> bool:
    return any(unicodedata.category(c) in ("Cc", "Cf", "Zl", "Zp") for c in text)


def _name_problems(meta: Optional[DatasetMetadata], ids: Sequence[str]) -> list[str]:
    """Names that would be unsafe on a terminal, or trial ids that collide as parameter names."""
    from ..files import printable

    problems = []
    if meta is not None and _bad_chars(meta.name):
        problems.append(f"{TOML_NAME} field 'name': {printable(meta.name)!r} contains control "
                        "characters (line breaks, NUL, escape sequences are not allowed)")
    seen: dict[str, str] = {}
    for tid in ids:
        if _bad_chars(tid):
            problems.append(f"{CSV_NAME}: trial id {printable(tid)!r} contains control "
                            "characters")
        key = _ID_KEY.sub("_", tid)
        if key in seen and seen[key] != tid:
            problems.append(f"{CSV_NAME}: trial ids {seen[key]!r} and {tid!r} differ only in "
                            f"punctuation; both become the parameter name 'switch.{key}' "
                            "(rename one of them)")
        seen.setdefault(key, tid)
    return problems


def validate_bytes(toml_bytes: bytes, csv_bytes: bytes, path: object = None,
                   warnings_out: Optional[list[str]] = None
                   ) -> tuple[DatasetMetadata, tuple[Trial, ...]]:
    """Check the contents of both files; raise :class:`DatasetError` with every problem.

    Implausible-but-possible findings (:mod:`musclebench.data.plausibility`) are appended to
    ``warnings_out`` when given.
    """
    problems: list[str] = []
    meta: Optional[DatasetMetadata] = None
    try:
        raw = tomllib.loads(toml_bytes.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        problems.append(f"{TOML_NAME}: not UTF-8 text ({exc})")
    except tomllib.TOMLDecodeError as exc:
        problems.append(_toml_problem(exc))
    except RecursionError:
        problems.append(f"{TOML_NAME}: malformed TOML: values nested too deeply")
    else:
        meta, mp = metadata_problems(raw)
        problems += mp
    try:
        text = csv_bytes.decode("utf-8-sig")  # tolerate a byte-order mark (spreadsheet export)
    except UnicodeDecodeError as exc:
        problems.append(f"{CSV_NAME}: not UTF-8 text ({exc})")
        parsed: list[ParsedTrial] = []
        ids: list[str] = []
    else:
        parsed, cp, ids = parse_trials(text)
        problems += cp
    if meta is not None:
        problems += _cross_problems(meta, parsed, ids)
    problems += _name_problems(meta, ids)
    if meta is not None and not problems:
        from .plausibility import check_plausibility

        errors, warns = check_plausibility(meta, parsed)
        problems += errors
        if warnings_out is not None:
            warnings_out += warns
    if problems or meta is None:
        raise DatasetError(problems or [f"{TOML_NAME}: invalid"], path)
    trials = tuple(Trial(p.id, p.l_mtc, p.time, p.force) for p in parsed)
    return meta, trials


def _cross_problems(meta: DatasetMetadata, parsed: Sequence[ParsedTrial],
                    all_ids: Sequence[str]) -> list[str]:
    """Consistency of metadata and trials."""
    problems = []
    ids = set(all_ids)
    for p in parsed:
        t_end = meta.trial_protocol(p.id).t_end
        field = f"trial_protocols.{p.id}" if p.id in meta.trial_protocols else "protocol"
        if p.time.size and p.time[-1] > t_end + 1e-12:
            problems.append(f"{CSV_NAME}: trial {p.id!r} ends at {float(p.time[-1])!r} s, after "
                            f"{TOML_NAME} field '{field}.t_end' = {t_end!r} s")
    for tid in meta.trial_protocols:
        if ids and tid not in ids:
            problems.append(f"{TOML_NAME} field 'trial_protocols.{tid}': no trial {tid!r} in "
                            f"{CSV_NAME}")
    for tid in meta.notes:
        if ids and tid not in ids:
            problems.append(f"{TOML_NAME} field 'notes.{tid}': no trial {tid!r} in {CSV_NAME}")
    if meta.truth is not None and meta.truth.switching and ids:
        for tid in meta.truth.switching:
            if tid not in ids:
                problems.append(f"{TOML_NAME} field 'truth.switching.{tid}': no trial {tid!r} "
                                f"in {CSV_NAME}")
    return problems


def load_dataset(path: PathLike) -> Dataset:
    """Load and validate a dataset directory (``dataset.toml`` + ``trials.csv``).

    Parameters
    ----------
    path
        The dataset directory (or its ``dataset.toml``).

    Raises
    ------
    DatasetError
        Listing every problem found, each naming its file and line or field.
    """
    p = Path(path)
    if p.name == TOML_NAME and p.is_file():
        p = p.parent
    if not p.exists():
        raise DatasetError([f"no such directory: {p}"], p)
    if not p.is_dir():
        raise DatasetError([f"{p} is not a dataset directory (expected a directory holding "
                            f"{TOML_NAME} and {CSV_NAME})"], p)
    problems, data = [], {}
    for name in (TOML_NAME, CSV_NAME):
        f = p / name
        try:
            data[name] = read_input(f, name)
        except FileNotFoundError:
            problems.append(f"{name}: missing file (a dataset directory holds {TOML_NAME} "
                            f"and {CSV_NAME})")
        except ValueError as exc:
            problems.append(str(exc))
        except OSError as exc:
            problems.append(f"{name}: cannot read: {exc}")
    if problems:
        raise DatasetError(problems, p)
    found: list[str] = []
    meta, trials = validate_bytes(data[TOML_NAME], data[CSV_NAME], p, warnings_out=found)
    for w in found:
        warnings.warn(f"dataset {p}: {w}", DatasetWarning, stacklevel=2)
    return Dataset(p, meta, trials, _digest=_digest(data[TOML_NAME], data[CSV_NAME]))


def write_dataset(dataset: Union[Dataset, tuple[Union[DatasetMetadata, Mapping[str, Any]],
                                                Sequence[Trial]]],
                  path: PathLike) -> Dataset:
    """Validate and write a dataset directory atomically (each file via ``atomic_write``).

    Parameters
    ----------
    dataset
        A :class:`Dataset`, or ``(metadata, trials)`` with metadata a :class:`DatasetMetadata`
        or a plain mapping of the ``dataset.toml`` fields.
    path
        Target directory (created if needed; the two files are replaced).

    Returns
    -------
    Dataset
        The dataset as loaded back from ``path``.

    Raises
    ------
    DatasetError
        If the content would not validate; nothing is written then.
    """
    from ..files import atomic_write

    if isinstance(dataset, Dataset):
        meta, trials = dataset.metadata, dataset.trials
    else:
        meta, trials = dataset
        if not isinstance(meta, DatasetMetadata):
            m, problems = metadata_problems(meta)
            if m is None:
                raise DatasetError(problems, path)
            meta = m
        trials = tuple(t if isinstance(t, Trial) else Trial(*t) for t in trials)
    try:
        files = render(meta, trials)
    except ValueError as exc:
        raise DatasetError([str(exc)], path) from None
    validate_bytes(files[TOML_NAME], files[CSV_NAME], path)  # never write what we cannot read
    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    for name in (TOML_NAME, CSV_NAME):
        atomic_write(out / name, files[name])
    return load_dataset(out)
