"""``uavloc <command> ...``: the runtime's command line (numpy + onnxruntime; no torch)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from uavloc import __version__
from uavloc.errors import UavlocError

# Each entry: module with ``add_parser(subparsers)`` that sets ``func`` on its parser.
COMMAND_MODULES = (
    "uavloc.segments.cli",
    "uavloc.model_cli",
    "uavloc.localization.cli",
    "uavloc.landing.cli",
    "uavloc.navigation.cli",
    "uavloc.detect.cli",
    "uavloc.tracking.cli",
    "uavloc.instseg.cli",
)


def build_parser() -> argparse.ArgumentParser:
    import importlib

    parser = argparse.ArgumentParser(prog="uavloc", description=__doc__)
    parser.add_argument("--version", action="version", version=f"uavloc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="<command>")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parse and run; user-facing errors print one line and return 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UavlocError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:  # from open() and the like; one without a file name says it itself
        detail = f"{exc.filename}: no such file or folder" if exc.filename else str(exc)
        print(f"error: {detail}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
