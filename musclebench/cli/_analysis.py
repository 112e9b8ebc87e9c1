"""Command-line plumbing shared by the analysis commands (model options, output directory)."""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence

from ..errors import MusclebenchError
from ..analyses import DEFAULT_COMBINATION, dataset_setup, load_fit_values, parse_lengths, \
    resolve_parameters


def add_model_options(parser, lengths: bool = True, dataset: bool = True, fit: bool = True,
                      multi: bool = True) -> None:
    from ._common import add_list

    for role, default in zip(("activation", "eccentric", "series"), DEFAULT_COMBINATION):
        what = {"activation": "activation model", "eccentric": "eccentric branch",
                "series": "series element"}[role]
        if multi:
            add_list(parser, f"--{role}", metavar="NAMES",
                     help=f"{what}s: one result per combination (repeat or comma-separate; "
                          f"default {default})")
        else:
            parser.add_argument(f"--{role}", metavar="NAME", default=None,
                                help=f"{what} (default {default})")
    parser.add_argument("--preset", default=None,
                        help="parameter preset (default: the dataset's, else piglet)")
    add_list(parser, "--set", nargs="+", metavar="NAME=VALUE", assignments=True,
             help="override parameters, e.g. --set activation.m=12 (repeat or "
                  "comma-separate)")
    if dataset:
        parser.add_argument("--dataset", metavar="PATH", default=None,
                            help="take MTC lengths, protocol, preset and fixed parameters "
                                 "from a dataset")
    if lengths:
        add_list(parser, "--l-mtc", metavar="METRES",
                 help="MTC lengths [m] (repeat or comma-separate; default: the eight piglet "
                      "lengths 0.0523..0.0677)")
        parser.add_argument("--t-on", type=float, default=None, help="t_on [s] (default 0.1)")
        parser.add_argument("--t-off", type=float, default=None, help="t_off [s] (default 1.1)")
        parser.add_argument("--t-end", type=float, default=None, help="t_end [s] (default 1.5)")
    if fit:
        parser.add_argument("--fit-result", metavar="FILE", default=None,
                            help="JSON with fitted values (musclebench compare --output, or a "
                                 "FitResult with 'values')")


def add_output_options(parser) -> None:
    from ..cli._common import add_format

    add_format(parser)
    parser.add_argument("--output", metavar="DIR", default=None,
                        help="also write JSON, CSV and figures (PNG) into DIR (atomically)")


def _names(value, default: str) -> list[str]:
    from ._common import as_list

    return as_list(value) or [default]


def combinations_from(args) -> list:
    from ..registry import combinations

    fit_comb = getattr(args, "_fit_combination", None)
    defaults = list(DEFAULT_COMBINATION)
    if fit_comb and not any(getattr(args, r, None) for r in ("activation", "eccentric",
                                                               "series")):
        defaults = fit_comb.split("/")
    combos = combinations(None, _names(args.activation, defaults[0]),
                          _names(args.eccentric, defaults[1]), _names(args.series, defaults[2]))
    check_set_names(args, combos)
    return combos


def check_set_names(args, combos) -> None:
    """A ``--set`` name no selected combination has is refused (not silently dropped)."""
    from ..errors import ParameterError
    from ._common import parse_assignments

    given = parse_assignments(getattr(args, "set", None))
    known = set().union(*(c.specs() for c in combos))
    unknown = [n for n in given if n not in known]
    if unknown:
        raise ParameterError(f"--set: no selected combination ({', '.join(c.name for c in combos)}"
                             f") has parameter(s) {', '.join(unknown)}")


