"""The options of every command that fits combinations to a dataset (``compare``, ``profile``,
``recover``): what is fitted and held, the multi-start, the executors; one definition, so they
mean the same everywhere."""
from __future__ import annotations

import math
from typing import Any, Optional

from ..errors import MusclebenchError, ParameterError
from ..fit.defaults import DEFAULT_MAX_NFEV, DEFAULT_STARTS, DEFAULT_WINDOW, MAX_STARTS_FACTOR
from ._common import add_list, as_list, parse_assignments

#: Default ``--fit-timeout`` [s]: far above any fit of the bundled plugins (seconds to minutes).
DEFAULT_FIT_TIMEOUT = 1800.0


def add_role_options(p) -> None:
    """``--activation/--eccentric/--series NAMES``: restrict each role (repeat or
    comma-separate)."""
    for role in ("activation", "eccentric", "series"):
        add_list(p, f"--{role}", metavar="NAMES",
                 help=f"only these {role} sub-models (repeat or comma-separate)")


def names(values: Optional[list[str]]) -> Optional[list[str]]:
    """A list option's names (``None`` if none were given)."""
    return as_list(values) or None


def selected_combinations(args, registry) -> list:
    """The combinations the role options select (every one by default); plugin problems of
    the registry are printed as warnings."""
    import sys

    from ..registry import combinations

    for problem in registry.problems:
        print(f"musclebench: warning: {problem}", file=sys.stderr)
    combos = combinations(registry, names(args.activation), names(args.eccentric),
                          names(args.series))
    args._combos = combos  # for the values of a bare --fix NAME (fit_kwargs)
    return combos


def add_fit_options(p) -> None:
    """Add the fit, multi-start and executor options to parser ``p``."""
    add_list(p, "--fit", nargs="+", metavar="NAMES",
             help="fit exactly these parameters (qualified names) instead of the defaults")
    add_list(p, "--fix", nargs="+", metavar="NAMES", assignments=True,
             help="hold these parameters at their preset (or the dataset's fixed) values; "
                  "NAME=VALUE is the same as --set NAME=VALUE")
    add_list(p, "--set", nargs="+", metavar="NAME=VALUE", assignments=True,
             help="hold parameters at these values, e.g. --set eccentric.S_e=2")
    add_list(p, "--bounds", nargs="+", metavar="NAME=LOWER,UPPER", assignments=True,
             help="narrower fit ranges (e.g. physiological ones), over the dataset's "
                  "[fit_bounds]")
    p.add_argument("--switching", choices=("per-trial", "shared", "fixed"), default="per-trial",
                   help="fit switching times per trial (default), shared, or keep them nominal")
    p.add_argument("--window", nargs=2, type=float, metavar=("BEFORE", "AFTER"),
                   help="switching-time window around nominal [s] (default "
                        f"{DEFAULT_WINDOW[0]:g} {DEFAULT_WINDOW[1]:g})")
    p.add_argument("--weighting", choices=("trial", "point"), default="trial",
                   help="trial: every trial weighs the same (default); point: every point")
    p.add_argument("--starts", type=int, default=DEFAULT_STARTS,
                   help=f"multi-start size (default {DEFAULT_STARTS})")
    p.add_argument("--max-starts", type=int, default=None, metavar="N",
                   help="adaptive multi-start budget: fits that could change the leading group "
                        "get further starts until 3 converged starts agree, up to N starts "
                        f"(default {MAX_STARTS_FACTOR} x --starts; = --starts: off)")
    p.add_argument("--extend", choices=("leading", "all"), default="leading",
                   help="which fits the adaptive multi-start extends: those within corrected "
                        "dAIC 10 of the best (default) or all")
    p.add_argument("--exhaustive", action="store_true",
                   help="refine every fit to convergence (by default a fit far behind the "
                        "leaders after its first round, that the verdict does not rest on, "
                        "stops there as 'behind')")
    p.add_argument("--jacobian", choices=("exact", "fd"), default="exact",
                   help="the fits' Jacobian: exact (forward sensitivities, default) or fd "
                        "(forward differences, as earlier versions)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start points (default 0)")
    p.add_argument("--max-nfev", type=int, default=DEFAULT_MAX_NFEV,
                   help="evaluations per run of the optimiser; a start is up to 5 runs "
                        f"(default {DEFAULT_MAX_NFEV})")
    p.add_argument("--jobs", type=int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask scheduler (tcp://host:port)")
    p.add_argument("--scheduler-timeout", type=float, default=10.0, metavar="S",
                   help="give up connecting to --scheduler after S seconds (default 10)")
    p.add_argument("--fit-timeout", type=float, default=DEFAULT_FIT_TIMEOUT, metavar="S",
                   help="wall-clock limit per fit task; a task still running after S seconds "
                        f"is stopped and reported as failed (default {DEFAULT_FIT_TIMEOUT:g}; "
                        "0: no limit)")


def parse_bounds(items: Optional[list[str]]) -> dict[str, tuple[float, float]]:
    """``["ce.A_rel0=0.05,0.5", ...]`` -> ``{"ce.A_rel0": (0.05, 0.5)}``."""
    out: dict[str, tuple[float, float]] = {}
    for item in items or ():
        name, sep, rng = item.partition("=")
        parts = rng.split(",")
        try:
            lo, hi = (float(x) for x in parts) if sep and len(parts) == 2 else (None, None)
        except ValueError:
            lo = hi = None
        if not name or lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)
                                                          and lo < hi):
            raise MusclebenchError(f"--bounds {item!r}: expected NAME=LOWER,UPPER with two "
                                   "finite numbers, lower < upper (e.g. ce.A_rel0=0.05,0.5)")
        out[name] = (lo, hi)
    return out


