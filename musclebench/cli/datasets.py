"""``musclebench datasets``: check, list, plot, import and generate ICE datasets.

Examples
--------
::

    musclebench datasets check datasets/piglet
    musclebench datasets list datasets/piglet --format json
    musclebench datasets import-digitized ../shared/research-data/guenther2007-piglet out/guenther
    musclebench datasets import-herzog ../shared/research-data/herzog-leonard2002-cat-soleus out/cat
    musclebench datasets plot datasets/piglet --output piglet.png --overlay
    musclebench datasets generate-piglet datasets/piglet --seed 2016
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ._common import add_format, emit, emit_rows


def register(subparsers) -> None:
    p = subparsers.add_parser("datasets", help="check, list, plot, import and generate datasets",
                              description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="datasets_command", metavar="SUBCOMMAND")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    c = sub.add_parser("check", help="validate a dataset; print OK and a summary or every problem")
    c.add_argument("path", metavar="PATH", help="dataset directory")
    c.set_defaults(func=_check)

    ls = sub.add_parser("list", help="one row per trial: id, l_MTC, points, t range, peak force")
    ls.add_argument("path", metavar="PATH", help="dataset directory")
    add_format(ls)
    ls.set_defaults(func=_list)

    imp = sub.add_parser("import-digitized",
                         help="import the digitised Günther et al. 2007 piglet ICEs")
    imp.add_argument("src", metavar="SRC",
                     help="guenther2007-piglet/isometric directory (or its parent)")
    imp.add_argument("dest", metavar="DEST", help="dataset directory to write")
    imp.set_defaults(func=_import_digitized)

    hz = sub.add_parser("import-herzog",
                        help="import the isometric cat soleus trials of Herzog & Leonard 2002")
    hz.add_argument("src", metavar="SRC", help="herzog-leonard2002-cat-soleus directory")
    hz.add_argument("dest", metavar="DEST", help="dataset directory to write")
    hz.add_argument("--t-end", type=float, default=None,
                    help="end of the imported window in s (default 7.0, at most 7.5)")
    hz.set_defaults(func=_import_herzog)

    pl = sub.add_parser("plot", help="plot force over time, one panel per length or overlaid")
    pl.add_argument("path", metavar="PATH", help="dataset directory")
    pl.add_argument("--output", "-o", metavar="FILE",
                    help="FILE.png, .svg or .pdf (default <dataset name>.png here)")
    pl.add_argument("--overlay", action="store_true", help="all trials in one panel")
    pl.add_argument("--trials", nargs="+", metavar="ID", help="only these trials")
    pl.set_defaults(func=_plot)

    g = sub.add_parser("generate-piglet",
                       help="regenerate the embedded synthetic piglet dataset (byte for byte)")
    g.add_argument("dest", metavar="DEST", help="dataset directory to write")
    g.add_argument("--seed", type=int, default=None, help="random seed (default 2016)")
    g.set_defaults(func=_generate)


def _check(args: argparse.Namespace) -> int:
    from ..data.dataset import load_dataset
    from ..data.summary import summary_line

    ds = load_dataset(args.path)  # DatasetError lists every problem; main() exits 2
    from ..report.files import printable

    emit(printable(summary_line(ds)) + "\n")
    for tid, note in ds.metadata.notes.items():
        emit(f"  note {printable(tid)}: {printable(note)}\n")
    return 0


def _list(args: argparse.Namespace) -> int:
    from ..data.dataset import load_dataset
    from ..data.summary import COLUMNS, summary, trial_rows

    ds = load_dataset(args.path)
    rows = trial_rows(ds)
    if args.format == "table":
        emit(f"{ds.name}: {len(rows)} trials ({'synthetic' if ds.synthetic else 'measured'})\n")
    emit_rows(rows, args.format, COLUMNS, extra={"dataset": summary(ds)})
    return 0


def _print_report(report) -> None:
    for line in report.actions:
        emit(line + "\n")


def _import_digitized(args: argparse.Namespace) -> int:
    from ..data.importers import import_guenther2007

    _print_report(import_guenther2007(args.src, args.dest))
    return 0


def _import_herzog(args: argparse.Namespace) -> int:
    from ..data.importers import HERZOG_T_END, import_herzog2002

    t_end = HERZOG_T_END if args.t_end is None else args.t_end
    _print_report(import_herzog2002(args.src, args.dest, t_end=t_end))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from ..data.dataset import load_dataset
    from ..data.plot import save_plot

    ds = load_dataset(args.path)
    from ..report.files import printable, safe_filename

    out = Path(args.output) if args.output else Path(f"{safe_filename(ds.name)}.png")
    save_plot(ds, out, overlay=args.overlay, trials=args.trials)
    emit(f"wrote {printable(out)}\n")
    return 0


def _generate(args: argparse.Namespace) -> int:
    from ..data.dataset import write_dataset
    from ..data.synthetic import PIGLET_SEED, piglet_synthetic

    seed = PIGLET_SEED if args.seed is None else args.seed
    ds = write_dataset(piglet_synthetic(seed), args.dest)
    emit(f"wrote {ds.path}: {len(ds)} synthetic trials, {ds.n_points} points, seed {seed}, "
         f"sha256 {ds.sha256()}\n")
    return 0
