"""Command line interface: ``delta-arc <subcommand>``; heavy work lives in the library."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from delta_arc.errors import DeltaArcError


def get_argument_parser() -> argparse.ArgumentParser:
    """Builds the ``delta-arc`` parser with one subparser per subcommand."""
    parser = argparse.ArgumentParser(
        prog="delta-arc",
        description="Adaptive robust control of a Delta robot under fuzzy uncertainty.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_design_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line; returns the process exit status."""
    parser = get_argument_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DeltaArcError as exc:
        print(f"delta-arc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"delta-arc {args.command}: interrupted", file=sys.stderr)
        return 130


# --- design -------------------------------------------------------------------------------------


def _add_design_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("design", help="fuzzy optimal design of the robust gain gamma (Table 2)")
    p.set_defaults(func=_cmd_design)


def _cmd_design(args: argparse.Namespace) -> int:
    raise DeltaArcError("design is not available yet")


if __name__ == "__main__":
    raise SystemExit(main())
