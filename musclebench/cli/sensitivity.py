"""``musclebench sensitivity``: relative local sensitivities S_p(t) of F_MTC (docs/model.md §8).

Examples
--------
::

    musclebench sensitivity
    musclebench sensitivity --parameters fitted --format json
    musclebench sensitivity --activation hatze,zajac --output out/sens
    musclebench sensitivity --dataset datasets/piglet
"""
from __future__ import annotations

from ._common import add_list, emit, emit_rows

COLUMNS = ("rank", "parameter", "value", "max_abs_S", "at_trial", "check_discrepancy", "scheme")


def register(subparsers) -> None:
    from ._analysis import add_model_options, add_output_options

    p = subparsers.add_parser(
        "sensitivity", help="relative local parameter sensitivities of the MTC force",
        description="Relative sensitivities S_p(t) = (dF_MTC/dp) p/F_MTC by central differences "
                    "(default +-0.1 %, checked with +-0.05 %), output every 5 ms; summary: max "
                    "|S_p| where F_MTC > 5 % of its peak, per trial and over all trials.")
    add_model_options(p)
    add_list(p, "--parameters", metavar="all|fitted|NAMES",
             help="parameters to analyse: all (default; Hatze eta is represented by c), "
                  "fitted (the default fitted ones) or these names (repeat or "
                  "comma-separate)")
    p.add_argument("--rel-step", type=float, default=1e-3, help="relative step (default 1e-3)")
    p.add_argument("--dt", type=float, default=5e-3, help="output interval [s] (default 0.005)")
    p.add_argument("--threshold", type=float, default=0.05,
                   help="summary over F_MTC > threshold x peak (default 0.05)")
    p.add_argument("--per-trial", action="store_true",
                   help="print max |S_p| per parameter and trial instead of the summary")
    add_output_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from . import _analysis as _cli
    from ..analyses.sensitivity import default_parameters, sensitivity

    info = _cli.setup(args)
    combs = _cli.combinations_from(args)
    payloads, all_rows = [], []
    for comb in combs:
        params = _cli.parameters_for(comb, info)
        chosen = args.parameters or ["all"]
        if chosen in (["all"], ["fitted"]):
            names = default_parameters(comb, chosen[0])
        else:
            names = chosen
        res = sensitivity(comb, params, info["lengths"], info["protocol"], parameters=names,
                          rel_step=args.rel_step, threshold=args.threshold,
                          trial_ids=info["trial_ids"], dt=args.dt)
        rows = res.trial_rows() if args.per_trial else res.rows()
        for r in rows:
            r["combination"] = comb.name
        all_rows += rows
        payloads.append(res)
        stem = "sensitivity" if len(combs) == 1 else \
            "sensitivity_" + comb.name.replace("/", "_")
        figs = {f"{k}{stem[len('sensitivity'):]}": v for k, v in res.figures().items()} \
            if args.output else {}
        _cli.write_outputs(args.output, stem, res.to_dict(), res.time_course_rows(), figs,
                           _cli.settings_of(args))
    cols = ("combination", "parameter", "trial", "l_mtc", "max_abs_S") if args.per_trial \
        else ("combination",) + COLUMNS
    if args.format == "json":
        import json
        from ..files import _json_default
        emit(json.dumps({"results": [r.to_dict(time_courses=False) for r in payloads]},
                        indent=2, default=_json_default) + "\n")
    else:
        emit_rows(all_rows, args.format, cols)
        if args.format == "table":
            for r in payloads:
                disc = r.to_dict(False)["max_check_discrepancy"]
                emit(f"{r.combination}: steps +-{r.rel_step:g} (check +-{r.check_step:g}); "
                     f"max |S(h) - S(h/2)| = {disc:.2g}"
                     + (f"; failed trials: {', '.join(r.failures)}" if r.failures else "")
                     + "\n")
    return 0
