"""The ``musclebench`` command line: one module per command.

Every command module defines ``register(subparsers)``, which adds its parser and sets
``func(args) -> int``. User errors (:class:`musclebench.MusclebenchError`) are printed as one
message and exit non-zero; no traceback. ``--version`` and ``--quiet`` are added here, the
latter to every command too (``musclebench --quiet compare ...`` and ``musclebench compare ...
--quiet`` are the same).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence

from .. import __version__
from ..errors import MusclebenchError

#: Command modules, in the order ``musclebench --help`` lists them.
COMMANDS = (
    "plugins", "simulate", "datasets", "compare", "profile", "recover", "sensitivity", "emd",
    "design", "velocities",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="musclebench",
        description="Rank Hill-type muscle sub-models against isometric contraction experiments.",
    )
    parser.add_argument("--version", action="version", version=f"musclebench {__version__}")
    parser.add_argument("--quiet", "-q", action="store_true",
                        help="no progress and no informational messages on stderr (warnings "
                             "and errors are still shown); also an option of every command")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    _add_quiet(sub)
    return parser


def _add_quiet(subparsers: argparse._SubParsersAction) -> None:
    """``--quiet`` on every (sub)command parser; SUPPRESS keeps a command parser's default
    from overwriting a ``--quiet`` given before the command."""
    for p in subparsers.choices.values():
        if "--quiet" not in p._option_string_actions:
            p.add_argument("--quiet", "-q", action="store_true", default=argparse.SUPPRESS,
                           help="no progress or informational messages on stderr")
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                _add_quiet(action)


class Terminated(BaseException):
    """SIGTERM received (raised in the main thread, like KeyboardInterrupt for SIGINT)."""


def _on_sigterm(signum, frame):  # pragma: no cover - exercised in a subprocess test
    raise Terminated()


def _show_warning(message, category, filename, lineno, file=None, line=None):
    from ..files import printable

    print(f"musclebench: warning: {printable(message)}", file=sys.stderr)


def main(argv: Optional[Sequence[str]] = None) -> int:
    import signal
    import threading
    import warnings

    from ._common import set_quiet
    from ._validate import check, output_lock_dir

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    old_term = None
    if threading.current_thread() is threading.main_thread():
        old_term = signal.signal(signal.SIGTERM, _on_sigterm)
    from ..errors import DatasetWarning

    old_show = warnings.showwarning
    old_filters = warnings.filters[:]
    warnings.filterwarnings("always", category=DatasetWarning)
    warnings.showwarning = _show_warning
    lock = None
    set_quiet(getattr(args, "quiet", False))
    try:
        check(args)  # every option, before any work (UsageError: exit 2)
        lock_dir = output_lock_dir(args)
        if lock_dir is not None:
            from ..files import OutputLock

            lock = OutputLock(lock_dir).acquire()
        return int(args.func(args) or 0)
    except MusclebenchError as exc:
        from ..files import printable

        msg = "\n".join(printable(line) for line in str(exc).split("\n"))
        print(f"musclebench: error: {msg}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("musclebench: interrupted" + _kept(args), file=sys.stderr)
        return 130
    except Terminated:
        print("musclebench: terminated" + _kept(args), file=sys.stderr)
        return 143
    except BrokenPipeError:
        return 0
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"musclebench: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except RecursionError:
        print("musclebench: error: input nested too deeply", file=sys.stderr)
        return 2
    finally:
        if lock is not None:
            lock.release()
        set_quiet(False)
        warnings.showwarning = old_show
        warnings.filters[:] = old_filters
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)


def _kept(args) -> str:
    if getattr(args, "command", None) == "compare" and getattr(args, "output", None):
        return (f"; finished fits are kept in {args.output}/fits (rerun with --resume to "
                "continue)")
    return ""


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
