"""``delta-arc simulate``: one run of a scenario, written to a run directory."""

from __future__ import annotations

import argparse
import errno
import os
import sys

from delta_arc.cli.options import (
    add_run_output_options,
    add_scenario_options,
    add_yes_option,
    check_png_path,
    in_flags,
    outputs_from_args,
    scenario_from_args,
    video_settings,
)
from delta_arc.outputs.progress import Progress

#: Exit status of a run that diverged (its outputs are written first).
EXIT_DIVERGED = 3


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``simulate``."""
    p = sub.add_parser(
        "simulate",
        help="run a scenario (default: the paper's) and write summary, log, figures, rrd, video",
        description=(
            "Simulates a scenario on the chosen plant and writes summary.json, log.npz, figures, "
            "run.rrd and video.mp4 into --out. With no options but --out: the paper scenario. "
            "A path inside a scenario file is relative to that file; a path on the command line "
            "(--scenario, --controller, --set) to the working directory."
        ),
    )
    add_scenario_options(p)
    add_run_output_options(p)
    add_yes_option(p, "run a very long simulation (over ~1 h of physics steps)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Runs ``simulate``."""
    _check_out_first(args.out, args.overwrite)
    scenario = scenario_from_args(args)  # bad input is refused before the heavy imports
    check_run_outputs(args)
    _confirm_long_run(scenario, args.yes)
    if args.viewer:
        check_display("--viewer")
    from delta_arc.outputs.run_dir import simulate_phases, simulate_to_directory

    outputs = outputs_from_args(args)
    display = _ArmedProgress("simulate", simulate_phases(outputs), quiet=args.quiet)
    result, written = simulate_to_directory(
        scenario, args.out, outputs, progress=display, overwrite=args.overwrite
    )
    save_screenshot(args, written)
    return report_run("simulate", args, result, written)


class _ArmedProgress(Progress):
    """The run's progress display, arming `delta_arc._watchdog` as the run starts.

    A compiled kernel that ignores Ctrl-C cannot hang the command. Armed when the ``simulate``
    phase starts, before any compiled code runs but after the viewer's window is up: compiling
    the watchdog (llvmlite) takes 0.1-0.4 s that the window need not wait for.
    """

    def start(self, phase: str) -> None:
        """Starts ``phase``; the ``simulate`` phase arms the watchdog first."""
        if phase == "simulate":
            from delta_arc import _watchdog

            _watchdog.arm()
        super().start(phase)


def check_run_outputs(args: argparse.Namespace) -> None:
    """Refuses bad video settings and a bad --screenshot before the run instead of after it."""
    from delta_arc.errors import ConfigError

    if args.video:
        from delta_arc.outputs.render import VideoSettings

        VideoSettings(**video_settings(args))
    if args.screenshot is not None:
        if not args.viewer:
            raise ConfigError("--screenshot", args.screenshot, "--viewer with it (its frame)")
        check_png_path(args.screenshot, "--screenshot")


def save_screenshot(args: argparse.Namespace, written: dict) -> None:
    """Saves the run's last frame to ``--screenshot`` (rendered offscreen from ``--camera``)."""
    if args.screenshot is None:
        return
    from delta_arc.outputs.render import VideoSettings, save_frame
    from delta_arc.sim.runlog import RunLog

    settings = VideoSettings(width=args.video_width, height=args.video_height, camera=args.camera)
    written["screenshot"] = save_frame(RunLog.load(written["log"]), args.screenshot, settings)


class KeptRunBrokenPipe(BrokenPipeError):
    """A closed output pipe stopped a run whose log is written (``main`` says so)."""


def report_run(command: str, args: argparse.Namespace, result, written: dict) -> int:
    """Prints a finished run's summary and files; its exit status (3 if it diverged)."""
    if result.closed_pipe:  # written and committed; stdout is gone
        raise KeptRunBrokenPipe(errno.EPIPE, "Broken pipe")
    if not args.quiet:
        print(format_summary(result.summary))
        width = max(map(len, written), default=8)
        for name, path in written.items():
            print(f"  {name:>{width}}: {path}")
    for problem in result.summary.get("output_errors", []):  # e.g. run.rrd on a full disk
        print(f"delta-arc {command}: error: {' '.join(in_flags(problem).split())}", file=sys.stderr)
    if result.interrupted:
        print(f"delta-arc {command}: interrupted; what was logged is written", file=sys.stderr)
        return 130
    if result.divergence is not None:
        print(f"delta-arc {command}: error: {result.divergence}", file=sys.stderr)
        return EXIT_DIVERGED
    return 1 if result.summary.get("output_errors") else 0


def format_summary(summary: dict) -> str:
    """The summary metrics as a right-aligned table, one per line."""
    from delta_arc.sim.runner import SUMMARY_KEYS

    lines = []
    for key in SUMMARY_KEYS:
        value = summary.get(key)
        if value is None or (isinstance(value, float) and value != value):
            continue  # not measured for this run (rho_hat of PD, a divergence that did not come)
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"{key:>32}  {text}")
    return "\n".join(lines)


#: Physics steps above which ``simulate`` asks first: an hour at the bare ``mj_step`` speed.
LONG_RUN_STEPS = 3e8
#: Bare ``mj_step`` steps per second of the Delta (README, Speed: ``scripts/bench_sim.py``).
BARE_STEPS_PER_S = 94_600


def _confirm_long_run(scenario, yes: bool) -> None:
    """Asks before a run of absurdly many physics steps (e.g. ``run.physics_dt=1e-9``)."""
    from delta_arc.errors import NotConfirmed

    rs = scenario.run
    if rs.plant == "ode" or yes:
        return
    steps = rs.ticks() * rs.substeps()
    if steps <= LONG_RUN_STEPS:
        return
    hours = steps / BARE_STEPS_PER_S / 3600
    what = (
        f"{steps:.3g} physics steps ({rs.substeps()} per control tick at run.physics_dt="
        f"{rs.physics_dt:g} s), at least {hours:.3g} h at {BARE_STEPS_PER_S} steps/s"
    )
    hint = "pass --yes to run it, or raise run.physics_dt (default 0.000125)"
    if not sys.stdin.isatty():
        raise NotConfirmed(what, f"no terminal to ask on: {hint}")
    try:
        answer = input(f"delta-arc simulate: {what}; run it? [y/N] ")
    except EOFError:
        answer = ""
    if answer.strip().lower() not in ("y", "yes"):
        raise NotConfirmed(what, "nothing was run")


def check_display(what: str) -> None:
    """Refuses the interactive viewer without a display, before anything runs."""
    from delta_arc.errors import DependencyError

    if sys.platform == "linux" and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise DependencyError(
            f"{what} opens MuJoCo's viewer, which needs a display (DISPLAY is not set); "
            "headless, run the command under xvfb-run (Debian: apt-get install xvfb)"
        )


def _check_out_first(out: str, overwrite: bool) -> None:
    """The cheap --out checks, before a scenario's user code is imported (see run_dir)."""
    from pathlib import Path

    from delta_arc.outputs.run_dir import check_target

    check_target(Path(out).absolute(), overwrite)
