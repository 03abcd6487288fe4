"""The command line's vocabulary: every option shared by several subcommands, defined once.

A concept has one spelling in every subcommand (`VOCABULARY`); a subcommand adds the groups it
needs (``add_scenario_options``, ``add_video_options``, ...) and reads them back with the
matching resolver (``scenario_from_args``, ``video_settings``, ``executor_from_args``). Old
spellings stay for one release as hidden aliases that print a one-line deprecation note
(``add_deprecated_alias``). ``tests/cli/test_cli_vocabulary.py`` walks every subcommand's parser
and fails on a concept spelled two ways.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import Any

#: Every option that more than one subcommand has, and what it means (the one meaning).
VOCABULARY = {
    "--scenario": "the scenario: a shipped name or FILE.toml",
    "--controller": "sets controller.kind",
    "--plant": "sets run.plant",
    "--duration": "sets run.duration [s]",
    "--control-rate": "sets run.control_rate_hz",
    "--set": "overrides a scenario value, KEY=VALUE",
    "--out": "where the command writes",
    "--overwrite": "replaces what --out holds",
    "--quiet": "no progress lines",
    "--json": "machine-readable output",
    "--quick": "the short version of a study",
    "--video": "writes video.mp4 (--no-video: skip it)",
    "--video-fps": "video frame rate [Hz]",
    "--video-width": "video frame width [px]",
    "--video-height": "video frame height [px]",
    "--video-speed": "simulated seconds per video second",
    "--camera": "the scene camera to look through",
    "--viewer-speed": "simulated seconds per wall second in the live viewer",
    "--screenshot": "saves the run's last frame as a PNG",
    "--no-rrd": "writes no run.rrd",
    "--spawn": "streams the recording to a spawned Rerun viewer too",
    "--connect": "streams the recording to a Rerun viewer at ADDR too",
    "--no-figures": "draws no figures",
    "--viewer": "shows the run in MuJoCo's viewer as it is simulated",
    "--executor": "where many runs go: serial, process or dask",
    "--dask": "the Dask cluster: local or tcp://HOST:PORT",
    "--workers": "processes or local Dask workers",
    "--yes": "goes ahead without asking where the command would ask for confirmation",
}

#: How a library message names an argument -> what the command line calls it. The library
#: speaks its own words (a scenario key, a function's argument); the CLI adds its flags.
ARGUMENT_FLAGS = {
    "`out_dir`": "--out",
    "`out`": "--out",
    "`controllers`": "--controllers",
    "`overwrite=True`": "--overwrite",
    "`resume=True`": "--resume",
    "`sliding_mode=": "`--sliding-mode ",
    "format=": "--format ",
    "`Outputs(rrd=False)`": "--no-rrd",
    '`executor="process"`': "--executor process",
}
#: ``ConfigError.field`` / ``UnknownNameError.kind`` of a library error -> the flag that set it.
FIELD_FLAGS = {
    "fps": "--video-fps",
    "width": "--video-width",
    "height": "--video-height",
    "speed": "--video-speed",
    "camera": "--camera",
    "viewer speed": "--viewer-speed",
    "executor": "--executor",
    "dask": "--dask",
    "grid": "--grid",
    "override": "--set",
    "controllers": "--controllers",
    "seeds": "--seeds",
    "out": "--out",
}

EXECUTORS = ("serial", "process", "dask")
VIDEO_DEFAULTS = {"fps": 30.0, "width": 640, "height": 480, "speed": 1.0, "camera": "overview"}


def in_flags(exc: BaseException | str) -> str:
    """A library error's message in the command line's words: its flags for its arguments.

    ``fps=0.0 is invalid: ...`` becomes ``--video-fps: fps=0.0 is invalid: ...``; "pass
    `overwrite=True`" becomes "pass --overwrite".
    """
    text = str(exc)
    for argument, flag in ARGUMENT_FLAGS.items():
        text = text.replace(argument, flag)
    field = getattr(exc, "field", None) or getattr(exc, "kind", None)
    if isinstance(field, str) and field in FIELD_FLAGS:
        text = f"{FIELD_FLAGS[field]}: {text}"
    return text


# --- deprecated spellings ------------------------------------------------------------------------


class _DeprecatedAlias(argparse.Action):
    """An old spelling: stores like its replacement and says once on stderr what to type now."""

    def __init__(self, option_strings, dest, *, replacement: str, **kwargs) -> None:
        self.replacement = replacement
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        print(
            f"{parser.prog}: warning: {option_string} is deprecated and goes in the next "
            f"release; use {self.replacement}",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, self.const if self.nargs == 0 else values)


def add_deprecated_alias(parser: argparse.ArgumentParser, old: str, new: str) -> None:
    """Adds ``old`` as a hidden spelling of the option ``new`` that ``parser`` already has.

    Raises:
        KeyError: If ``parser`` has no option ``new`` (a programming error).
    """
    target = next(a for a in parser._actions if new in a.option_strings)
    kwargs: dict[str, Any] = {"dest": target.dest, "help": argparse.SUPPRESS}
    if target.nargs == 0:
        kwargs.update(nargs=0, const=target.const if target.const is not None else True)
    else:
        kwargs.update(type=target.type, choices=target.choices, metavar=target.metavar)
    parser.add_argument(old, action=_DeprecatedAlias, replacement=new, **kwargs)


# --- the scenario --------------------------------------------------------------------------------


def add_scenario_options(
    p: argparse.ArgumentParser,
    *,
    default: str | None = "paper",
    default_text: str = "paper",
    controller: bool = True,
) -> None:
    """``--scenario``, the shortcuts to scenario keys, and ``--set``.

    The shortcuts are ``--controller`` (unless ``controller`` is False: a command that names
    its controllers otherwise), ``--plant``, ``--duration`` and ``--control-rate``; paths on
    the command line are relative to the working directory. Read them back with
    `scenario_from_args` or `scenario_overrides`.
    """
    from delta_arc.sim.scenario import PLANTS

    p.add_argument(
        "--scenario",
        default=default,
        metavar="SCENARIO",
        help=f"shipped scenario name or FILE.toml (default: {default_text})",
    )
    if controller:
        p.add_argument(
            "--controller",
            metavar="KIND",
            help=(
                "sets controller.kind: arc, nominal, pd, an installed plugin's name, "
                "package.module:Class or path/to/file.py:Class"
            ),
        )
    p.add_argument("--plant", choices=PLANTS, help="sets run.plant")
    p.add_argument("--duration", type=float, metavar="S", help="sets run.duration [s]")
    p.add_argument("--control-rate", type=float, metavar="HZ", help="sets run.control_rate_hz")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value, e.g. --set controller.gamma=12.54 (repeatable; a path "
        "is relative to the working directory)",
    )


#: shortcut option (its argparse dest) -> the scenario key it sets
SHORTCUTS = {
    "controller": "controller.kind",
    "plant": "run.plant",
    "duration": "run.duration",
    "control_rate": "run.control_rate_hz",
}


def scenario_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The overrides of every ``--set`` and shortcut option, paths made absolute.

    A path given on the command line is relative to the working directory (a path inside a
    scenario file is relative to that file).
    """
    from delta_arc.sim import scenario as sc

    overrides = dict(sc.parse_override(text) for text in args.set)
    for option, key in SHORTCUTS.items():
        value = getattr(args, option, None)
        if value is not None:
            overrides[key] = value
    return sc.resolve_paths(overrides, base=None)


