"""The ``musclebench`` command line: one module per command.

Every command module defines ``register(subparsers)``, which adds its parser and sets
``func(args) -> int``. User errors (:class:`musclebench.MusclebenchError`) are printed as one
message and exit non-zero; no traceback.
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
    "plugins", "simulate", "datasets", "compare", "sensitivity", "emd", "design", "velocities",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="musclebench",
        description="Rank Hill-type muscle sub-models against isometric contraction experiments.",
    )
    parser.add_argument("--version", action="version", version=f"musclebench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"{__name__}.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{name}":
                continue  # command not built yet
            raise
        module.register(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except MusclebenchError as exc:
        print(f"musclebench: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("musclebench: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
