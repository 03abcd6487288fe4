"""``delta-arc inspect``: what a Rerun recording (.rrd) of a run holds."""

from __future__ import annotations

import argparse

from delta_arc.cli.options import add_json_option


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``inspect``."""
    p = sub.add_parser(
        "inspect",
        help="what a Rerun recording (.rrd) of a run holds",
        description=(
            "Reads a .rrd file back and prints its entity paths, the sim_time range, rows per "
            "entity, the run parameters and the summary metrics."
        ),
    )
    p.add_argument("file", metavar="FILE.rrd", help="a recording written by delta_arc")
    add_json_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``inspect``."""
    import json

    from delta_arc.outputs import recording

    info = recording.read_recording(args.file)
    if args.json:
        print(json.dumps(info.to_dict(), indent=2, default=str))
    else:
        print(recording.format_recording(info))
    return 0
