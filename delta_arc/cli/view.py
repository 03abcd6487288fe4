"""``delta-arc view``: a finished run replayed in MuJoCo's interactive viewer."""

from __future__ import annotations

import argparse
import sys

from delta_arc.cli.options import (
    add_camera_option,
    add_deprecated_alias,
    add_screenshot_option,
    add_viewer_speed_option,
    check_png_path,
)


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``view``."""
    p = sub.add_parser(
        "view",
        help="replay a finished run in MuJoCo's interactive viewer",
        description=(
            "Replays RUN_DIR/log.npz (its qpos) in MuJoCo's interactive viewer, paced to real "
            "time (or --viewer-speed), with the desired path and the actual trail drawn; the "
            "window stays open at the end until you close it. Needs a display (headless: "
            "xvfb-run)."
        ),
    )
    p.add_argument(
        "run_dir", metavar="RUN_DIR", help="a run directory holding log.npz (or the file)"
    )
    add_viewer_speed_option(p)
    add_camera_option(p, " to start from")
    p.add_argument(
        "--exit-at-end", action="store_true", help="close the window when the replay ends"
    )
    add_screenshot_option(p, "save the replay's last frame as a PNG (from --camera)")
    add_deprecated_alias(p, "--speed", "--viewer-speed")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``view``."""
    from pathlib import Path

    from delta_arc.cli.simulate import check_display
    from delta_arc.outputs import render
    from delta_arc.outputs.viewer import replay
    from delta_arc.sim.runlog import RunLog

    if args.screenshot:
        check_png_path(args.screenshot, "--screenshot")
    check_display("view")
    source = Path(args.run_dir)
    log = RunLog.load(source if source.is_file() else source / "log.npz")
    render.check_replayable(log)
    camera = None if args.camera == "free" else args.camera
    if not args.exit_at_end:
        print("delta-arc view: close the viewer window to exit", file=sys.stderr)
    viewer = replay(log, speed=args.viewer_speed, wait=not args.exit_at_end, camera=camera)
    print(f"showed {viewer.frames_shown} frames of {log['t'][-1]:.3f} s", file=sys.stderr)
    if args.screenshot:
        from delta_arc.outputs.render import VideoSettings, save_frame

        shot = save_frame(log, args.screenshot, VideoSettings(camera=args.camera))
        print(f"wrote {shot}", file=sys.stderr)
    return 0
