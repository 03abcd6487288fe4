"""``delta-arc interact``: the scenario live in MuJoCo's viewer, the controller in the callback."""

from __future__ import annotations

import argparse
import sys

from delta_arc.cli.options import add_scenario_options, add_viewer_speed_option, scenario_from_args


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``interact``."""
    p = sub.add_parser(
        "interact",
        help="run a scenario live in MuJoCo's viewer, the controller in the control callback",
        description=(
            "Runs the scenario live in MuJoCo's interactive viewer with the controller as "
            "MuJoCo's control callback: drag the platform (double-click it, then Ctrl + "
            "right-drag) and watch the controller respond. The reference path is drawn; a "
            "label shows t and |r|. Needs a display (headless: xvfb-run)."
        ),
    )
    add_scenario_options(p)
    add_viewer_speed_option(p)
    p.add_argument(
        "--exit-after",
        type=float,
        metavar="S",
        help="close the window after S simulated seconds (default: when you close it)",
    )
    p.add_argument(
        "--push",
        type=float,
        nargs=3,
        metavar=("FX", "FY", "FZ"),
        help="push the platform with this force [N] (world frame), without a mouse",
    )
    p.add_argument("--push-at", type=float, default=1.0, metavar="S", help="push start [s]")
    p.add_argument("--push-for", type=float, default=0.2, metavar="S", help="push length [s]")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``interact``."""
    from delta_arc.cli.simulate import EXIT_DIVERGED
    from delta_arc.outputs import interactive

    scenario = scenario_from_args(args)
    push = None
    if args.push is not None:
        push = interactive.Push(tuple(args.push), args.push_at, args.push_for)
    interactive.check_display()
    if args.exit_after is None:
        print("delta-arc interact: close the viewer window to exit", file=sys.stderr)
    session = interactive.interact(
        scenario, speed=args.viewer_speed, exit_after=args.exit_after, push=push
    )
    t_end = session.t[-1] if session.t else 0.0
    end = session.error[-1] if session.error else float("nan")
    line = (
        f"interact: {t_end:.3f} s simulated, {session.ticks} control ticks, "
        f"{session.frames} frames; |r| {end:.3e} rad at the end"
    )
    if push is not None:
        peak = session.peak_error(push.start, push.start + push.duration + 0.5)
        line += f", peak {peak:.3e} rad within 0.5 s of the push"
    print(line)
    if session.divergence is not None:
        print(f"delta-arc interact: {session.divergence}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0
