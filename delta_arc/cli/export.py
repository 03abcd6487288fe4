"""``delta-arc export``: a run's log, or a sweep's or comparison's table, as CSV or Parquet."""

from __future__ import annotations

import argparse

from delta_arc.cli.options import add_overwrite_option


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``export``."""
    p = sub.add_parser(
        "export",
        help="a run's log (or a sweep's table) as CSV or Parquet",
        description=(
            "Writes RUN_DIR's log as one row per logged tick, units in the column names and one "
            "column per joint of a vector signal; for a sweep or comparison directory, its table."
        ),
    )
    p.add_argument("source", metavar="RUN_DIR", help="a run, sweep or comparison directory")
    p.add_argument(
        "--format",
        choices=("csv", "parquet"),
        help="file format (default: --out's suffix, else csv)",
    )
    p.add_argument(
        "--out", metavar="FILE", help="file to write (default: RUN_DIR/log.csv or .parquet)"
    )
    p.add_argument("--qpos", action="store_true", help="also export MuJoCo's qpos columns")
    add_overwrite_option(p, "an existing --out")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``export``."""
    from delta_arc.outputs.export import export

    print(export(args.source, args.format, args.out, qpos=args.qpos, overwrite=args.overwrite))
    return 0