def scenario_from_args(args: argparse.Namespace):
    """The scenario named by ``--scenario`` with the shortcut options and every ``--set``."""
    from delta_arc.sim import scenario as sc

    return sc.load(args.scenario).with_overrides(scenario_overrides(args))


# --- outputs -------------------------------------------------------------------------------------


def add_out_option(p: argparse.ArgumentParser, what: str = "output directory", **kwargs) -> None:
    """``--out``: where the command writes (required unless ``kwargs`` say otherwise)."""
    kwargs.setdefault("required", True)
    kwargs.setdefault("metavar", "DIR")
    p.add_argument("--out", help=what, **kwargs)


def add_overwrite_option(p: argparse.ArgumentParser, what: str = "a non-empty --out") -> None:
    """``--overwrite``: replace what ``--out`` holds (the default refuses it)."""
    p.add_argument("--overwrite", action="store_true", help=f"replace {what} (default: refuse it)")


def add_quiet_option(p: argparse.ArgumentParser, what: str = "no progress lines") -> None:
    """``--quiet``."""
    p.add_argument("--quiet", action="store_true", help=what)


def add_json_option(p: argparse.ArgumentParser) -> None:
    """``--json``."""
    p.add_argument("--json", action="store_true", help="machine-readable output")


def add_quick_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--quick``: the short version of a study."""
    p.add_argument("--quick", action="store_true", help=what)


def add_video_options(p: argparse.ArgumentParser, *, toggle: bool, default_on: bool = True) -> None:
    """The video: ``--video/--no-video`` (with ``toggle``), size, rate, speed and camera.

    ``--camera`` is added by `add_camera_option` (the live viewer uses it too).
    """
    if toggle:
        p.add_argument(
            "--video",
            action=argparse.BooleanOptionalAction,
            default=default_on,
            help=f"render video.mp4 (default: {'on' if default_on else 'off'}; --no-video to skip)",
        )
    d = VIDEO_DEFAULTS
    p.add_argument(
        "--video-fps",
        type=float,
        default=d["fps"],
        metavar="HZ",
        help="video frame rate [Hz] (default: %(default)s)",
    )
    p.add_argument(
        "--video-width",
        type=int,
        default=d["width"],
        metavar="PX",
        help="frame width [px], even (default: %(default)s)",
    )
    p.add_argument(
        "--video-height",
        type=int,
        default=d["height"],
        metavar="PX",
        help="frame height [px], even (default: %(default)s)",
    )
    p.add_argument(
        "--video-speed",
        type=float,
        default=d["speed"],
        metavar="X",
        help="simulated seconds per video second (default: 1 = real time)",
    )


def add_camera_option(p: argparse.ArgumentParser, what: str = "") -> None:
    """``--camera``: a scene camera by name, or ``free``."""
    p.add_argument(
        "--camera", default=VIDEO_DEFAULTS["camera"], metavar="NAME", help=_camera_help(what)
    )


def _camera_help(what: str) -> str:
    """The --camera help, naming the cameras the committed scene has."""
    from delta_arc.outputs.render import FREE_CAMERA, scene_cameras

    names = ", ".join([*scene_cameras(), FREE_CAMERA])
    return f"scene camera{what}: {names} (default: {VIDEO_DEFAULTS['camera']})"


def video_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of `delta_arc.outputs.render.VideoSettings` from the options."""
    return {
        "fps": args.video_fps,
        "width": args.video_width,
        "height": args.video_height,
        "speed": args.video_speed,
        "camera": args.camera,
    }