def setup(args) -> dict[str, Any]:
    """Lengths, trial ids, protocol, preset, fixed and override values from the arguments."""
    from ..cli._common import parse_assignments
    from ..simulate import Protocol

    info: dict[str, Any] = {"dataset": None, "fit": None}
    if getattr(args, "dataset", None):
        from ..data.dataset import load_dataset

        ds = load_dataset(args.dataset)
        info.update(dataset_setup(ds))
        info["dataset"] = ds
    else:
        info.update(lengths=None, trial_ids=None, protocol=Protocol(), preset=None, fixed={})
    lengths = parse_lengths(getattr(args, "l_mtc", None))
    if lengths:
        info["lengths"], info["trial_ids"] = lengths, None
    if info["lengths"] is None:
        from ..analyses import PIGLET_LENGTHS

        info["lengths"] = list(PIGLET_LENGTHS)
    prot = info["protocol"]
    if any(getattr(args, k, None) is not None for k in ("t_on", "t_off", "t_end")):
        prot = Protocol(args.t_on if getattr(args, "t_on", None) is not None else prot.t_on,
                        args.t_off if getattr(args, "t_off", None) is not None else prot.t_off,
                        args.t_end if getattr(args, "t_end", None) is not None else prot.t_end)
    info["protocol"] = prot
    if getattr(args, "dt", None) is not None and getattr(args, "command", "") != "design":
        from ._validate import samples

        samples(prot.t_end, args.dt, "--dt", count=len(info["lengths"]))
    if args.preset:
        info["preset"] = args.preset
    if not info["preset"]:
        info["preset"] = "piglet"
    values: dict[str, float] = {}
    if getattr(args, "fit_result", None):
        fv = load_fit_values(args.fit_result)
        info["fit"] = fv
        values.update(fv.parameters())
        args._fit_combination = fv.combination
    values.update(parse_assignments(getattr(args, "set", None)))
    info["values"] = values
    return info


def check_fit_trials(values, trial_ids, source: str) -> None:
    """Fitted per-trial switching times (``switch.<trial>.t_on``), where they replace the
    nominal ones, must be there for every trial of the dataset: a fit of other trials is
    refused, not silently replaced by the nominal times."""
    from ..errors import ParameterError

    fitted = {k[len("switch."):].rsplit(".", 1)[0] for k in values
              if k.startswith("switch.") and k.endswith((".t_on", ".t_off")) and k.count(".") >= 2}
    missing = [t for t in trial_ids or () if t not in fitted]
    if fitted and missing:
        raise ParameterError(f"--fit-result {source}: no fitted switching times for trial(s) "
                             f"{', '.join(missing)} of the dataset (the fit has "
                             f"{', '.join(sorted(fitted))}); was it fitted to another "
                             "dataset?")


def parameters_for(comb, info):
    params = resolve_parameters(comb, info["preset"], info["values"], info["fixed"])
    check_lengths(comb, params, info.get("lengths") or ())
    return params


def check_lengths(comb, params, lengths, option: str = "--l-mtc") -> None:
    """Refuse MTC lengths without a usable static equilibrium (before any simulation)."""
    from ..data.plausibility import length_problem
    from ..errors import ProtocolError

    for l_mtc in lengths:
        error, _ = length_problem(comb, params, float(l_mtc))
        if error:
            raise ProtocolError(f"{option} ({comb.name}): {error}")


def write_outputs(outdir: Optional[str], stem: str, payload: dict, rows: Sequence[dict],
                  figures: dict[str, Any], settings: dict) -> list[str]:
    """JSON (with provenance), CSV of ``rows`` and PNG figures into ``outdir``, atomically."""
    if not outdir:
        return []
    from ..cli._common import format_csv
    from ..files import atomic_write, write_json
    from ..provenance import provenance

    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise MusclebenchError(f"--output {out}: exists and is not a directory")
    written = []
    doc = dict(payload)
    doc["provenance"] = provenance(settings)
    write_json(out / f"{stem}.json", doc)
    written.append(str(out / f"{stem}.json"))
    if rows:
        cols = list(dict.fromkeys(k for r in rows for k in r))
        atomic_write(out / f"{stem}.csv", format_csv(rows, cols))
        written.append(str(out / f"{stem}.csv"))
    for name, fig in figures.items():
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        atomic_write(out / f"{name}.png", buf.getvalue())
        written.append(str(out / f"{name}.png"))
    return written


def settings_of(args, skip: Iterable[str] = ("func", "quiet")) -> dict:
    return {k: v for k, v in vars(args).items() if k not in skip and not k.startswith("_")}
