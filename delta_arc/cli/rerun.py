"""``delta-arc rerun``: a run directory's scenario.toml, run again into a new directory."""

from __future__ import annotations

import argparse
import sys

from delta_arc.cli.options import add_run_output_options, outputs_from_args
from delta_arc.cli.simulate import check_run_outputs, report_run, save_screenshot


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``rerun``."""
    p = sub.add_parser(
        "rerun",
        help="run a run directory's scenario.toml again (with --set changes) into a new --out",
        description=(
            "Loads RUN_DIR/scenario.toml (the resolved scenario of that run), applies --set and "
            "runs it into --out with simulate's outputs. On the same machine and versions the "
            "log is bit for bit the original; a version difference is reported."
        ),
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run directory written by simulate")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change a scenario value, e.g. --set controller.gamma=12.54 (repeatable; a path "
        "is relative to the working directory)",
    )
    add_run_output_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``rerun``."""
    from delta_arc.outputs import rerun as rr
    from delta_arc.sim import scenario as sc

    original = rr.run_scenario(args.run_dir)  # refused before the heavy imports
    overrides = sc.resolve_paths(dict(sc.parse_override(text) for text in args.set))
    original.with_overrides(overrides)
    check_run_outputs(args)
    from delta_arc.outputs.progress import Progress
    from delta_arc.outputs.run_dir import simulate_phases

    outputs = outputs_from_args(args)
    display = Progress("rerun", simulate_phases(outputs), quiet=args.quiet)
    done = rr.rerun(
        args.run_dir, args.out, outputs, overrides, progress=display, overwrite=args.overwrite
    )
    if done.differences:
        print(
            "delta-arc rerun: versions differ from the original run "
            f"({rr.format_differences(done.differences)}): results may differ in the last bits",
            file=sys.stderr,
        )
    save_screenshot(args, done.written)
    return report_run("rerun", args, done.result, done.written)