def add_viewer_speed_option(p: argparse.ArgumentParser) -> None:
    """``--viewer-speed``: the live viewer's playback rate."""
    p.add_argument(
        "--viewer-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="viewer playback: simulated seconds per wall second (default: 1 = real time)",
    )


def add_screenshot_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--screenshot FILE.png``: the run's last frame, rendered offscreen from ``--camera``."""
    p.add_argument("--screenshot", metavar="FILE.png", help=what)


def check_png_path(path: str, option: str, example: str = "frame.png") -> None:
    """``option`` names a writable .png file (checked before the work it follows).

    Raises:
        ConfigError: For a directory, another suffix, or a missing or read-only directory.
    """
    import os
    from pathlib import Path

    from delta_arc.errors import ConfigError

    target = Path(path)
    if target.is_dir():
        raise ConfigError(option, path, "a .png file path", f"e.g. {option} {target / example}")
    if target.suffix.lower() != ".png":
        raise ConfigError(option, path, "a file name ending in .png", f"e.g. {target}.png")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ConfigError(option, path, "a path in an existing, writable directory")


def add_run_output_options(p: argparse.ArgumentParser) -> None:
    """The options of a command that writes one run directory (simulate, rerun)."""
    add_out_option(p)
    add_overwrite_option(p, "a non-empty --out whole")
    add_quiet_option(p, "no progress, no summary table")
    p.add_argument("--no-rrd", action="store_true", help="do not write run.rrd")
    p.add_argument("--spawn", action="store_true", help="stream to a spawned Rerun viewer too")
    p.add_argument("--connect", metavar="ADDR", help="stream to a Rerun viewer at ADDR too")
    p.add_argument("--no-figures", action="store_true", help="do not draw the PNG figures")
    add_video_options(p, toggle=True)
    add_camera_option(p, " of the video")
    p.add_argument(
        "--viewer",
        action="store_true",
        help="show the run in MuJoCo's interactive viewer, paced to real time (needs a display)",
    )
    add_viewer_speed_option(p)
    add_screenshot_option(p, "with --viewer: save the run's last frame as a PNG (from --camera)")
    add_deprecated_alias(p, "--fps", "--video-fps")
    add_deprecated_alias(p, "--speed", "--video-speed")


