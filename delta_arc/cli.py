"""Command line interface: ``delta-arc <subcommand>``; heavy work lives in the library."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Sequence

# MuJoCo picks its GL backend when first imported: headless EGL unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

from delta_arc.errors import DeltaArcError  # noqa: E402

#: Exit status of a command whose output pipe was closed (128 + SIGPIPE, as a shell reports it).
EXIT_BROKEN_PIPE = 141


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is one ``--help`` away)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Prints one line and exits with status 2."""
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


def _one_line(text: object) -> str:
    """Collapses a message onto one line."""
    return " ".join(str(text).split()) or "(no message)"


def get_argument_parser() -> argparse.ArgumentParser:
    """Builds the ``delta-arc`` parser with one subparser per subcommand."""
    parser = _Parser(
        prog="delta-arc",
        description="Adaptive robust control of a Delta robot under fuzzy uncertainty.",
    )
    parser.add_argument(
        "--version",
        action=_VersionAction,
        help="print the package version, git commit and library versions, then exit",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    _add_simulate_parser(sub)
    _add_sweep_parser(sub)
    _add_reproduce_parser(sub)
    _add_design_parser(sub)
    _add_inspect_parser(sub)
    _add_render_parser(sub)
    _add_view_parser(sub)
    _add_study_parser(sub)
    return parser


class _VersionAction(argparse.Action):
    """``--version``: the provenance line(s), computed only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from delta_arc.outputs.provenance import version_text

        print(version_text())
        parser.exit()


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line; returns the process exit status.

    Every error a user can cause is one line on stderr and a non-zero status: 2 for the
    project's errors and refused input, 1 for a foreign error (filesystem, decoding, memory;
    ``DELTA_ARC_DEBUG=1`` adds its traceback), 130 for Ctrl-C, 141 for a closed output pipe.
    """
    parser = get_argument_parser()
    args = parser.parse_args(argv)
    prefix = f"delta-arc {args.command}"
    try:
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except DeltaArcError as exc:
        return _fail(prefix, str(exc), 2)
    except KeyboardInterrupt:
        return _fail(prefix, "interrupted", 130, label="")
    except BrokenPipeError:
        _silence_stdout()
        return _fail(prefix, "output closed early (broken pipe)", EXIT_BROKEN_PIPE)
    except MemoryError:
        return _fail(
            prefix,
            "out of memory; shorten run.duration or set run.log_rate_hz (e.g. 100)",
            1,
        )
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        return _fail(prefix, f"{exc.strerror or exc}{where}; check the path and its mode", 1)
    except UnicodeError as exc:
        return _fail(prefix, f"a file is not UTF-8 text ({exc}); give a text file", 1)
    except Exception as exc:  # the last line of defence: one line, traceback on request
        if os.environ.get("DELTA_ARC_DEBUG"):
            raise
        return _fail(
            prefix,
            f"unexpected {type(exc).__name__}: {exc} (a bug: please report it; "
            "DELTA_ARC_DEBUG=1 shows the traceback)",
            1,
        )


def _fail(prefix: str, message: str, status: int, label: str = "error: ") -> int:
    try:
        print(f"{prefix}: {label}{_one_line(message)}", file=sys.stderr, flush=True)
    except (BrokenPipeError, ValueError):
        pass
    return status


def _silence_stdout() -> None:
    """Points stdout at /dev/null so that the interpreter's last flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


# --- simulate ------------------------------------------------------------------------------------

#: Exit status of a run that diverged (its outputs are written first).
EXIT_DIVERGED = 3


def _add_simulate_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run a scenario (default: the paper's) and write summary, log, figures, rrd, video",
        description=(
            "Simulates a scenario on the chosen plant and writes summary.json, log.npz, figures, "
            "run.rrd and video.mp4 into --out. With no options but --out: the paper scenario."
        ),
    )
    p.add_argument("--scenario", default="paper", help="shipped scenario name or FILE.toml")
    p.add_argument(
        "--controller",
        metavar="KIND",
        help=(
            "sets controller.kind: arc, nominal, pd, an installed plugin's name, "
            "package.module:Class or path/to/file.py:Class"
        ),
    )
    p.add_argument("--plant", choices=("mujoco", "mujoco-lumped", "ode"), help="sets run.plant")
    p.add_argument("--duration", type=float, metavar="S", help="sets run.duration [s]")
    p.add_argument("--control-rate", type=float, metavar="HZ", help="sets run.control_rate_hz")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any scenario value, e.g. --set controller.gamma=12.54 (repeatable)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a non-empty --out whole (default: refuse it)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress, no summary table")
    p.add_argument("--no-rrd", action="store_true", help="do not write run.rrd")
    p.add_argument("--spawn", action="store_true", help="stream to a spawned Rerun viewer too")
    p.add_argument("--connect", metavar="ADDR", help="stream to a Rerun viewer at ADDR too")
    p.add_argument(
        "--video",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="render video.mp4 (default: on; --no-video to skip)",
    )
    p.add_argument("--no-figures", action="store_true", help="do not draw the PNG figures")
    p.add_argument("--video-width", type=int, default=640)
    p.add_argument("--video-height", type=int, default=480)
    p.add_argument("--fps", type=float, default=30.0, help="video frames per second")
    p.add_argument("--speed", type=float, default=1.0, help="video speed-up over real time")
    p.add_argument("--camera", default="overview", help=_camera_help())
    p.add_argument(
        "--viewer",
        action="store_true",
        help="show the run in MuJoCo's interactive viewer, paced to real time (needs a display)",
    )
    p.add_argument(
        "--viewer-speed",
        type=float,
        default=1.0,
        metavar="X",
        help="viewer playback: simulated seconds per wall second (default: 1 = real time)",
    )
    p.set_defaults(func=_cmd_simulate)


def _camera_help() -> str:
    """The --camera help, naming the cameras the committed scene has."""
    from delta_arc.outputs.render import FREE_CAMERA, scene_cameras

    names = ", ".join([*scene_cameras(), FREE_CAMERA])
    return f"video camera: {names} (default: overview)"


def scenario_from_args(args: argparse.Namespace):
    """The scenario named by --scenario with the shortcut options and every --set applied."""
    from delta_arc.sim import scenario as sc

    base = sc.load(args.scenario)
    overrides = dict(sc.parse_override(text) for text in args.set)
    for option, key in (
        ("controller", "controller.kind"),
        ("plant", "run.plant"),
        ("duration", "run.duration"),
        ("control_rate", "run.control_rate_hz"),
    ):
        value = getattr(args, option, None)
        if value is not None:
            overrides[key] = value
    return base.with_overrides(overrides)


def _cmd_simulate(args: argparse.Namespace) -> int:
    scenario = scenario_from_args(args)  # bad input is refused before the heavy imports
    _check_video_options(args)
    from delta_arc.outputs.progress import Progress
    from delta_arc.outputs.run_dir import Outputs, simulate_phases, simulate_to_directory

    outputs = Outputs(
        figures=not args.no_figures,
        rrd=not args.no_rrd,
        spawn=args.spawn,
        connect=args.connect,
        video=args.video,
        video_settings={
            "width": args.video_width,
            "height": args.video_height,
            "fps": args.fps,
            "speed": args.speed,
            "camera": args.camera,
        },
    )
    if args.viewer:
        outputs = dataclasses.replace(outputs, viewer=True, viewer_speed=args.viewer_speed)
    display = Progress("simulate", simulate_phases(outputs), quiet=args.quiet)
    result, written = simulate_to_directory(
        scenario, args.out, outputs, progress=display, overwrite=args.overwrite
    )
    if not args.quiet:
        print(_format_summary(result.summary))
        for name, path in written.items():
            print(f"  {name:>8}: {path}")
    if result.interrupted:
        print("delta-arc simulate: interrupted; what was logged is written", file=sys.stderr)
        return 130
    if result.divergence is not None:
        print(f"delta-arc simulate: error: {result.divergence}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def _check_video_options(args: argparse.Namespace) -> None:
    """Refuses bad video settings before the run instead of after it."""
    if not args.video:
        return
    from delta_arc.outputs.render import VideoSettings

    VideoSettings(
        fps=args.fps,
        width=args.video_width,
        height=args.video_height,
        camera=args.camera,
        speed=args.speed,
    )


def _format_summary(summary: dict) -> str:
    from delta_arc.sim.runner import SUMMARY_KEYS

    lines = []
    for key in SUMMARY_KEYS:
        value = summary.get(key)
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"{key:>32}  {text}")
    return "\n".join(lines)


# --- design --------------------------------------------------------------------------------------


def _add_design_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "design",
        help="fuzzy optimal design of the robust gain gamma (Table 2)",
        description=(
            "Lyapunov constants, the omegas w1..w6, the optimal robust gain gamma_opt, J_min and "
            "the Theorem 4 bound for one weight set, or the paper's Table 2 beside the computed "
            "values."
        ),
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--beta",
        nargs=3,
        type=float,
        metavar=("B1", "B2", "B3"),
        default=(1.0, 1.0, 1.0),
        help="weighting factors beta1 beta2 beta3, each > 0 (default: 1 1 1)",
    )
    which.add_argument(
        "--table2", action="store_true", help="the paper's Table 2 beside the computed values"
    )
    p.add_argument(
        "--mode",
        choices=("paper", "full"),
        default="paper",
        help="paper: rho's fuzzy mean and the paper's D[V0] (reproduces Table 2); "
        "full: D-operation over the fuzzy rho with V0 from the initial state (default: paper)",
    )
    p.add_argument(
        "--kappa0",
        default="0.1",
        metavar="K",
        help="bound on |M| [kg m^2]: a number (paper: 0.1), or 'path' / 'workspace' to compute "
        "it from the nominal model over the paper's path or the reachable workspace",
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", metavar="FILE", help="write a PNG of J(gamma) and its parts")
    p.set_defaults(func=_cmd_design)


def _cmd_design(args: argparse.Namespace) -> int:
    import json

    from delta_arc import design
    from delta_arc.errors import ConfigError

    if args.plot:
        _check_plot_path(args.plot)
    if args.table2:
        if args.plot:
            raise ConfigError(
                "--plot", args.plot, "no --table2", "a plot shows one weight set: use --beta"
            )
        rows = design.compare_table2(mode=args.mode, kappa0=_kappa0(args.kappa0))
        if args.json:
            print(json.dumps([row.to_dict() for row in rows], indent=2))
        else:
            print(_format_table2(rows, args.mode))
        return 0
    result = design.design(args.beta, mode=args.mode, kappa0=_kappa0(args.kappa0))
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(_format_design(result))
    if args.plot:
        _plot_design(result, args.plot)
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0


def _check_plot_path(path: str) -> None:
    """--plot names a writable .png file, checked before the design is computed."""
    from pathlib import Path

    from delta_arc.errors import ConfigError

    target = Path(path)
    if target.is_dir():
        raise ConfigError("--plot", path, "a .png file path", f"e.g. --plot {target / 'J.png'}")
    if target.suffix.lower() != ".png":
        raise ConfigError("--plot", path, "a file name ending in .png", f"e.g. {target}.png")
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise ConfigError("--plot", path, "a path in an existing, writable directory")


def _kappa0(text: str) -> float:
    """--kappa0: a number, or the bound computed from the nominal model over path/workspace."""
    from delta_arc.errors import ConfigError

    if text in ("path", "workspace"):
        from delta_arc.dynamics.nominal import kappa0_estimates

        return kappa0_estimates()[text]
    try:
        return float(text)
    except ValueError:
        raise ConfigError("--kappa0", text, 'a number, "path" or "workspace"') from None


def _format_design(result) -> str:
    from delta_arc.design import OMEGA_NAMES, PAPER_D_V0, PAPER_OMEGAS

    c = result.constants
    beta = ", ".join(f"{b:g}" for b in result.weights.as_tuple())
    source = (
        "given (backed out of the paper's omegas)"
        if result.mode == "paper"
        else "D over rho of V(t0) from the initial state"
    )
    lines = [
        f"fuzzy optimal design, mode {result.mode}, beta = ({beta})",
        f"Lyapunov constants (kappa0 = {c.kappa0:g}, leakage bound {c.leakage_bound})",
        f"  A_bar    {c.a_bar:12.6g}",
        f"  Psi_bar  {c.psi_bar:12.6g}",
        f"  phi      {c.phi:12.6g}",
        f"  kappa    {c.kappa:12.6g}",
        f"D[V0]      {result.d_v0:12.6g}   {source}; paper's value {PAPER_D_V0:g}",
        f"omegas     {'computed':>12}  {'paper':>10}",
    ]
    for name, w, paper in zip(OMEGA_NAMES, result.omegas.as_tuple(), PAPER_OMEGAS, strict=True):
        lines.append(f"  {name}       {w:12.6g}  {paper:10g}")
    lines += [
        f"gamma_opt  {result.gamma_opt:12.6g}",
        f"J_min      {result.j_min:12.6g}   "
        f"(J1 = {result.j1:.6g}, J2 = {result.j2:.6g}, J3 = {result.j3:.6g})",
        f"Theorem 4 bound on gamma_opt {result.bound:.6g}",
    ]
    return "\n".join(lines)


def _format_table2(rows, mode: str) -> str:
    header = (
        f"{'(beta1, beta2, beta3)':<22}{'gamma_opt':>10}{'paper':>8}{'diff':>9}"
        f"{'J_min':>12}{'paper':>10}{'diff':>10}"
    )
    lines = [f"Table 2, mode {mode}: computed beside the paper's values", header]
    for row in rows:
        beta = "(" + ", ".join(f"{b:g}" for b in row.beta) + ")"
        lines.append(
            f"{beta:<22}{row.gamma_opt:10.4f}{row.paper_gamma_opt:8.2f}{row.gamma_diff:+9.4f}"
            f"{row.j_min:12.2f}{row.paper_j_min:10.2f}{100 * row.j_min_rel_diff:+9.3f}%"
        )
    return "\n".join(lines)


def _plot_design(result, path: str) -> None:
    from delta_arc import design

    try:
        import matplotlib
    except ImportError:  # a declared dependency, but keep the hint for trimmed installs
        from delta_arc.errors import DependencyError

        raise DependencyError("--plot needs matplotlib: pip install matplotlib") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    try:
        design.plot_performance_index(result, ax)
        fig.savefig(path, dpi=120)
    except OSError as exc:
        from delta_arc.errors import ConfigError

        raise ConfigError("--plot", path, "a writable PNG path", str(exc)) from None
    finally:
        plt.close(fig)


# --- sweep ---------------------------------------------------------------------------------------


def _add_sweep_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid or list of scenario overrides and collect one results table",
        description=(
            "Runs one simulation per point of a sweep (a base scenario, [set] overrides, a "
            "[grid] and/or [[points]]) and writes results.csv, results.parquet and "
            "points/<id>/summary.json into --out. A failing or diverging point is recorded and "
            "the sweep goes on. Exit status: 0 when every point ran (diverged ones included), "
            "1 when a point failed, 2 for bad input, 130 when interrupted."
        ),
    )
    p.add_argument(
        "spec",
        nargs="?",
        metavar="SPEC",
        help="sweep spec: a shipped name (figure6, table2_gammas) or FILE.toml; "
        "optional with --grid",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--base",
        metavar="SCENARIO",
        help="base scenario, shipped name or FILE.toml (default: the spec's, else paper)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override every point, e.g. --set run.duration=2 (repeatable)",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a grid axis, e.g. --grid uncertainty.dm=0,0.4,0.8 (repeatable; replaces the "
        "spec's axis of that key)",
    )
    p.add_argument(
        "--executor",
        choices=("serial", "process", "dask"),
        help="where the points run (default: process, one worker per core; dask with --dask)",
    )
    p.add_argument(
        "--dask",
        metavar="ADDR",
        help="'local' for a LocalCluster on this machine, or tcp://HOST:PORT of a running "
        "scheduler (its workers need delta_arc installed)",
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="processes or local Dask workers (default: cores)"
    )
    p.add_argument("--resume", action="store_true", help="skip the points already done in --out")
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start over in an --out that holds another sweep (default: refuse it)",
    )
    p.add_argument(
        "--yes",
        action="store_true",
        help="run a large sweep without asking (for scripts; without a terminal and without "
        "--yes a large sweep is refused)",
    )
    p.add_argument("--save-logs", action="store_true", help="keep each point's log.npz")
    p.add_argument("--quiet", action="store_true", help="no progress, no summary")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from delta_arc.errors import ConfigError
    from delta_arc.sim.scenario import parse_override
    from delta_arc.studies import sweep

    if args.spec is None and not args.grid:
        shipped = ", ".join(sweep.shipped_specs())
        raise ConfigError("SPEC", None, f"a sweep spec ({shipped} or FILE.toml) or a --grid")
    spec = sweep.load_spec(args.spec) if args.spec else sweep.SweepSpec()
    spec = spec.extended(
        base=args.base,
        set=dict(parse_override(text) for text in args.set),
        grid=dict(sweep.parse_grid_option(text) for text in args.grid),
        save_logs=True if args.save_logs else None,
    )
    executor = args.executor or ("dask" if args.dask else "process")
    address = args.dask or ("local" if executor == "dask" else None)

    _confirm_large_sweep(sweep.plan_sweep(spec, args.workers), args.yes)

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
        max_workers=args.workers,
        overwrite=args.overwrite,
        confirm=announce,
    )
    if not args.quiet:
        print(sweep.format_result(result))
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


def _confirm_large_sweep(plan, yes: bool) -> None:
    """Asks before a large sweep (expanding nothing); refuses without a terminal or --yes."""
    from delta_arc.errors import NotConfirmed

    if not plan.is_large or yes:
        return
    if not sys.stdin.isatty():
        raise NotConfirmed(
            plan.describe(), "no terminal to ask on: pass --yes to run it (or fewer points)"
        )
    try:
        answer = input(f"delta-arc sweep: {plan.describe()}; run it? [y/N] ")
    except EOFError:
        answer = ""
    if answer.strip().lower() not in ("y", "yes"):
        raise NotConfirmed(plan.describe(), "nothing was run")


# --- reproduce -----------------------------------------------------------------------------------


def _add_executor_options(p: argparse.ArgumentParser) -> None:
    """``--executor`` and ``--dask`` of the commands that run many simulations."""
    p.add_argument(
        "--executor",
        choices=("serial", "process", "dask"),
        default="process",
        help="where the runs go (default: process, one worker per core)",
    )
    p.add_argument(
        "--dask", metavar="ADDR", help="'local' or tcp://HOST:PORT (with --executor dask)"
    )


def _add_reproduce_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="the paper in one command: Table 2, figures 3-12, report.md with every claim",
        description=(
            "Runs the paper's simulations (main run, C1+C2, five gammas, uncertainty grids, a "
            "Monte Carlo over the fuzzy sets) and writes figures, tables and report.md."
        ),
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--quick", action="store_true", help="coarse grids and short runs (~1 min)")
    _add_executor_options(p)
    p.add_argument("--no-video", action="store_true", help="skip the main run's video")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import dataclasses

    from delta_arc.studies.reproduce import ReproduceSettings, reproduce

    settings = ReproduceSettings.quick() if args.quick else ReproduceSettings()
    if args.no_video:
        settings = dataclasses.replace(settings, video=False)
    executor = "dask" if args.dask and args.executor == "process" else args.executor
    live = not args.quiet and sys.stderr.isatty()
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        from delta_arc.errors import OutputError

        raise OutputError(args.out, "is a file, not a directory", "choose a directory for --out")
    if not args.quiet and not live:
        mode = "quick" if args.quick else "full"
        print(
            f"delta-arc reproduce: running the {mode} reproduction into {args.out}", file=sys.stderr
        )
    result = reproduce(
        args.out,
        settings,
        executor=executor,
        dask=args.dask,
        progress=live,
    )
    print(f"{result.headline()}; wall time {result.wall_time_s:.1f} s")
    mark = " (indicative)" if result.indicative else ""
    for c in result.claims:
        print(f"  [{'holds' if c.holds else 'FAILS'}{mark}] {c.source}: {c.claim}")
    print(f"report: {result.out_dir / 'report.md'}")
    return 0


# --- inspect -------------------------------------------------------------------------------------


def _add_inspect_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "inspect",
        help="what a Rerun recording (.rrd) of a run holds",
        description=(
            "Reads a .rrd file back and prints its entity paths, the sim_time range, rows per "
            "entity, the run parameters and the summary metrics."
        ),
    )
    p.add_argument("file", metavar="FILE.rrd", help="a recording written by delta_arc")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=_cmd_inspect)


def _cmd_inspect(args: argparse.Namespace) -> int:
    import json

    from delta_arc.outputs import recording

    info = recording.read_recording(args.file)
    if args.json:
        print(json.dumps(info.to_dict(), indent=2, default=str))
    else:
        print(recording.format_recording(info))
    return 0


# --- render --------------------------------------------------------------------------------------


def _add_render_parser(sub: argparse._SubParsersAction) -> None:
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
    p.add_argument("--fps", type=float, default=30.0, help="frame rate [Hz] (default: 30)")
    p.add_argument("--width", type=int, default=640, help="frame width [px], even (default: 640)")
    p.add_argument("--height", type=int, default=480, help="frame height [px], even (default: 480)")
    p.add_argument("--camera", default="overview", help=_camera_help())
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per video second (default: 1 = real time)",
    )
    p.add_argument(
        "--quality",
        choices=("fast", "scene"),
        default="fast",
        help="fast: small shadow map, no multisampling; scene: the scene's own settings",
    )
    p.add_argument("--no-paths", action="store_true", help="do not draw the desired path")
    p.add_argument("--out", metavar="FILE", help="video file (default: RUN_DIR/video.mp4)")
    p.set_defaults(func=_cmd_render)


def _cmd_render(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports mujoco (see render.py)
    from delta_arc.errors import ConfigError
    from delta_arc.outputs import render
    from delta_arc.sim.runlog import RunLog

    settings = render.VideoSettings(
        fps=args.fps,
        width=args.width,
        height=args.height,
        camera=args.camera,
        speed=args.speed,
        show_paths=not args.no_paths,
        quality=args.quality,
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
    path = render.render_video(log, out, settings)
    print(f"wrote {path}", file=sys.stderr)
    return 0


# --- view ----------------------------------------------------------------------------------------


def _add_view_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="replay a finished run in MuJoCo's interactive viewer",
        description=(
            "Replays RUN_DIR/log.npz (its qpos) in MuJoCo's interactive viewer, paced to real "
            "time (or --speed), with the desired path and the actual trail drawn; the window "
            "stays open at the end until you close it. Needs a display (headless: xvfb-run)."
        ),
    )
    p.add_argument(
        "run_dir", metavar="RUN_DIR", help="a run directory holding log.npz (or the file)"
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="simulated seconds per wall second (default: 1 = real time)",
    )
    p.add_argument("--camera", default="overview", help="scene camera to start from, or free")
    p.add_argument(
        "--exit-at-end", action="store_true", help="close the window when the replay ends"
    )
    p.set_defaults(func=_cmd_view)


def _cmd_view(args: argparse.Namespace) -> int:
    from pathlib import Path

    from delta_arc.outputs.viewer import replay
    from delta_arc.sim.runlog import RunLog

    source = Path(args.run_dir)
    log = RunLog.load(source if source.is_file() else source / "log.npz")
    camera = None if args.camera == "free" else args.camera
    if not args.exit_at_end:
        print("delta-arc view: close the viewer window to exit", file=sys.stderr)
    viewer = replay(log, speed=args.speed, wait=not args.exit_at_end, camera=camera)
    print(f"showed {viewer.frames_shown} frames of {log['t'][-1]:.3f} s", file=sys.stderr)
    return 0


# --- study ---------------------------------------------------------------------------------------


def _add_study_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "study",
        help="studies beyond the paper: 'robustness' (margins under real sensing and actuation)",
        description="Runs a study and writes its figures, report.md and data into --out.",
    )
    studies = p.add_subparsers(dest="study", required=True, metavar="STUDY")
    r = studies.add_parser(
        "robustness",
        help="delay, noise, encoder and control-rate margins of ARC, C1+C2, PD, sliding mode",
        description=(
            "Bisects, per controller (ARC at the five Table 2 gammas, C1 + C2, PD, the "
            "sliding-mode example), the largest sensing delay and angle noise, the coarsest "
            "encoder and the lowest control rate with realistic sensing it still tracks with; "
            "writes margins.json, report.md and the figures margin_vs_gamma and error_vs_noise."
        ),
    )
    r.add_argument("--out", required=True, metavar="DIR", help="output directory")
    r.add_argument("--quick", action="store_true", help="short runs, 3 bisection steps (~1 min)")
    _add_executor_options(r)
    r.add_argument(
        "--workers", type=int, metavar="N", help="processes or local Dask workers (default: cores)"
    )
    r.add_argument(
        "--sliding-mode",
        metavar="FILE",
        help="the sliding-mode controller file (default: examples/sliding_mode.py of the repo)",
    )
    r.add_argument("--quiet", action="store_true", help="no progress lines")
    r.set_defaults(func=_cmd_study_robustness)


def _cmd_study_robustness(args: argparse.Namespace) -> int:
    from delta_arc.errors import ConfigError
    from delta_arc.studies.robustness import RobustnessSettings, margins_table, robustness

    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, ">= 1")
    executor = "dask" if args.dask and args.executor == "process" else args.executor
    settings = RobustnessSettings.quick() if args.quick else RobustnessSettings()

    def progress(line: str) -> None:
        if not args.quiet:
            print(f"delta-arc study robustness: {line}", file=sys.stderr, flush=True)

    result = robustness(
        args.out,
        settings,
        executor=executor,
        dask=args.dask,
        max_workers=args.workers,
        sliding_mode=args.sliding_mode,
        log=progress,
    )
    print(margins_table(result.margins), end="")
    print(f"{result.runs} runs, wall time {result.wall_time_s:.1f} s")
    print(f"report: {result.out_dir / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
