"""``musclebench datasets``: check, list, plot, import and generate ICE datasets.

Examples
--------
::

    musclebench datasets check datasets/piglet
    musclebench datasets list datasets/piglet --format json
    musclebench datasets import-digitized PIGLET_DIR out/guenther
    musclebench datasets import-herzog CAT_DIR out/cat
    musclebench datasets plot datasets/piglet --output piglet.png --overlay
    musclebench datasets generate-piglet datasets/piglet --seed 2016
    musclebench datasets new --template meta.toml
    musclebench datasets new mine --from ice.csv --metadata meta.toml --time-unit ms \
        --force-unit mN --lengths 52.3 56.0 61.5 --length-unit mm

``PIGLET_DIR`` and ``CAT_DIR`` are the published measured curves, which this repository does
not ship (where to get them: docs/datasets.md, "Measured data (not shipped)").
"""
from __future__ import annotations

import argparse
from pathlib import Path

from ._common import add_format, add_list, emit, emit_rows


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

    _register_new(sub)

    g = sub.add_parser("generate-piglet",
                       help="regenerate the embedded synthetic piglet dataset (byte for byte)")
    g.add_argument("dest", metavar="DEST", help="dataset directory to write")
    g.add_argument("--seed", type=int, default=None, help="random seed (default 2016)")
    g.set_defaults(func=_generate)


NEW_EPILOG = """\
layouts: wide (a time column and one force column per trial; one table with a column per
length, or one file per trial; lengths from --lengths in file and column order), long (a
--trial-column and/or --length-column; one force column), MATLAB .mat (the column options
name variables; a matrix holds one trial per column). Columns are header names or 1-based
indices. Units in a header ("time (ms)", "F [mN]", "time_ms") are used (an option must agree);
a unit that is not read ("F (g)", "time (min)") is refused, and times without a unit that are
implausible as seconds too. Times of --t-on/--t-off/--t-end are in seconds. Nothing is written
unless the dataset validates. Format and a worked example: docs/datasets.md.
"""


