"""``musclebench simulate``: one isometric contraction experiment (ICE) of one combination.

Writes the columns time, F_MTC, l_CE, v_CE, q, F_CE, F_PEE, F_SEE, F_SDE (SI units, v < 0
shortening) as CSV or JSON to stdout, or atomically to ``--output``.
"""
from __future__ import annotations

import argparse
import json
from typing import Any

from typing import TYPE_CHECKING

from ..data.literature import REFERENCE_COMBINATION
from ._common import add_list, emit, parse_assignments

if TYPE_CHECKING:  # heavy imports happen in run(), so ``musclebench --help`` stays fast
    import numpy as np

#: Output columns, in order.
OUTPUT_COLUMNS = ("time", "F_MTC", "l_CE", "v_CE", "q", "F_CE", "F_PEE", "F_SEE", "F_SDE")
#: Units of the output columns.
UNITS = {"time": "s", "F_MTC": "N", "l_CE": "m", "v_CE": "m/s", "q": "1", "F_CE": "N",
         "F_PEE": "N", "F_SEE": "N", "F_SDE": "N"}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` command."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate one isometric contraction experiment",
        description=("Simulate one isometric contraction experiment (ICE) of one combination and write "
                    "time, F_MTC, l_CE, v_CE, q, F_CE, F_PEE, F_SEE, F_SDE (SI units, v < 0 "
                    "shortening) as CSV or JSON."),
    )
    for role, default in zip(("activation", "eccentric", "series"), REFERENCE_COMBINATION):
        p.add_argument(f"--{role}", default=default, metavar="NAME",
                       help=f"{role} sub-model (default {default})")
    p.add_argument("--preset", default="piglet", metavar="NAME",
                   help="parameter preset (default piglet; 'none' for the plugin defaults)")
    p.add_argument("--l-mtc", type=float, required=True, metavar="METRES",
                   help="fixed MTC length [m], e.g. 0.0615")
    p.add_argument("--t-on", type=float, default=0.1, metavar="S",
                   help="stimulation on [s] (default 0.1)")
    p.add_argument("--t-off", type=float, default=1.1, metavar="S",
                   help="stimulation off [s] (default 1.1)")
    p.add_argument("--t-end", type=float, default=1.5, metavar="S",
                   help="end of the simulation [s] (default 1.5)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S",
                   help="output sample interval [s] (default 0.001)")
    add_list(p, "--set", nargs="+", metavar="NAME=VALUE", assignments=True,
             help="override parameters by qualified name, e.g. --set activation.m=12 "
                  "(repeat or comma-separate)")
    p.add_argument("--format", choices=("csv", "json"), default="csv",
                   help="output format (default csv)")
    p.add_argument("--output", "-o", metavar="FILE",
                   help="write to FILE (atomically) instead of stdout")
    p.add_argument("--backend", choices=("auto", "compiled", "python"), default="auto",
                   help="the combination's compiled kernel (auto, compiled) or the same "
                        "kernel source uncompiled (python: slow, for debugging)")
    p.set_defaults(func=run)


def _csv(cols: dict[str, "np.ndarray"]) -> str:
    import numpy as np

    lines = [",".join(OUTPUT_COLUMNS)]
    data = np.column_stack([cols[c] for c in OUTPUT_COLUMNS])
    lines += [",".join(repr(float(x)) for x in row) for row in data]
    return "\n".join(lines) + "\n"


def _json(cols: dict[str, "np.ndarray"], meta: dict[str, Any]) -> str:
    payload = dict(meta)
    payload["units"] = UNITS
    payload["columns"] = {c: [float(x) for x in cols[c]] for c in OUTPUT_COLUMNS}
    return json.dumps(payload, indent=1) + "\n"


def run(args: argparse.Namespace) -> int:
    """Build the combination and parameters, simulate, write the columns."""
    from ..registry import combination
    from ..registry import get_registry
    from ..files import atomic_write
    from ..simulate import Protocol, simulate_ice

    reg = get_registry()
    comb = combination(args.activation, args.eccentric, args.series, registry=reg)
    preset = None if args.preset.lower() == "none" else reg.preset(args.preset)
    params = comb.parameters(preset, parse_assignments(args.set))
    protocol = Protocol(t_on=args.t_on, t_off=args.t_off, t_end=args.t_end)
    from ._analysis import check_lengths

    check_lengths(comb, params, [args.l_mtc])
    import numpy as np

    # round away the float noise of k·dt so the CSV says 0.15, not 0.15000000000000002
    times = np.round(protocol.times(args.dt), 12)
    times = times[times <= protocol.t_end]
    backend = "python" if args.backend == "python" else "compiled"
    res = simulate_ice(comb, params, args.l_mtc, protocol, times=times, backend=backend)
    cols = res.columns()
    if args.format == "json":
        meta = {
            "combination": comb.name,
            "preset": preset.name if preset is not None else None,
            "backend": backend,
            "l_MTC": float(args.l_mtc),
            "protocol": {"t_on": protocol.t_on, "t_off": protocol.t_off,
                         "t_end": protocol.t_end, "dt": args.dt},
            "parameters": params.flat(),
        }
        text = _json(cols, meta)
    else:
        text = _csv(cols)
    if args.output:
        atomic_write(args.output, text)
    else:
        emit(text)
    return 0
