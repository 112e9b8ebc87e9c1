"""Validation of command-line options before any work is done.

:func:`check` is called by :func:`musclebench.cli.main` after argparse and before the command
runs. Every problem raises :class:`UsageError` (exit code 2) with a message that names the
option, so that a bad value never turns into a "failed" fit, a traceback after minutes of work,
or an unbounded allocation.

The limits (:data:`MAX_SAMPLES`, :data:`MAX_STARTS`, ...) are generous for real work and exist
only to stop requests that cannot finish on one machine.
"""
from __future__ import annotations

import math
import os
import re
from pathlib import Path
from typing import Any, Iterable, Optional

from ..errors import MusclebenchError

#: Largest number of output samples of one simulated ICE (``t_end / dt + 1``).
MAX_SAMPLES = 2_000_000
#: Largest multi-start size of ``compare --starts``.
MAX_STARTS = 1000
#: Largest ``--max-nfev`` (evaluations per start).
MAX_NFEV = 100_000
#: Largest local worker count of ``--jobs``.
MAX_JOBS = 1024
#: Largest replicate / bootstrap / verification counts.
MAX_REPLICATES = 10_000
MAX_PROFILE_POINTS = 100
#: Largest protocol end time [s] accepted on the command line.
MAX_T_END = 1000.0
#: Bytes per output sample of ``simulate`` (9 float64 columns), for the size estimate.
_BYTES_PER_SAMPLE = 9 * 8


class UsageError(MusclebenchError):
    """An option has a bad value (exit code 2)."""

    exit_code = 2


# -- scalar checks --------------------------------------------------------------------------
def finite(option: str, value: Optional[float], *, lo: Optional[float] = None,
           hi: Optional[float] = None, lo_open: bool = False, hi_open: bool = False,
           what: str = "") -> Optional[float]:
    """``value`` must be finite and within [lo, hi] (open ends with ``lo_open``/``hi_open``)."""
    if value is None:
        return None
    unit = f" ({what})" if what else ""
    if not math.isfinite(value):
        raise UsageError(f"{option} {value!r}: must be a finite number{unit}")
    if lo is not None and (value < lo or (lo_open and value == lo)):
        if lo == 0:
            rel = "positive" if lo_open else "non-negative (it is negative)"
            raise UsageError(f"{option} {value!r}: must be {rel}{unit}")
        rel = ">" if lo_open else ">="
        raise UsageError(f"{option} {value!r}: must be {rel} {lo:g}{unit}")
    if hi is not None and (value > hi or (hi_open and value == hi)):
        rel = "<" if hi_open else "<="
        raise UsageError(f"{option} {value!r}: must be {rel} {hi:g}{unit}")
    return value


def integer(option: str, value: Optional[int], lo: Optional[int] = None,
            hi: Optional[int] = None, why: str = "") -> Optional[int]:
    if value is None:
        return None
    if lo is not None and value < lo:
        raise UsageError(f"{option} {value}: must be at least {lo}")
    if hi is not None and value > hi:
        extra = f" ({why})" if why else ""
        raise UsageError(f"{option} {value}: at most {hi} is allowed{extra}")
    return value


def samples(t_end: float, dt: float, option: str = "--dt", count: int = 1) -> int:
    """Refuse sample vectors longer than :data:`MAX_SAMPLES` (with an estimate of the size)."""
    if not (math.isfinite(t_end) and math.isfinite(dt) and dt > 0):
        return 0  # reported by the range checks
    n = int(math.floor(t_end / dt)) + 1
    if n > MAX_SAMPLES:
        size = n * _BYTES_PER_SAMPLE * max(count, 1)
        raise UsageError(
            f"{option}: t_end {t_end:g} s sampled every {dt:g} s is {n:,} samples per trial "
            f"(about {_human(size)} of output columns"
            + (f" for {count} trials" if count > 1 else "")
            + f"); the limit is {MAX_SAMPLES:,} samples per trial: raise --dt or lower --t-end")
    return n


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} TiB"  # pragma: no cover


def number_list(option: str, text: Optional[str], *, lo: float = 0.0, lo_open: bool = True
                ) -> Optional[list[float]]:
    if text is None:
        return None
    if not isinstance(text, str):  # the items of a list option
        text = ",".join(map(str, text))
    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            raise UsageError(f"{option} {part!r}: not a number") from None
        finite(option, v, lo=lo, lo_open=lo_open)
        out.append(v)
    if not out:
        raise UsageError(f"{option} {text!r}: expected comma-separated numbers")
    return out


