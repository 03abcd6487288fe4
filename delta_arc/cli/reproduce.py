"""``delta-arc reproduce``: the paper in one command (Table 2, figures 3-12, report.md)."""

from __future__ import annotations

import argparse
import os
import sys

from delta_arc.cli.options import (
    add_executor_options,
    add_out_option,
    add_quick_option,
    add_quiet_option,
    executor_from_args,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``reproduce``."""
    p = sub.add_parser(
        "reproduce",
        help="the paper in one command: Table 2, figures 3-12, report.md with every claim",
        description=(
            "Runs the paper's simulations (main run, C1+C2, five gammas, uncertainty grids, a "
            "Monte Carlo over the fuzzy sets) and writes figures, tables and report.md."
        ),
    )
    add_out_option(p)
    add_quick_option(p, "coarse grids and short runs (~1 min)")
    add_executor_options(p, workers=False)
    p.add_argument(
        "--video",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="render the main run's video.mp4 (default: on; --no-video to skip)",
    )
    add_quiet_option(p, "no progress bars")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``reproduce``."""
    import dataclasses

    from delta_arc.studies.reproduce import ReproduceSettings, reproduce

    settings = ReproduceSettings.quick() if args.quick else ReproduceSettings()
    if not args.video:
        settings = dataclasses.replace(settings, video=False)
    executor, address, _ = executor_from_args(args)
    live = not args.quiet and sys.stderr.isatty()
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        from delta_arc.errors import OutputError

        raise OutputError(args.out, "is a file, not a directory", "choose a directory for --out")
    if not args.quiet and not live:
        mode = "quick" if args.quick else "full"
        print(
            f"delta-arc reproduce: running the {mode} reproduction into {args.out}", file=sys.stderr
        )
    result = reproduce(args.out, settings, executor=executor, dask=address, progress=live)
    print(f"{result.headline()}; wall time {result.wall_time_s:.1f} s")
    mark = " (indicative)" if result.indicative else ""
    for c in result.claims:
        print(f"  [{'holds' if c.holds else 'FAILS'}{mark}] {c.source}: {c.claim}")
    print(f"report: {result.out_dir / 'report.md'}")
    return 0
