"""``delta-arc study``: studies beyond the paper (``robustness``)."""

from __future__ import annotations

import argparse
import sys

from delta_arc.cli.options import (
    add_executor_options,
    add_out_option,
    add_quick_option,
    add_quiet_option,
    executor_from_args,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``study`` and its studies."""
    p = sub.add_parser(
        "study",
        help="studies beyond the paper: 'robustness' (margins under real sensing and actuation)",
        description="Runs a study and writes its figures, report.md and data into --out.",
    )
    studies = p.add_subparsers(dest="study", required=True, metavar="STUDY")
    r = studies.add_parser(
        "robustness",
        help="delay, noise, encoder and control-rate margins of ARC, C1+C2, PD, sliding mode",
        description=(
            "Bisects, per controller (ARC at the five Table 2 gammas, C1 + C2, PD, the "
            "sliding-mode example), the largest sensing delay (in ms, at each control rate "
            "tried: 4, 4.44, 5 and 8 kHz) and angle noise, the coarsest encoder and the lowest "
            "control rate with realistic sensing it still tracks with; "
            "writes margins.json, report.md and the figures margin_vs_gamma and error_vs_noise."
        ),
    )
    add_out_option(r)
    add_quick_option(r, "short runs, 4 bisection steps, delays at 4 and 8 kHz (~1 min)")
    add_executor_options(r)
    r.add_argument(
        "--sliding-mode",
        metavar="FILE",
        help="the sliding-mode controller file (default: examples/sliding_mode.py of the repo)",
    )
    add_quiet_option(r)
    r.set_defaults(func=run_robustness)


def run_robustness(args: argparse.Namespace) -> int:
    """Runs ``study robustness``."""
    from delta_arc.studies.robustness import RobustnessSettings, margins_table, robustness

    executor, address, workers = executor_from_args(args)
    settings = RobustnessSettings.quick() if args.quick else RobustnessSettings()

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"delta-arc study robustness: {line}", file=sys.stderr, flush=True)

    result = robustness(
        args.out,
        settings,
        executor=executor,
        dask=address,
        max_workers=workers,
        sliding_mode=args.sliding_mode,
        log=progress,
    )
    print(margins_table(result.margins), end="")
    print(f"{result.runs} runs, wall time {result.wall_time_s:.1f} s")
    print(f"report: {result.out_dir / 'report.md'}")
    return 0
