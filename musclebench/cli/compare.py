"""``musclebench compare PATH``: fit every combination to a dataset and rank them."""
from __future__ import annotations

import sys

from ..errors import MusclebenchError
from ._common import Progress, emit, format_table, info
from ._fit_options import add_fit_options, add_role_options, fit_kwargs, selected_combinations

# The heavy modules (lmfit, scipy.stats, numba) are imported in run(), so that other commands
# and --help do not pay for them.


def register(sub) -> None:
    p = sub.add_parser("compare", help="fit every sub-model combination to a dataset and rank them",
                       description=__doc__)
    p.add_argument("path", help="dataset directory (e.g. datasets/piglet)")
    add_role_options(p)
    add_fit_options(p)
    p.add_argument("--cv", action="store_true",
                   help="also rank by leave-one-length-out cross-validation (one fit per "
                        "combination and trial; docs/fitting.md)")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                   help="also bootstrap the verdict: refit the leading combinations to N "
                        "block-resampled replicates (docs/fitting.md)")
    p.add_argument("--subsets", choices=("backward", "forward"),
                   help="also select, per combination, which dynamic parameters are worth "
                        "fitting: greedy backward or forward selection by AIC_eff, the others "
                        "held at preset values (docs/analyses.md)")
    p.add_argument("--output", metavar="DIR", help="write ranking, parameters, figures and report")
    p.add_argument("--figure-format", choices=("png", "svg", "pdf"), default="png",
                   help="format of the figures written with --output (default png; svg and "
                        "pdf are vector graphics)")
    p.add_argument("--resume", action="store_true", help="reuse finished fits saved in --output")
    p.add_argument("--format", choices=("table", "json", "csv"), default="table")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..comparison import CRITERION_TEXT, SUMMARY_COLUMNS, compare
    from ..data.dataset import load_dataset
    from ..registry import get_registry
    from ..files import printable

    if args.resume and not args.output:
        raise MusclebenchError("--resume needs --output DIR (where the finished fits are saved)")
    dataset = load_dataset(args.path)
    folds = None
    if args.cv:  # before any fit: a dataset cross-validation cannot split is refused now
        from ..crossval import length_folds

        folds = length_folds(dataset)
    combos = selected_combinations(args, get_registry())
    options = fit_kwargs(args, dataset)
    jobs = options["jobs"]
    _warn_size(len(combos), args.starts, args.max_nfev, len(dataset.trials), jobs)
    ranking = compare(
        dataset, combos=combos, output=args.output, resume=args.resume,
        progress=Progress(len(combos)), scheduler_timeout=args.scheduler_timeout, isolate=True,
        **options,
    )
    if args.cv:
        from ..crossval import cross_validate

        info(f"musclebench: cross-validation: {len(combos) * len(folds)} fits "
              f"({len(combos)} combinations x {len(folds)} held-out lengths)")
        ranking.cv = cross_validate(dataset, combos, ranking.settings, jobs=jobs,
                                    scheduler=args.scheduler,
                                    progress=Progress(len(combos) * len(folds)),
                                    fit_timeout=args.fit_timeout or None, isolate=True,
                                    starts_from={n: r.values for n, r in
                                                 ranking.results.items() if r.ok})
    if args.bootstrap:
        from ..bootstrap import BootstrapResult, bootstrap, leading

        n_leading = len(leading(ranking))
        n_fits = args.bootstrap * n_leading
        info(f"musclebench: bootstrap: {n_fits} fits ({args.bootstrap} replicates x "
              f"{n_leading} leading combinations)")
        try:
            ranking.bootstrap = bootstrap(dataset, ranking, combos, n=args.bootstrap,
                                          seed=args.seed, jobs=jobs, scheduler=args.scheduler,
                                          progress=Progress(n_fits),
                                          fit_timeout=args.fit_timeout or None, isolate=True)
        except MusclebenchError as exc:  # keep (and write) the ranking; no verdict is decided
            ranking.bootstrap = BootstrapResult.failed(dataset.name, args.bootstrap, args.seed,
                                                       str(exc))
            print(f"musclebench: warning: the bootstrap failed ({printable(str(exc))}); the "
                  "ranking is kept, and with no replicate won no role counts as decided",
                  file=sys.stderr)
    if args.subsets:
        from ..subsets import select_subsets

        info(f"musclebench: {args.subsets} subset selection of {len(combos)} combinations")
        ranking.subsets = select_subsets(dataset, ranking, combos, args.subsets, jobs=jobs,
                                         scheduler=args.scheduler, output=args.output,
                                         resume=args.resume, progress=Progress(len(combos)),
                                         fit_timeout=args.fit_timeout or None, isolate=True)
    if args.output:
        from ..report.compare_report import write_compare_outputs

        report = write_compare_outputs(ranking, dataset, {c.name: c for c in combos}, args.output,
                                       figure_format=args.figure_format)
        info(f"musclebench: wrote {report.parent}/ (report: {report})")
    if args.format == "json":
        emit(ranking.to_json())
    elif args.format == "csv":
        emit(ranking.to_csv())
    else:
        emit(f"dataset {printable(dataset.name)} ({len(dataset.trials)} trials, "
             f"{dataset.n_points} points); ranked by {CRITERION_TEXT[ranking.criterion]}\n")
        for note in ranking.notes:
            emit(f"note: {printable(note)}\n")
        for sentence in ranking.verdict().sentences():
            emit(f"verdict: {printable(sentence)}\n")
        emit(format_table(ranking.rows, SUMMARY_COLUMNS, floatfmt=".5g"))
        if ranking.cv is not None:
            emit("leave-one-length-out cross-validation (ranked by held-out RMSE):\n")
            emit(format_table(ranking.cv.rows(), ["cv_rank", "combination", "cv_rmse_N",
                                                  "worst_fold", "failed_folds"], floatfmt=".5g"))
        if ranking.bootstrap is not None:
            b = ranking.bootstrap
            if b.generating:
                emit(f"bootstrap ({b.n} replicates of {b.generating}; winners by corrected "
                     "AIC): " + "; ".join(f"{c} {v:.2f}" for c, v in b.frequencies().items())
                     + "\n")
            else:
                emit(f"failed: {printable(b.failures[0])}\n")
        if ranking.subsets is not None:
            from ..subsets import SUBSET_COLUMNS

            emit(f"parameter subsets ({ranking.subsets.direction} selection by AIC_eff):\n")
            for sentence in ranking.subsets.sentences():
                emit(f"subsets: {printable(sentence)}\n")
            emit(format_table(ranking.subsets.rows(),
                              [c for c in SUBSET_COLUMNS if c not in ("free", "sse", "aic_eff",
                                                                      "message")],
                              floatfmt=".4g"))
        bounds = [r for r in ranking.rows if r.get("at_bound")]
        for row in bounds:
            emit(f"at a bound: {row['combination']}: {row['at_bound']}\n")
        for row in ranking.rows:
            if row["status"] != "ok":
                msg = row["message"]
                if not msg.startswith(row["combination"]):
                    msg = f"{row['combination']}: {msg}"
                emit(f"failed: {printable(msg)}\n")
        best = ranking.best
        if best:
            row = next(r for r in ranking.rows if r["combination"] == best.combination)
            by = ("lowest AIC_eff" if ranking.criterion == "aic_eff" else
                  "lowest naive AIC, no N_eff known")
            naive = min((r for r in ranking.rows if r["status"] == "ok"),
                        key=lambda r: (r["aic"], r["combination"]))
            also = "" if naive is row else f"; lowest naive AIC: {naive['combination']}"
            emit(f"best: {best.combination} ({by}; RMSE {best.rmse:.4g} N{also})\n")
    _warn_unconverged(ranking)
    return 0


