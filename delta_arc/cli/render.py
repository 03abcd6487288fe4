"""``delta-arc render``: a finished run re-rendered to an H.264 video without re-simulating."""

from __future__ import annotations

import argparse
import sys

from delta_arc.cli.options import (
    add_camera_option,
    add_deprecated_alias,
    add_out_option,
    add_video_options,
    video_settings,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``render``."""
    p = sub.add_parser(
        "render",
        help="re-render a finished run to an H.264 video without re-simulating",
        description=(
            "Replays RUN_DIR/log.npz (its qpos) offscreen with MuJoCo into RUN_DIR/video.mp4, "
            "real time by default, with the desired path drawn in the scene. The model variant "
            "comes from the log's meta (default distributed)."
        ),
    )
    p.add_argument(
        "run_dir", metavar="RUN_DIR", help="a run directory holding log.npz (or the file)"
    )
    add_video_options(p, toggle=False)
    add_camera_option(p)
    p.add_argument(
        "--quality",
        choices=("fast", "scene"),
        default="fast",
        help="fast: small shadow map, no multisampling; scene: the scene's own settings",
    )
    p.add_argument("--no-paths", action="store_true", help="do not draw the desired path")
    add_out_option(p, "video file (default: RUN_DIR/video.mp4)", required=False, metavar="FILE")
    for old, new in (
        ("--fps", "--video-fps"),
        ("--width", "--video-width"),
        ("--height", "--video-height"),
        ("--speed", "--video-speed"),
    ):
        add_deprecated_alias(p, old, new)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``render``."""
    from pathlib import Path

    from delta_arc.errors import ConfigError
    from delta_arc.outputs import render
    from delta_arc.sim.runlog import RunLog

    settings = render.VideoSettings(
        **video_settings(args), show_paths=not args.no_paths, quality=args.quality
    )
    source = Path(args.run_dir)
    run_dir = source if source.is_dir() else source.parent
    out = Path(args.out) if args.out else run_dir / "video.mp4"
    if out.is_dir():
        raise ConfigError("--out", args.out, "a video file, not a directory", f"e.g. {out}/x.mp4")
    if out.suffix.lower() != ".mp4":
        raise ConfigError("--out", str(out), "a file name ending in .mp4 (H.264)")
    render.check_video_path(out)
    log = RunLog.load(source)
    partial = log.meta.get("stream")
    if partial:
        print(
            f"delta-arc render: reading the unfinished log stream {partial['path']} "
            f"({partial['rows']} rows)",
            file=sys.stderr,
        )
    render.check_replayable(log)
    path = render.render_video(log, out, settings)
    print(f"wrote {path}", file=sys.stderr)
    return 0
