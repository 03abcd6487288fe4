"""``delta-arc sweep``: a grid or list of scenario overrides, one results table."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from delta_arc.cli.options import (
    add_deprecated_alias,
    add_executor_options,
    add_out_option,
    add_overwrite_option,
    add_quiet_option,
    add_scenario_options,
    add_yes_option,
    executor_from_args,
    in_flags,
    scenario_overrides,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``sweep``."""
    p = sub.add_parser(
        "sweep",
        help="run a grid or list of scenario overrides and collect one results table",
        description=(
            "Runs one simulation per point of a sweep (a base scenario, [set] overrides, a "
            "[grid] and/or [[points]]) and writes results.csv, results.parquet and "
            "points/<id>/summary.json into --out. A failing or diverging point is recorded and "
            "the sweep goes on. --scenario, the shortcuts and --set apply to every point. "
            "Exit status: 0 when every point ran (diverged ones included), 1 when a point "
            "failed, 2 for bad input, 130 when interrupted."
        ),
    )
    p.add_argument(
        "spec",
        nargs="?",
        metavar="SPEC",
        help="sweep spec: a shipped name (figure6, table2_gammas) or FILE.toml; "
        "optional with --grid",
    )
    add_out_option(p)
    add_scenario_options(p, default=None, default_text="the spec's base, else paper")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a grid axis, e.g. --grid uncertainty.dm=0,0.4,0.8 (repeatable; replaces the "
        "spec's axis of that key)",
    )
    add_executor_options(p)
    p.add_argument("--resume", action="store_true", help="skip the points already done in --out")
    add_overwrite_option(p, "an --out that holds another sweep (start over)")
    add_yes_option(p, "run a large sweep (without a terminal and without --yes it is refused)")
    p.add_argument("--save-logs", action="store_true", help="keep each point's log.npz")
    add_quiet_option(p, "no progress, no summary")
    add_deprecated_alias(p, "--base", "--scenario")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``sweep``."""
    from delta_arc.errors import ConfigError
    from delta_arc.studies import sweep

    if args.spec is None and not args.grid:
        shipped = ", ".join(sweep.shipped_specs())
        raise ConfigError("SPEC", None, f"a sweep spec ({shipped} or FILE.toml) or a --grid")
    executor, address, workers = executor_from_args(args)
    spec = sweep.load_spec(args.spec) if args.spec else sweep.SweepSpec()
    spec = spec.extended(
        base=args.scenario,
        set=scenario_overrides(args),
        grid=dict(sweep.parse_grid_option(text) for text in args.grid),
        save_logs=True if args.save_logs else None,
    ).with_paths_resolved()  # paths on the command line: relative to the working directory

    # The cheap checks, then the question: the spec's user code is imported only after both.
    sweep.check_out_dir(args.out, resume=args.resume, overwrite=args.overwrite)
    _confirm_large_sweep(sweep.plan_sweep(spec, workers), args.yes, sweep.user_code(spec))

    def announce(plan) -> bool:
        if plan.is_worth_announcing and not args.quiet:
            print(f"delta-arc sweep: {plan.describe()}", file=sys.stderr)
        return True

    result = sweep.run_sweep(
        spec,
        args.out,
        executor=executor,
        dask=address,
        resume=args.resume,
        progress=not args.quiet and sys.stderr.isatty(),
        max_workers=workers,
        overwrite=args.overwrite,
        confirm=announce,
    )
    if not args.quiet:
        print(in_flags(sweep.format_result(result)))
    if result.interrupted:
        print(
            "delta-arc sweep: interrupted; the finished points are in the table "
            "(rerun with --resume)",
            file=sys.stderr,
        )
        return 130
    failed = result.counts()["failed"]
    if failed:
        print(f"delta-arc sweep: {failed} points failed (see results.csv)", file=sys.stderr)
        return 1
    return 0


def _confirm_large_sweep(plan, yes: bool, code: Sequence[str] = ()) -> None:
    """Asks before a large sweep (expanding nothing); refuses without a terminal or --yes.

    The question names the user code (``file.py:Class``) the sweep's points import and run.
    """
    from delta_arc.errors import NotConfirmed

    if not plan.is_large or yes:
        return
    what = plan.describe() + (f", running user code {', '.join(code)}" if code else "")
    if not sys.stdin.isatty():
        raise NotConfirmed(what, "no terminal to ask on: pass --yes to run it (or fewer points)")
    try:
        answer = input(f"delta-arc sweep: {what}; run it? [y/N] ")
    except EOFError:
        answer = ""
    if answer.strip().lower() not in ("y", "yes"):
        raise NotConfirmed(what, "nothing was run")
