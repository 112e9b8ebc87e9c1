"""``musclebench design``: isometric protocols with most information about one parameter.

Examples
--------
::

    musclebench design --parameter eccentric.S_e
    musclebench design --parameter eccentric.S_e --noise 0.05 --top 5 --verify 5
"""
from __future__ import annotations

from ._common import add_list, as_list, emit, emit_rows


def register(subparsers) -> None:
    from ._analysis import add_model_options, add_output_options

    p = subparsers.add_parser(
        "design", help="experiment design: protocols minimising the expected SE of a parameter",
        description="Rank candidate ICE protocols (l_MTC, t_on, t_off, t_end) by the expected "
                    "standard error of one parameter from the Fisher information (sensitivity "
                    "matrix, noise sd), with the other fitted parameters and per-trial "
                    "switching times as nuisance; compare with the standard protocol.")
    add_model_options(p, lengths=False, dataset=False, fit=True, multi=False)
    p.add_argument("--parameter", default="eccentric.S_e", help="target (default eccentric.S_e)")
    add_list(p, "--nuisance", metavar="NAMES",
             help="nuisance parameters (repeat or comma-separate; default: the default fitted "
                  "ones)")
    p.add_argument("--noise", type=float, default=0.05, help="force noise sd [N] (default 0.05)")
    p.add_argument("--dt", type=float, default=1e-3, help="sampling interval [s] (default 1e-3)")
    p.add_argument("--trials", type=int, default=8, help="ICEs per experiment (default 8)")
    p.add_argument("--top", type=int, default=10, help="single-protocol designs to list")
    add_list(p, "--lengths", metavar="METRES",
             help="candidate lengths (repeat or comma-separate; default 0.050..0.072 by 0.002)")
    add_list(p, "--durations", default=["0.05", "0.1", "0.2", "0.4", "1.0"], metavar="SECONDS",
             help="candidate stimulation durations (default 0.05,0.1,0.2,0.4,1.0)")
    add_list(p, "--tails", default=["0.2", "0.4"], metavar="SECONDS",
             help="candidate t_end - t_off (default 0.2,0.4)")
    p.add_argument("--no-switching", action="store_true",
                   help="treat switching times as known (default: per-trial nuisance)")
    p.add_argument("--verify", type=int, default=0, metavar="N",
                   help="also simulate and refit N noisy data sets per design (seeded)")
    p.add_argument("--seed", type=int, default=0, help="seed of --verify (default 0)")
    add_output_options(p)
    p.set_defaults(func=run)


def _floats(items, name):
    from ..errors import ParameterError
    try:
        return [float(x) for x in as_list(items)]
    except ValueError:
        raise ParameterError(f"{name} {','.join(as_list(items))!r}: expected comma-separated "
                             "numbers") from None


def run(args) -> int:
    from ..analyses import parse_lengths
    from . import _analysis as _cli
    from ..analyses.design import candidate_grid, design, verify
    from ..errors import MusclebenchError

    if args.noise <= 0:
        raise MusclebenchError(f"--noise {args.noise}: must be a positive sd in N")
    if args.trials < 1:
        raise MusclebenchError("--trials must be at least 1")
    info = _cli.setup(args)
    comb = _cli.combinations_from(args)[0]
    params = _cli.parameters_for(comb, info)
    _cli.check_lengths(comb, params, parse_lengths(args.lengths) or (), "--lengths")
    cands = candidate_grid(parse_lengths(args.lengths), _floats(args.durations, "--durations"),
                           _floats(args.tails, "--tails"))
    nuis = as_list(args.nuisance) or None
    res = design(comb, params, args.parameter, nuis, args.noise, args.dt, cands, args.trials,
                 switching=not args.no_switching)
    if args.verify:
        res.verification = verify(
            comb, params, {"recommended": res.greedy, "standard": res.standard},
            args.parameter, nuis, args.noise, args.dt, args.verify, args.seed,
            switching=not args.no_switching)
    rows = res.rows(args.top)
    _cli.write_outputs(args.output, "design", res.to_dict(args.top), rows,
                       {"design": res.figure()} if args.output else {}, _cli.settings_of(args))
    if args.format == "json":
        import json
        from ..files import _json_default
        emit(json.dumps(res.to_dict(args.top), indent=2, default=_json_default) + "\n")
        return 0
    emit_rows(rows, args.format, ("design", "expected_se", "se_ratio", "protocols"))
    if args.format == "table":
        emit(f"{comb.name}: target {res.target} = {res.value:g}, noise sd {res.sigma:g} N at "
             f"{1 / res.dt:g} Hz, nuisance {', '.join(res.nuisance)}"
             + (" + per-trial t_on/t_off" if res.switching else "") + "\n")
        if res.verification:
            for name, v in res.verification["experiments"].items():
                emit(f"verify {name}: {res.verification['repeats']} refits, mean "
                     f"{v['mean']:.5g}, empirical sd {v['empirical_sd']:.3g}\n")
    return 0
