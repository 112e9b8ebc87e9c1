"""``musclebench emd``: electromechanical delay from force alone, and from fitted switching times.

Examples
--------
::

    musclebench emd datasets/piglet
    musclebench emd datasets/piglet --fit-result out/compare/ranking.json --output out/emd
    musclebench emd out/guenther --no-calibrate --format json
"""
from __future__ import annotations

from ._common import emit, emit_rows


def register(subparsers) -> None:
    from ._analysis import add_output_options

    p = subparsers.add_parser(
        "emd", help="electromechanical delay: force onset / fall change points and fits",
        description="Per trial: the model-free force onset and force-fall onset (two-phase "
                    "regression change points with a likelihood-profile interval), the "
                    "switching times they imply after calibrating the detection delay on "
                    "simulations, and the fitted switching times of a model; each as "
                    "EMD = estimate - nominal stimulation time [ms].")
    p.add_argument("path", metavar="PATH", help="dataset directory")
    p.add_argument("--fit-result", metavar="FILE", default=None,
                   help="JSON with fitted values incl. switch.<trial>.t_on/t_off "
                        "(musclebench compare --output)")
    p.add_argument("--fit", action="store_true",
                   help="fit the reference combination now (musclebench.fit) for the "
                        "model-based estimate")
    p.add_argument("--no-calibrate", action="store_true",
                   help="skip the simulated detection-delay calibration")
    p.add_argument("--replicates", type=int, default=5,
                   help="noisy simulations per trial for the calibration (default 5)")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                   help="also a residual bootstrap with N replicates for the change points")
    p.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    add_output_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from ..analyses import load_fit_values
    from . import _analysis as _cli
    from ..analyses.emd import COLUMNS, DetectorSettings, emd, emd_figure
    from ..data.dataset import load_dataset

    ds = load_dataset(args.path)
    values, source = None, None
    if args.fit_result:
        fv = load_fit_values(args.fit_result)
        values, source = dict(fv.values), fv.source
    elif args.fit:
        values, source = _fit_now(ds, args.seed)
    res = emd(ds, values, calibrate=not args.no_calibrate,
              settings=DetectorSettings(bootstrap=args.bootstrap), replicates=args.replicates,
              seed=args.seed, model_source=source)
    rows = res.rows()
    _cli.write_outputs(args.output, "emd", res.to_dict(), rows,
                       {"emd": emd_figure(res)} if args.output else {}, _cli.settings_of(args))
    if args.format == "json":
        import json
        from ..files import _json_default
        emit(json.dumps(res.to_dict(), indent=2, default=_json_default) + "\n")
        return 0
    emit_rows(rows, args.format, COLUMNS)
    if args.format == "table":
        emit("EMD [ms] = estimate - nominal (t_on %g s, t_off %g s). onset/fall: model-free "
             "change points of force rise/fall (se: 68 %% profile half-width); calibrated: "
             "wide-window change point minus its detection delay simulated with %s; model: "
             "fitted switching times%s; lag: onset/fall change point - calibrated switch.\n"
             % (res.protocol.t_on, res.protocol.t_off, res.reference_model or "(not calibrated)",
                f" from {source}" if source else " (none given)"))
    return 0


def _fit_now(ds, seed):
    """Fit the reference combination with the comparison's fitter (8 starts)."""
    from ..analyses import DEFAULT_COMBINATION
    from ..analyses.emd import fit_switching
    from ..registry import combination

    comb = combination(*DEFAULT_COMBINATION)
    return fit_switching(ds, comb, starts=8, seed=seed), f"fit_problem({comb.name}, 8 starts)"
