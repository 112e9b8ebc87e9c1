"""``musclebench velocities``: peak CE velocities of the ICEs as % of v_max (docs/model.md §8).

Examples
--------
::

    musclebench velocities
    musclebench velocities --activation zajac --format csv
    musclebench velocities --dataset datasets/piglet --fit-result out/compare/ranking.json
"""
from __future__ import annotations

from ._common import emit, emit_rows

COLUMNS = ("combination", "trial", "l_mtc", "shortening_pct", "lengthening_pct", "t_shortening",
           "t_lengthening", "error")


def register(subparsers) -> None:
    from ._analysis import add_model_options, add_output_options

    p = subparsers.add_parser(
        "velocities", help="peak CE shortening/lengthening speeds as %% of v_max",
        description="Peak CE shortening during stimulation and peak lengthening after "
                    "switch-off, per ICE, as % of v_max = l_opt B_rel0 / A_rel0.")
    add_model_options(p)
    p.add_argument("--dt", type=float, default=1e-4, help="sampling interval [s] (default 1e-4)")
    p.add_argument("--v-max", type=float, default=None, metavar="M/S",
                   help="reference speed for the percentages (default l_opt B_rel0/A_rel0 of "
                        "the parameters used, i.e. of the fit with --fit-result)")
    add_output_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analyses import switching_from_values
    from . import _analysis as _cli
    from ..analyses.velocities import velocities
    from ..simulate import Protocol

    info = _cli.setup(args)
    if info["fit"] is not None:  # its switching times replace the nominal ones per trial
        _cli.check_fit_trials(info["fit"].values, info["trial_ids"], args.fit_result)
    combs = _cli.combinations_from(args)
    rows, results = [], []
    for comb in combs:
        params = _cli.parameters_for(comb, info)
        protocols = None
        ids = info["trial_ids"]
        if info["fit"] is not None and ids:
            prot = info["protocol"]
            protocols = []
            for tid in ids:
                sw = switching_from_values(info["fit"].values, tid)
                protocols.append(Protocol(sw.get("t_on", prot.t_on), sw.get("t_off", prot.t_off),
                                          prot.t_end))
        res = velocities(comb, params, info["lengths"], info["protocol"], dt=args.dt,
                         trial_ids=ids, protocols=protocols, v_ref=args.v_max)
        results.append(res)
        for r in res.rows():
            r["combination"] = comb.name
            rows.append(r)
        stem = "velocities" if len(combs) == 1 else "velocities_" + comb.name.replace("/", "_")
        _cli.write_outputs(args.output, stem, res.to_dict(), res.rows(),
                           {stem: res.figure()} if args.output else {}, _cli.settings_of(args))
    if args.format == "json":
        import json
        from ..files import _json_default
        emit(json.dumps({"results": [r.to_dict() for r in results]}, indent=2,
                        default=_json_default) + "\n")
        return 0
    emit_rows(rows, args.format, COLUMNS)
    if args.format == "table":
        for r in results:
            rg = r.ranges()
            s, l = rg["shortening_pct"], rg["lengthening_pct"]
            emit(f"{r.combination}: v_max = {r.v_max:.4g} m/s; shortening "
                 + (f"{s[0]:.1f}-{s[1]:.1f} %" if s else "n/a") + ", lengthening "
                 + (f"{l[0]:.1f}-{l[1]:.1f} %" if l else "n/a") + "\n")
    return 0