def outputs_from_args(args: argparse.Namespace):
    """The `Outputs` that simulate's output options ask for (rerun takes the same)."""
    from delta_arc.outputs.run_dir import Outputs

    outputs = Outputs(
        figures=not args.no_figures,
        rrd=not args.no_rrd,
        spawn=args.spawn,
        connect=args.connect,
        video=args.video,
        video_settings=video_settings(args),
    )
    if args.viewer:
        outputs = dataclasses.replace(outputs, viewer=True, viewer_speed=args.viewer_speed)
    return outputs


# --- many runs -----------------------------------------------------------------------------------


def add_executor_options(p: argparse.ArgumentParser, *, workers: bool = True) -> None:
    """``--executor``, ``--dask`` and (with ``workers``) ``--workers``; see `executor_from_args`."""
    p.add_argument(
        "--executor",
        choices=EXECUTORS,
        help="where the runs go (default: process, one worker per core; dask with --dask)",
    )
    p.add_argument(
        "--dask",
        metavar="ADDR",
        help="'local' for a LocalCluster on this machine, or tcp://HOST:PORT of a running "
        "scheduler (its workers need delta_arc installed); implies --executor dask",
    )
    if workers:
        p.add_argument(
            "--workers",
            type=int,
            metavar="N",
            help="processes or local Dask workers (default: cores)",
        )


def executor_from_args(args: argparse.Namespace) -> tuple[str, str | None, int | None]:
    """``(executor, dask address, workers)``, resolved the one way every command does.

    No ``--executor``: ``dask`` when ``--dask`` is given, else ``process``; ``--executor dask``
    without ``--dask``: a local cluster. ``--dask`` with another executor is refused.

    Raises:
        ConfigError: For ``--dask`` beside a non-dask executor, or ``--workers`` < 1.
    """
    from delta_arc.errors import ConfigError

    executor = args.executor or ("dask" if args.dask else "process")
    if args.dask and executor != "dask":
        raise ConfigError(
            "--dask", args.dask, f"no address with --executor {executor}", "use --executor dask"
        )
    address = args.dask or ("local" if executor == "dask" else None)
    workers = getattr(args, "workers", None)
    if workers is not None and workers < 1:
        raise ConfigError("--workers", workers, ">= 1")
    return executor, address, workers


def add_yes_option(p: argparse.ArgumentParser, what: str) -> None:
    """``--yes``: go ahead with ``what`` without asking (and without a terminal to ask on)."""
    p.add_argument("--yes", action="store_true", help=f"{what} without asking")
