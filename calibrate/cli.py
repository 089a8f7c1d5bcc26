"""The ``calibrate`` command line.

Sub-commands live in :mod:`calibrate.commands`, one module each; every module exposes
``register(subparsers)``.  A :class:`UserError` raised by a command is printed as a one-line
message (naming the file, key or column at fault) with exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from calibrate import __version__
from calibrate import commands as _commands
from calibrate.errors import UserError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="calibrate",
        description="Calibrate DEM parameters of granular materials from lab measurements.",
    )
    parser.add_argument("--version", action="version", version=f"calibrate {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(_commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"calibrate.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        result = args.func(args)
    except UserError as exc:
        print(f"calibrate {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