def _register_new(sub) -> None:
    n = sub.add_parser(
        "new", help="make a dataset from your own recordings (CSV/TXT tables, .mat files)",
        description="Make a dataset directory from lab-style tables or MATLAB files.",
        epilog=NEW_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    n.add_argument("dest", metavar="DEST", nargs="?", help="dataset directory to write")
    n.add_argument("--from", dest="sources", nargs="+", metavar="FILE",
                   help="source files: .csv/.txt/.tsv tables or .mat files")
    n.add_argument("--template", metavar="FILE",
                   help="write a commented metadata template to FILE and stop")
    n.add_argument("--metadata", metavar="FILE", help="metadata TOML (the filled-in template)")
    n.add_argument("--force", action="store_true",
                   help="replace an existing dataset at DEST (or an existing --template FILE)")
    g = n.add_argument_group("columns (header names or 1-based indices; .mat: variable names)")
    g.add_argument("--time-column", metavar="COL",
                   help="time column (default: the one named time or t, else the first)")
    g.add_argument("--force-columns", "--force-column", nargs="+", metavar="COL",
                   help="force column(s), one trial each (default: every other column)")
    g.add_argument("--trial-column", metavar="COL", help="trial id column (long layout)")
    g.add_argument("--length-column", metavar="COL",
                   help="MTC length column, constant within a trial (long layout; .mat: a "
                        "scalar or one value per force column)")
    add_list(g, "--lengths", nargs="+", metavar="L",
             help="MTC length of each trial in --length-unit, in file and column order "
                  "(spaces or commas)")
    add_list(g, "--trial-ids", nargs="+", metavar="ID",
             help="trial ids in the same order (default: column names or file names)")
    u = n.add_argument_group("units (converted to s, N, m)")
    u.add_argument("--time-unit", choices=("s", "ms", "us"), type=_micro,
                   help="default: header, else s (us: microseconds, also spelt µs)")
    u.add_argument("--force-unit", choices=("N", "mN", "kN"), help="default: header, else N")
    u.add_argument("--length-unit", choices=("m", "cm", "mm"), help="default: header, else m")
    r = n.add_argument_group("reading text tables")
    r.add_argument("--delimiter", choices=("comma", "semicolon", "tab", "whitespace"),
                   help="default: sniffed")
    r.add_argument("--no-header", dest="header", action="store_false",
                   help="no header row: give columns by index")
    r.add_argument("--skip-rows", type=int, default=0, metavar="N",
                   help="lines to skip before the header (a preamble)")
    r.add_argument("--decimal-comma", action="store_true", help="numbers written like 1,5")
    m = n.add_argument_group("metadata (override --metadata FILE)")
    for name, what in (("name", "short identifier"), ("description", "what the data are"),
                       ("citation", "whom to cite"), ("licence", "licence or its absence"),
                       ("provenance", "where the data came from, what was done to them"),
                       ("species", "e.g. rat"), ("muscle", "e.g. soleus"),
                       ("preset", "registered parameter preset for start values")):
        m.add_argument(f"--{name}", metavar="TEXT" if name != "preset" else "NAME", help=what)
    for name in ("t_on", "t_off", "t_end"):
        m.add_argument(f"--{name.replace('_', '-')}", type=float, metavar="S",
                       help={"t_on": "stimulation on [s]", "t_off": "stimulation off [s]",
                             "t_end": "end of the trials [s] (default: last sample)"}[name])
    add_list(m, "--set", "--fix", dest="set", nargs="+", metavar="NAME=VALUE",
             assignments=True, help="parameters held at these values when fitting "
             "([fixed_parameters]), e.g. --set ce.F_max=30,series.l_SEE0=0.045")
    m.add_argument("--synthetic", action="store_true", default=None,
                   help="the data are simulated, not measured")
    n.set_defaults(func=_new)


def _micro(text: str) -> str:
    """``µs`` (micro sign or Greek mu) spelt ``us``, for the choices of ``--time-unit``."""
    return text.replace("\u00b5", "u").replace("\u03bc", "u")


def _new(args: argparse.Namespace) -> int:
    from ..data.tabular import TableOptions, merge_metadata, new_dataset, read_metadata, \
        write_template
    from ..errors import DatasetError
    from ..files import printable
    from ._common import parse_assignments

    if args.template:
        if args.dest or args.sources or args.metadata:
            raise DatasetError("--template FILE only writes the metadata template; fill it in, "
                               "then run datasets new DEST --from FILE ... --metadata FILE")
        p = write_template(args.template, overwrite=args.force)
        emit(f"wrote {printable(p)}: fill in the REQUIRED fields, then run "
             f"musclebench datasets new DEST --from FILE ... --metadata {printable(p)}\n")
        return 0
    if not args.dest:
        raise DatasetError("datasets new: DEST is required (or --template FILE)")
    if not args.sources:
        raise DatasetError("datasets new: --from FILE ... is required (the source files)")
    if args.skip_rows < 0:
        raise DatasetError(f"--skip-rows {args.skip_rows}: must be non-negative")
    lengths = None
    if args.lengths:
        lengths = []
        for part in (x for item in args.lengths for x in item.split(",") if x.strip()):
            try:
                lengths.append(float(part))
            except ValueError:
                raise DatasetError(f"--lengths {part!r}: not a number") from None
    options = TableOptions(
        time_column=args.time_column, force_columns=args.force_columns,
        trial_column=args.trial_column, length_column=args.length_column, lengths=lengths,
        trial_ids=args.trial_ids, time_unit=args.time_unit, force_unit=args.force_unit,
        length_unit=args.length_unit, delimiter=args.delimiter, header=args.header,
        skip_rows=args.skip_rows, decimal_comma=args.decimal_comma)
    base = read_metadata(args.metadata) if args.metadata else {}
    over = {k: getattr(args, k) for k in ("name", "description", "citation", "licence",
                                          "provenance", "species", "muscle", "preset",
                                          "synthetic")}
    over["protocol"] = {k: getattr(args, k) for k in ("t_on", "t_off", "t_end")}
    over["fixed_parameters"] = parse_assignments(args.set, "--set") or None
    meta = merge_metadata(base, over)
    if not meta.get("protocol"):
        meta.pop("protocol", None)
    report = new_dataset(args.sources, args.dest, meta, options, overwrite=args.force,
                         metadata_source=Path(args.metadata).name if args.metadata else None)
    for line in report.actions:
        emit(printable(line) + "\n")
    emit(f"check it with: musclebench datasets check {printable(args.dest)}\n")
    return 0


def _check(args: argparse.Namespace) -> int:
    from ..data.model_checks import load_checked
    from ..data.summary import summary_line
    from ..files import printable

    ds = load_checked(args.path)  # the format and the sub-models: DatasetError lists every
    # problem; main() exits 2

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
    from ..files import printable, safe_filename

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