#: Above this many ICE simulations (upper bound of a run) compare warns before it starts.
LARGE_RUN_SIMULATIONS = 5_000_000


def _warn_size(n_combos: int, starts: int, max_nfev: int, n_trials: int, jobs: int) -> None:
    """Warn (with an estimate) before a run that may take hours; the options stay valid."""
    sims = n_combos * starts * max_nfev * max(n_trials, 1)
    if sims > LARGE_RUN_SIMULATIONS:
        hours = sims * 3e-4 / max(jobs, 1) / 3600  # ~0.3 ms per compiled ICE, before Jacobians
        print(f"musclebench: warning: up to {sims:,} ICE simulations ({n_combos} combinations x "
              f"--starts {starts} x --max-nfev {max_nfev} x {n_trials} trials), at least about "
              f"{hours:.1f} h on {jobs} worker(s); lower --starts or --max-nfev for a quicker "
              "run", file=sys.stderr)


def _warn_unconverged(ranking) -> None:
    """Say so on stderr when few starts agree (a multimodal landscape), or the best start hit
    the budget, for a fit that could change the leading group (corrected ΔAIC ≤
    ``musclebench.comparison.LEADING_DELTA``)."""
    from ..comparison import LEADING_DELTA, lead_delta

    ok = [r for r in ranking.rows if r["status"] == "ok" and lead_delta(r) <= LEADING_DELTA]
    thin = [r["combination"] for r in ok
            if ranking.results[r["combination"]].n_starts > 1
            and ranking.results[r["combination"]].n_best * 2 <= ranking.results[r["combination"]].n_starts]
    if thin:
        print(f"musclebench: warning: at most half of the starts reached the best optimum for "
              f"{', '.join(thin)}; the order may change with more --starts", file=sys.stderr)
    budget = []
    for r in ok:
        res = ranking.results[r["combination"]]
        if res.start_stops and res.start_sse:
            i = min(range(len(res.start_sse)), key=res.start_sse.__getitem__)
            if res.start_stops[i] == "budget":
                budget.append(r["combination"])
    if budget:
        print(f"musclebench: warning: the best start of {', '.join(budget)} stopped at the "
              "evaluation budget, not at a converged optimum; raise --max-nfev",
              file=sys.stderr)
