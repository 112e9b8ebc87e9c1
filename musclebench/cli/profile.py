"""``musclebench profile PATH --combination A/E/S``: profile likelihoods of the free dynamic
parameters of one combination, with 95 % intervals and a class per parameter.

Examples
--------
::

    musclebench profile datasets/piglet --combination hatze/haeufle2014/haeufle2014
    musclebench profile datasets/piglet --combination hatze/haeufle2014/haeufle2014 \\
        --parameter eccentric.S_e --output out/profile
"""
from __future__ import annotations

from ..errors import MusclebenchError
from ._common import Progress, add_list, as_list, emit, format_table, info
from ._fit_options import add_fit_options, fit_kwargs

COLUMNS = ("parameter", "estimate", "lower_95", "upper_95", "kind", "lower_end", "upper_end",
           "points", "failed_points")


def register(sub) -> None:
    p = sub.add_parser(
        "profile", help="profile likelihoods of one combination's parameters (95 %% intervals)",
        description="Re-optimise the other parameters along a grid of each free model "
                    "parameter; 95 %% interval where N_eff ln(SSE/SSE_min) < 3.84 (pointwise; "
                    "--simultaneous: all parameters together); each "
                    "parameter classed identifiable, one-sided or flat (docs/analyses.md).")
    p.add_argument("path", help="dataset directory (e.g. datasets/piglet)")
    p.add_argument("--combination", required=True, metavar="A/E/S",
                   help="activation/eccentric/series, e.g. hatze/haeufle2014/haeufle2014")
    add_list(p, "--parameter", metavar="NAMES",
             help="profile these free model parameters (repeat or comma-separate; "
                  "default: all)")
    p.add_argument("--points", type=int, default=10,
                   help="grid points per side at most (default 10)")
    p.add_argument("--level", type=float, default=0.95,
                   help="confidence level of the intervals (default 0.95)")
    p.add_argument("--simultaneous", action="store_true",
                   help="intervals that cover all profiled parameters together (chi-square "
                        "bound with one degree of freedom per parameter) instead of pointwise")
    add_fit_options(p)
    p.add_argument("--output", metavar="DIR",
                   help="write profile.json, profile.csv, intervals.csv, figures, report.md")
    p.add_argument("--resume", action="store_true", help="reuse profiles saved in --output")
    p.add_argument("--format", choices=("table", "json", "csv"), default="table")
    p.set_defaults(func=run)


def _label(prof) -> str:
    return f"{prof.parameter}: {prof.kind if prof.status == 'ok' else 'failed'}"


def run(args) -> int:
    from ..data.dataset import load_dataset
    from ..registry import combination
    from ..profile_likelihood import profile
    from ..registry import get_registry
    from ..files import dumps, printable

    names = args.combination.split("/")
    if len(names) != 3 or not all(names):
        raise MusclebenchError(f"--combination {args.combination!r}: expected "
                               "ACTIVATION/ECCENTRIC/SERIES, e.g. hatze/haeufle2014/haeufle2014")
    dataset = load_dataset(args.path)
    registry = get_registry()
    comb = combination(*names, registry=registry)
    params = as_list(args.parameter) or None
    result = profile(dataset, comb, params, points=args.points, level=args.level,
                     simultaneous=args.simultaneous, output=args.output, resume=args.resume,
                     progress=Progress(None, _label), **fit_kwargs(args, dataset, [comb]))
    if args.output:
        from ..report.profile_report import write_profile_outputs
        from ._analysis import settings_of

        report = write_profile_outputs(result, args.output, settings_of(args))
        info(f"musclebench: wrote {report.parent}/ (report: {report})")
    rows = result.interval_rows()
    if args.format == "json":
        emit(dumps(result.to_dict()))
    elif args.format == "csv":
        from ..report.profile_report import INTERVAL_COLUMNS
        from ._common import format_csv

        emit(format_csv(rows, INTERVAL_COLUMNS))
    else:
        fit = result.fit
        emit(f"{printable(comb.name)} on {printable(dataset.name)}: SSE {fit.sse:.6g} N^2, "
             f"N = {fit.n_points}, N_eff = {fit.n_eff:.1f}; {result.level_text} intervals "
             f"where N_eff ln(SSE/SSE_min) < {result.bound:.4g}\n")
        emit(format_table(rows, COLUMNS, floatfmt=".5g"))
        for r in rows:
            if r["lower_sse_found"]:
                emit(f"note: the profile of {r['parameter']} found a lower SSE than the fit "
                     "(the fit was not at the global optimum)\n")
            if r["message"]:
                emit(f"failed: {r['parameter']}: {printable(r['message'])}\n")
    return 0
