"""``delta-arc compare``: several controllers on the same scenario and seeds, one report."""

from __future__ import annotations

import argparse
import sys

from delta_arc.cli.options import (
    add_executor_options,
    add_out_option,
    add_overwrite_option,
    add_quiet_option,
    add_scenario_options,
    executor_from_args,
    scenario_overrides,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``compare``."""
    p = sub.add_parser(
        "compare",
        help="several controllers on the same scenario and seeds: table, figures, report.md",
        description=(
            "Runs every controller of --controllers on the same scenario (and seeds) and writes "
            "comparison.csv/.parquet, table.md, overlay figures (joint error, Cartesian error, "
            "torque, each controller's own signals; PNG and PDF) and report.md into --out."
        ),
    )
    p.add_argument(
        "--controllers",
        required=True,
        metavar="K1,K2,...",
        help="controller kinds, comma-separated: arc, nominal, pd, a plugin's name, "
        "package.module:Class or path/to/file.py:Class",
    )
    add_scenario_options(p, controller=False)  # --controllers names them
    p.add_argument(
        "--seeds", type=int, default=1, metavar="N", help="runs per controller, run.seed 0..N-1"
    )
    add_out_option(p)
    add_overwrite_option(p, "a non-empty --out whole")
    add_executor_options(p)
    add_quiet_option(p, "no progress, no table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``compare``."""
    from delta_arc.errors import ConfigError
    from delta_arc.studies.compare import compare

    overrides = scenario_overrides(args)
    if "controller.kind" in overrides:
        raise ConfigError(
            "--set controller.kind", overrides["controller.kind"], "none: use --controllers"
        )
    executor, dask, workers = executor_from_args(args)

    def say(line: str) -> None:
        if not args.quiet:
            print(f"delta-arc compare: {line}", file=sys.stderr, flush=True)

    result = compare(
        args.controllers,
        args.out,
        scenario=args.scenario,
        overrides=overrides,
        seeds=args.seeds,
        executor=executor,
        dask=dask,
        max_workers=workers,
        overwrite=args.overwrite,
        progress=not args.quiet and sys.stderr.isatty(),
        log=say,
    )
    if not args.quiet:
        print(result.markdown(), end="")
        print(f"report: {result.paths['report']}")
    if result.interrupted:
        print(
            "delta-arc compare: interrupted; the table holds the runs that finished",
            file=sys.stderr,
        )
        return 130
    return 0
