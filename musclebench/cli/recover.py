"""``musclebench recover PATH``: model recovery — which combinations this experiment can tell
apart (docs/analyses.md).

Examples
--------
::

    musclebench recover datasets/piglet
    musclebench recover datasets/piglet --replicates 5 --activation hatze --output out/recovery
"""
from __future__ import annotations

from ._common import Progress, add_list, emit, format_table, info
from ._fit_options import (add_fit_options, add_role_options, fit_kwargs, names,
                           selected_combinations)


def register(sub) -> None:
    p = sub.add_parser(
        "recover", help="model recovery: which combinations the experiment can tell apart",
        description="Fit every combination, simulate replicates from each fitted one (its "
                    "curves plus the best fit's block-resampled residuals), refit every "
                    "combination to every replicate and count the winners (corrected AIC).")
    p.add_argument("path", help="dataset directory (e.g. datasets/piglet)")
    add_role_options(p)
    add_list(p, "--generator", metavar="A/E/S",
             help="generating combinations (repeat or comma-separate; default: every "
                  "fitted one)")
    p.add_argument("--replicates", type=int, default=2,
                   help="replicate datasets per generating combination (default 2)")
    p.add_argument("--refit-starts", type=int, default=1, metavar="K",
                   help="starts of every refit, the first from the combination's optimum on "
                        "the data (default 1)")
    add_fit_options(p)
    p.add_argument("--output", metavar="DIR",
                   help="write recovery.json, confusion.csv, figures/confusion.png, the "
                        "comparison's fits (fits/) and every replicate refit (recovery/), "
                        "reused with --resume")
    p.add_argument("--resume", action="store_true",
                   help="reuse the comparison's fits and the replicate refits saved in "
                        "--output")
    p.add_argument("--format", choices=("table", "json", "csv"), default="table")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..comparison import compare
    from ..data.dataset import load_dataset
    from ..recovery import recover
    from ..registry import get_registry
    from ..files import dumps, printable

    from ..recovery import check_generators

    dataset = load_dataset(args.path)
    combos = selected_combinations(args, get_registry())
    check_generators(names(args.generator), combos)  # before the comparison's fits
    options = fit_kwargs(args, dataset, combos)
    ranking = compare(dataset, combos=combos, output=args.output, resume=args.resume,
                      progress=Progress(len(combos)), isolate=True,
                      scheduler_timeout=args.scheduler_timeout, **options)
    gens = names(args.generator)
    n_gen = len(gens) if gens else sum(r.ok for r in ranking.results.values())
    n_fits = n_gen * args.replicates * sum(r.ok for r in ranking.results.values())
    info(f"musclebench: recovery: {n_fits} fits ({n_gen} generating combinations x "
         f"{args.replicates} replicates x every fitted combination)")
    result = recover(dataset, ranking, combos, replicates=args.replicates, seed=args.seed,
                     generators=gens, starts=args.refit_starts, jobs=options["jobs"],
                     scheduler=options["scheduler"], progress=Progress(n_fits),
                     fit_timeout=options["fit_timeout"], isolate=True, output=args.output,
                     resume=args.resume)
    if args.output:
        from ..report.recovery_report import write_recovery_outputs
        from ._analysis import settings_of

        path = write_recovery_outputs(result, args.output, settings_of(args))
        info(f"musclebench: wrote {path}")
    if args.format == "json":
        emit(dumps(result.to_dict()))
    elif args.format == "csv":
        from ..report.recovery_report import confusion_rows
        from ..files import format_csv

        emit(format_csv(confusion_rows(result)))
    else:
        emit(f"model recovery on {printable(dataset.name)}: {args.replicates} replicate(s) per "
             "generating combination; winner by corrected AIC\n")
        for sentence in result.sentences():
            emit(f"{printable(sentence)}\n")
        emit(format_table(result.rows(), ["generating", "replicates", "failed", "recovered",
                                          "winners"], floatfmt=".3g"))
    return 0