def held_values(args, dataset=None, combos=None) -> dict[str, float]:
    """``{name: value}`` of the parameters held by ``--set NAME=VALUE``, ``--fix NAME=VALUE``
    and a bare ``--fix NAME`` (at its value in the combinations that have it: the dataset's
    fixed value, else the dataset's preset). ``dataset`` and ``combos`` are needed for a bare
    name only (by default the dataset at ``args.path`` and the selected combinations)."""
    held: dict[str, float] = {}
    given: dict[str, str] = {}  # name -> the option that named it
    for option, items in (("--set", as_list(getattr(args, "set", None))),
                          ("--fix", [x for x in as_list(args.fix) if "=" in x])):
        for name, value in parse_assignments(items, option).items():
            if name in held and held[name] != value:
                raise ParameterError(f"{option} {name}={value:g}: {name} is already held at "
                                     f"{held[name]:g}")
            held[name] = value
            given.setdefault(name, option)
    bare = [x for x in as_list(args.fix) if "=" not in x and x not in held]
    if combos is None:
        combos = getattr(args, "_combos", None)
    if combos is not None:  # a misspelt name is refused naming the option that gave it
        known = set().union(*(c.specs() for c in combos))
        for option in ("--set", "--fix"):
            unknown = [n for n, o in given.items() if o == option and n not in known]
            if unknown:
                raise ParameterError(f"{option}: no combination has parameter(s) "
                                     f"{', '.join(unknown)}")
    if not bare:
        return held
    if dataset is None:
        from ..data.dataset import load_dataset

        dataset = load_dataset(args.path)
    if combos is None:
        from ..registry import combination

        combos = [combination(*args.combination.split("/"))]
    fixed = dict(getattr(dataset, "fixed_parameters", {}) or {})
    values: dict[str, dict[float, str]] = {n: {} for n in bare}
    for comb in combos:
        specs = comb.specs()
        wanted = [n for n in bare if n in specs]
        if not wanted:
            continue
        flat = comb.parameters(dataset.preset, {k: v for k, v in fixed.items()
                                                if k in specs}).flat()
        for n in wanted:
            values[n].setdefault(flat[n], comb.name)
    unknown = [n for n, v in values.items() if not v]
    if unknown:
        raise ParameterError(f"--fix: no combination has parameter(s) {', '.join(unknown)}")
    for n, found in values.items():
        if len(found) > 1:
            which = "; ".join(f"{v:g} in {c}" for v, c in found.items())
            raise ParameterError(f"--fix {n}: the preset value differs between the "
                                 f"combinations ({which}); give one with --set {n}=VALUE")
        held[n] = next(iter(found))
    return held


def fit_kwargs(args, dataset=None, combos=None) -> dict[str, Any]:
    """The keyword arguments of :func:`musclebench.comparison.compare` that the options give
    (the executor's ``jobs`` included); ``dataset`` and ``combos`` as for
    :func:`held_values`."""
    from ..executors import default_jobs

    return dict(
        starts=args.starts, seed=args.seed, switching=args.switching,
        window=tuple(args.window) if args.window else DEFAULT_WINDOW, weighting=args.weighting,
        fit=as_list(args.fit) or None, fix=held_values(args, dataset, combos),
        bounds=parse_bounds(as_list(args.bounds)),
        max_nfev=args.max_nfev, max_starts=args.max_starts, extend=args.extend,
        exhaustive=getattr(args, "exhaustive", False),
        jacobian=getattr(args, "jacobian", "exact"),
        jobs=args.jobs if args.jobs is not None else default_jobs(),
        scheduler=args.scheduler, fit_timeout=args.fit_timeout or None,
    )
