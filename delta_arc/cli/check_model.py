"""``delta-arc check-model``: a closed-chain MJCF's loops, mobility and soft-loop fidelity."""

from __future__ import annotations

import argparse

from delta_arc.cli.options import add_json_option


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``check-model``."""
    p = sub.add_parser(
        "check-model",
        help="check a closed-chain MJCF: loops, mobility, soft-loop fidelity (docs/robots.md)",
        description=(
            "Loads a robot MJCF whose loops are closed by <equality><connect>, closes the loops "
            "at the keyframe, finds the mobility (refused where it is not the number of "
            "actuated joints) and measures the active-joint acceleration error of MuJoCo's soft "
            "loops against the rigid chain at loop-consistent states, as written and with the "
            "project's tuned constraint settings."
        ),
    )
    p.add_argument("file", metavar="FILE.xml", help="the robot's MJCF (or a scene including it)")
    add_json_option(p)
    p.add_argument(
        "--write-tuned",
        metavar="OUT.xml",
        help="also write the MJCF with the tuned settings (a new file, next to FILE for includes)",
    )
    p.add_argument(
        "--actuated",
        metavar="J1,J2,...",
        help="the actuated joints (default: the joints the actuators drive, in actuator order)",
    )
    p.add_argument("--end-effector", metavar="SITE", help="the end-effector site to check")
    p.add_argument("--keyframe", default="home", help="the keyframe to close the loops at")
    p.add_argument("--samples", type=int, default=50, help="loop-consistent states (>= 50)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampled states")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``check-model``."""
    import json
    from pathlib import Path

    from delta_arc.dynamics import fidelity
    from delta_arc.errors import ConfigError, OutputError
    from delta_arc.robot import loading

    if args.samples < 50:
        raise ConfigError("--samples", args.samples, ">= 50", "the figures need 50 states")
    if args.write_tuned and Path(args.write_tuned).exists():
        raise OutputError(args.write_tuned, "exists", "choose a new file name or remove it first")
    actuated = [j.strip() for j in args.actuated.split(",")] if args.actuated else None
    check = fidelity.check_model(
        args.file, actuated, args.end_effector, args.keyframe, args.samples, args.seed
    )
    out = check.to_dict()
    if args.write_tuned:
        out["written"] = str(loading.write_tuned(args.file, args.write_tuned))
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(fidelity.format_check(check))
        if args.write_tuned:
            print(f"tuned model written to {out['written']}")
    return 0