_SCHEDULER = re.compile(r"^(?:(?:tcp|tls|ws|wss|ucx|inproc)://)?"
                        r"(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})/?$")


def scheduler_address(option: str, value: Optional[str]) -> None:
    if value is None:
        return
    m = _SCHEDULER.match(value.strip())
    if not m or not (1 <= int(m.group(1)) <= 65535):
        raise UsageError(f"{option} {value!r}: expected a Dask scheduler address "
                         "tcp://HOST:PORT (port 1-65535)")


# -- output locations -----------------------------------------------------------------------
def _writable_dir(option: str, d: Path, shown: Path) -> None:
    if not d.is_dir():
        raise UsageError(f"{option} {shown}: {d} is not a directory")
    if not os.access(d, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {shown}: directory {d} is not writable")


def _existing_parent(p: Path) -> Path:
    """The nearest existing ancestor of ``p`` (directories are created below it)."""
    q = p.absolute()
    while not q.exists() and q.parent != q:
        q = q.parent
    return q


def output_dir(option: str, value: Optional[str]) -> Optional[Path]:
    """A directory to write into: missing parents are created, but it must not be a file and
    the nearest existing ancestor must be a writable directory."""
    if not value:
        return None
    p = Path(value)
    if p.exists():
        if not p.is_dir():
            raise UsageError(f"{option} {value}: exists and is not a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise UsageError(f"{option} {value}: directory is not writable")
        return p
    anc = _existing_parent(p)
    if not anc.is_dir():
        raise UsageError(f"{option} {value}: {anc} is a file, not a directory")
    _writable_dir(option, anc, Path(value))
    return p


def output_file(option: str, value: Optional[str], suffixes: Iterable[str] = ()) -> Optional[Path]:
    """A file to write (atomically): not a directory, in an existing writable directory."""
    if not value:
        return None
    p = Path(value)
    if value.endswith(("/", os.sep)) or (p.exists() and p.is_dir()):
        raise UsageError(f"{option} {value}: is a directory; expected a file name")
    if p.exists() and not p.is_file():
        raise UsageError(f"{option} {value}: exists and is not a regular file")
    if p.exists() and not os.access(p, os.W_OK):
        raise UsageError(f"{option} {value}: file is not writable")
    anc = _existing_parent(p.parent)  # missing directories are created
    if not anc.is_dir():
        raise UsageError(f"{option} {value}: {anc} is a file, not a directory")
    _writable_dir(option, anc, p)
    suffixes = tuple(suffixes)
    if suffixes and p.suffix.lower() not in suffixes:
        raise UsageError(f"{option} {value}: unsupported format {p.suffix!r} (expected "
                         f"{', '.join(suffixes)})")
    return p


def input_path(option: str, value: Optional[str]) -> None:
    if value and not Path(value).exists():
        raise UsageError(f"{option} {value}: no such file or directory")


def same_place(a: Optional[str], b: Optional[str]) -> bool:
    if not a or not b:
        return False
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False


def names_given(args: Any, *options: str) -> None:
    """A name-list option that was given must name something (``--activation ,`` does not)."""
    empty = getattr(args, "_empty_lists", None) or {}
    for opt in options:
        dest = opt.lstrip("-").replace("-", "_")
        if dest in empty:  # a value of a ListOption that names nothing
            raise UsageError(f"{opt} {empty[dest]!r}: names nothing (expected a "
                             "comma-separated list)")
        value = getattr(args, dest, None)
        if value is None:
            continue
        items = value if isinstance(value, list) else [value]
        if not any(x.strip() for v in items for x in str(v).split(",")):
            raise UsageError(f"{opt} {','.join(map(str, items))!r}: names nothing (expected a "
                             "comma-separated list)")


# -- per command ----------------------------------------------------------------------------
def _protocol(args: Any) -> None:
    for name in ("t_on", "t_off", "t_end"):
        finite(f"--{name.replace('_', '-')}", getattr(args, name, None), lo=0.0,
               hi=MAX_T_END, what="s")


def _model(args: Any) -> None:
    from ..analyses import parse_lengths

    t_end = getattr(args, "t_end", None)
    dt = getattr(args, "dt", None)
    if t_end is not None and dt is not None:
        samples(t_end, dt, "--t-end", count=8)
    _protocol(args)
    names_given(args, "--activation", "--eccentric", "--series", "--l-mtc", "--parameters",
                "--nuisance", "--set", "--lengths", "--durations", "--tails")
    try:
        lengths = parse_lengths(getattr(args, "l_mtc", None))
    except MusclebenchError as exc:
        raise UsageError(str(exc)) from None
    if getattr(args, "dataset", None):
        input_path("--dataset", args.dataset)
    if getattr(args, "fit_result", None):
        input_path("--fit-result", args.fit_result)
    for v in lengths or ():
        finite("--l-mtc", v, lo=0.0, lo_open=True, hi=2.0, what="m")
    output_dir("--output", getattr(args, "output", None))


def _compare(args: Any) -> None:
    names_given(args, "--activation", "--eccentric", "--series")
    integer("--bootstrap", args.bootstrap, 0, MAX_REPLICATES,
            "every replicate refits the leading combinations")
    _fit_options(args, "compare", ("fits", "figures"),
                 ("ranking.csv", "ranking.json", "parameters.csv", "report.md"))


def _recover(args: Any) -> None:
    names_given(args, "--activation", "--eccentric", "--series", "--generator")
    integer("--replicates", args.replicates, 1, MAX_REPLICATES,
            "every replicate refits every combination")
    integer("--refit-starts", args.refit_starts, 1, MAX_STARTS, "every start is a fit")
    _fit_options(args, "recover", ("fits", "figures"), ("recovery.json", "confusion.csv"))


def _profile(args: Any) -> None:
    names_given(args, "--parameter")
    integer("--points", args.points, 1, MAX_PROFILE_POINTS, "every point is a fit")
    finite("--level", args.level, lo=0.0, hi=1.0, lo_open=True, hi_open=True,
           what="a confidence level")
    _fit_options(args, "profile", ("fits", "profiles", "figures"),
                 ("profile.json", "profile.csv", "intervals.csv", "report.md"))


def _fit_options(args: Any, command: str, subdirs: tuple[str, ...],
                 files: tuple[str, ...]) -> None:
    """The options of ``cli._fit_options`` and the output directory of a fitting command."""
    names_given(args, "--fit", "--fix", "--set", "--bounds")
    integer("--starts", args.starts, 1, MAX_STARTS,
            "every start is a full least-squares fit of every combination")
    integer("--max-nfev", args.max_nfev, 1, MAX_NFEV)
    integer("--jobs", args.jobs, 1, MAX_JOBS)
    integer("--max-starts", args.max_starts, args.starts, MAX_STARTS,
            "every start is a full least-squares fit")
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be a non-negative integer")
    if args.window is not None:
        for side, w in zip(("BEFORE", "AFTER"), args.window):
            finite(f"--window ({side})", w, lo=0.0, hi=1.0, what="s")
        if args.switching != "fixed" and not all(w > 0 for w in args.window):
            raise UsageError(
                f"--window {args.window[0]:g} {args.window[1]:g}: both sides must be > 0 s when "
                f"switching times are fitted (--switching {args.switching}); use --switching "
                "fixed to keep them at their nominal values")
    timeout = getattr(args, "fit_timeout", None)
    finite("--fit-timeout", timeout, lo=0.0, what="s (0: no limit)")
    scheduler_address("--scheduler", args.scheduler)
    finite("--scheduler-timeout", getattr(args, "scheduler_timeout", None), lo=0.0,
           lo_open=True, hi=3600.0, what="s")
    if args.resume and not args.output:
        raise UsageError("--resume needs --output DIR (where the finished fits are saved)")
    out = output_dir("--output", args.output)
    if out is not None:
        for sub in subdirs:
            if (out / sub).exists() and not (out / sub).is_dir():
                raise UsageError(f"--output {args.output}: {out / sub} exists and is not a "
                                 f"directory ({command} writes its results there)")
        for name in files:
            if (out / name).is_dir():
                raise UsageError(f"--output {args.output}: {out / name} is a directory "
                                 f"({command} writes a file there)")
    if same_place(args.output, args.path):
        raise UsageError(f"--output {args.output}: is the dataset directory itself")
    for option, names in (("--fit", args.fit or []),
                          ("--fix", [x for x in args.fix or [] if "=" not in x])):
        bad = [n for n in names if n.count(".") < 1 or n.startswith(".") or n.endswith(".")]
        if bad:
            raise UsageError(f"{option}: {', '.join(bad)}: expected qualified names like "
                             "activation.m" + (" or switch.<trial>.t_on" if option == "--fit"
                                               else ""))


def _simulate(args: Any) -> None:
    names_given(args, "--set")
    # order and signs of --t-on/--t-off/--t-end and --dt > 0 are checked by Protocol (same
    # messages as the library); here: finiteness, the sample count and the output file
    for name in ("l_mtc", "t_on", "t_off", "t_end", "dt"):
        finite(f"--{name.replace('_', '-')}", getattr(args, name))
    finite("--t-end", args.t_end, hi=MAX_T_END, what="s")
    samples(args.t_end, args.dt, "--dt")
    output_file("--output", args.output)


def _sensitivity(args: Any) -> None:
    _model(args)
    finite("--rel-step", args.rel_step, lo=0.0, lo_open=True, hi=0.1)
    finite("--dt", args.dt, lo=0.0, lo_open=True, what="s")
    finite("--threshold", args.threshold, lo=0.0, hi=1.0, hi_open=True,
           what="(a fraction of the peak force)")


def _velocities(args: Any) -> None:
    _model(args)
    finite("--dt", args.dt, lo=0.0, lo_open=True, what="s")
    finite("--v-max", args.v_max, lo=0.0, lo_open=True, what="m/s")
    samples(args.t_end if args.t_end is not None else 1.5, args.dt, "--dt")


def _design(args: Any) -> None:
    _model(args)
    finite("--noise", args.noise, lo=0.0, lo_open=True, what="N (force noise sd)")
    finite("--dt", args.dt, lo=0.0, lo_open=True, what="s")
    integer("--trials", args.trials, 1, 1000)
    integer("--top", args.top, 1, 100_000)
    integer("--verify", args.verify, 0, MAX_REPLICATES)
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be a non-negative integer")
    lengths = number_list("--lengths", args.lengths)
    for v in lengths or ():
        finite("--lengths", v, hi=2.0, what="m")
    durations = number_list("--durations", args.durations)
    tails = number_list("--tails", args.tails)
    if durations and tails:
        longest = 0.1 + max(durations) + max(tails)
        if longest > MAX_T_END:
            raise UsageError(f"--durations/--tails: a protocol of {longest:g} s exceeds "
                             f"{MAX_T_END:g} s")
        samples(longest, args.dt)


def _emd(args: Any) -> None:
    input_path("PATH", args.path)
    integer("--replicates", args.replicates, 1 if not args.no_calibrate else 0, MAX_REPLICATES)
    integer("--bootstrap", args.bootstrap, 0, MAX_REPLICATES)
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be a non-negative integer")
    if args.fit_result:
        input_path("--fit-result", args.fit_result)
        if args.fit:
            raise UsageError("--fit and --fit-result: the model-based estimate comes from one "
                             "of them (--fit fits the reference combination now); give one")
    output_dir("--output", args.output)


def _datasets(args: Any) -> None:
    sub = getattr(args, "datasets_command", None)
    if sub == "plot":
        output_file("--output", args.output, (".png", ".svg", ".pdf"))
    elif sub in ("import-digitized", "import-herzog", "generate-piglet"):
        output_dir("DEST", args.dest)
        if sub != "generate-piglet" and same_place(args.src, args.dest):
            raise UsageError(f"DEST {args.dest}: is the source directory")
        if sub == "import-herzog":
            finite("--t-end", args.t_end, what="s")  # the range is the importer's check
    if sub == "generate-piglet" and args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be a non-negative integer")


_CHECKS = {
    "compare": _compare, "profile": _profile, "recover": _recover, "simulate": _simulate,
    "sensitivity": _sensitivity,
    "velocities": _velocities, "design": _design, "emd": _emd, "datasets": _datasets,
}


def check(args: Any) -> None:
    """Validate the parsed arguments of any command (raises :class:`UsageError`)."""
    fn = _CHECKS.get(getattr(args, "command", None) or "")
    if fn is not None:
        fn(args)


def output_lock_dir(args: Any) -> Optional[Path]:
    """The output directory a command writes into (to be locked for the run), if any."""
    cmd = getattr(args, "command", None)
    if cmd in ("compare", "profile", "recover", "sensitivity", "velocities", "design", "emd"):
        out = getattr(args, "output", None)
        return Path(out) if out else None
    if cmd == "datasets" and getattr(args, "datasets_command", None) in (
            "import-digitized", "import-herzog", "generate-piglet"):
        return Path(args.dest)
    return None
