"""One run into a directory: summary.json, log.npz, paper-style figures, run.rrd and video.mp4.

What ``delta-arc simulate`` does, as a library function the sweeps and the reproduction reuse.
Everything that was logged is written even when the run diverged or was interrupted.

A run directory is a transaction (`RunDirectory`): the run writes into a fresh temporary
directory beside ``out_dir`` (``.NAME.tmp-<pid>-<random>``) and moves it into place at the end,
also when it diverged or was interrupted. An existing non-empty ``out_dir`` is refused unless
``overwrite`` is given, and is then replaced whole; a lock beside it (``.NAME.lock``) refuses a
second concurrent run on the same directory at once. Writability, disk space and memory are
checked before anything is simulated. A run killed with ``kill -9`` leaves ``out_dir`` as it was;
its temporary directory keeps the log stream, readable with `RunLog.load`.
"""

from __future__ import annotations

import errno
import json
import math
import os
import secrets
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from delta_arc.errors import OutputError, ResourceError
from delta_arc.outputs.progress import Progress
from delta_arc.sim.runlog import LogWriter, RunLog, bytes_per_tick
from delta_arc.sim.scenario import Scenario

if TYPE_CHECKING:  # the runner (MuJoCo, numba, scipy) loads only when a run starts
    from delta_arc.control import Controller
    from delta_arc.sim import runner
    from delta_arc.trajectory import Trajectory

#: Resident bytes per kept log byte: the log and the figures' and video's copies of it.
IN_MEMORY_LOG_FACTOR = 3.0

#: The most log kept in memory for the figures and the video [bytes]. A longer log is kept
#: decimated to fit (every k-th stored row, said in a notice and ``log.meta["kept_every"]``):
#: memory stays flat in the duration, and log.npz and run.rrd still hold every stored row.
KEEP_LOG_BYTES = 1e8

#: Disk bytes per logged byte: the stream plus the npz packed from it at the end.
DISK_LOG_FACTOR = 2.0


@dataclass(frozen=True)
class Outputs:
    """Which artefacts to write besides summary.json and log.npz.

    Attributes:
        figures: Paper-style PNGs.
        rrd: The Rerun recording ``run.rrd``.
        spawn: Also stream the recording to a spawned viewer.
        connect: Also stream the recording to a viewer at this address.
        video: ``video.mp4``.
        video_settings: Keyword arguments of `delta_arc.outputs.render.VideoSettings`.
    """

    figures: bool = True
    rrd: bool = True
    spawn: bool = False
    connect: str | None = None
    video: bool = False
    video_settings: dict[str, Any] = field(default_factory=dict)
    viewer: bool = False
    viewer_speed: float = 1.0


class _ViewerAtStart:
    """The live viewer of a run, its window opened first, before the run is built.

    The window opens and shows the robot at rest in the scenario's initial configuration
    before the run imports, builds and compiles anything; then, until the first block comes,
    it draws at most one frame per `delta_arc.outputs.viewer.IDLE_FRAME_S` (`LiveViewer.open`
    with ``idle``), so that the set-up has the CPU. Opened beside the set-up instead (on a
    thread), the window and the set-up each took about twice as long on a 2-core machine with
    CPU rendering: both need the cores, a window drawing as fast as it can most of them.
    """

    def __init__(self, scenario: Scenario, speed: float) -> None:
        from delta_arc.outputs.viewer import LiveViewer
        from delta_arc.robot import mjcf

        self.viewer = LiveViewer(speed=speed)  # paced as the blocks arrive
        settings = scenario.robot_settings
        meta = {"scenario": scenario.to_dict(), "variant": mjcf.plant_variant(scenario.run.plant)}
        if not settings.is_delta:
            meta["model_path"] = settings.mjcf
        initial = scenario.initial.delta

        def at_rest(model):
            """(nq,) qpos of the robot at its start: ``[initial]``, or its keyframe."""
            import numpy as np

            robot = settings.build()  # the run's own robot (built once per settings)
            if robot is not None:
                return robot.complete(np.asarray(initial, float)) if initial else robot.home_qpos
            from delta_arc.robot.geometry import HOME_DELTA

            delta = np.asarray(initial, float) if initial else np.full(3, HOME_DELTA)
            config = mjcf.closed_chain_configuration(scenario.robot(), delta)
            return mjcf.qpos_from_configuration(model, config)

        self.viewer.open(meta, at_rest, idle=True)


def jsonable(x: Any) -> Any:
    """Floats that are nan/inf become None so the JSON is standard."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    return x


class RunDirectory:
    """A run directory written as a transaction (see the module docstring).

    Creating one checks ``out_dir`` (not a file; empty, missing, or ``overwrite``), takes the
    lock beside it and makes the temporary directory: every problem is an `OutputError` before
    any work. Write the artefacts into `path`, then `commit` (or `abort`).

    Args:
        out_dir: Where the run is to end up.
        overwrite: Replace a non-empty ``out_dir`` whole.

    Raises:
        OutputError: For an ``out_dir`` that is a file, not empty (without ``overwrite``), not
            writable, or being written by another run.
    """

    def __init__(self, out_dir: str | Path, overwrite: bool = False) -> None:
        self.out = Path(out_dir).absolute()
        self.overwrite = overwrite
        check_target(self.out, overwrite)
        parent = self.out.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(
                self.out,
                f"cannot create its parent ({_reason(exc)})",
                "choose a writable `out_dir`",
            ) from None
        self._lock = _Lock(parent / f".{self.out.name}.lock", self.out)
        try:
            self.path = parent / f".{self.out.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
            self.path.mkdir()
        except OSError as exc:
            self._lock.release()
            raise OutputError(
                self.out, f"cannot write beside it ({_reason(exc)})", "choose a writable `out_dir`"
            ) from None
        self.done = False

    def commit(self) -> Path:
        """Moves the temporary directory into place (replacing ``out_dir`` if allowed).

        Returns:
            ``out_dir``.

        Raises:
            OutputError: If another process created ``out_dir`` meanwhile; this run's outputs
                are then kept beside it in ``NAME.run-<pid>`` (named in the message).
        """
        try:
            old = None
            if self.out.is_dir() and self.overwrite and foreign_entries(self.out):
                self.done = True  # files appeared meanwhile: this run stays beside, out as it is
                self._lock.release()
                raise OutputError(
                    self.out,
                    "files no delta-arc run wrote appeared in it while this one ran",
                    f"this run's outputs are in {self.path}",
                )
            if self.out.is_dir() and (self.overwrite or not any(self.out.iterdir())):
                old = self.out.with_name(f".{self.out.name}.old-{os.getpid()}")
                self.out.rename(old)
            try:
                self.path.rename(self.out)
            except OSError as exc:
                if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.ENOTDIR, errno.EISDIR):
                    raise
                kept = self.out.with_name(f"{self.out.name}.run-{os.getpid()}")
                self.path.rename(kept)
                raise OutputError(
                    self.out,
                    "another run wrote it while this one ran",
                    f"this run's outputs are in {kept}",
                ) from None
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        except OSError as exc:
            raise OutputError(
                self.out,
                f"cannot move the run into place ({_reason(exc)})",
                f"its outputs are in {self.path}",
            ) from None
        finally:
            self.done = True
            self._lock.release()
        return self.out

    def keep(self) -> Path:
        """Leaves the temporary directory as it is (a partial run); ``out_dir`` stays as it was.

        Returns:
            The temporary directory.
        """
        if not self.done:
            self.done = True
            self._lock.release()
        return self.path

    def abort(self) -> None:
        """Removes the temporary directory; ``out_dir`` stays as it was."""
        if not self.done:
            self.done = True
            shutil.rmtree(self.path, ignore_errors=True)
            self._lock.release()


#: The entries a run directory holds: what this project writes there. ``overwrite`` replaces
#: a directory that holds nothing else.
RUN_ENTRIES = frozenset(
    {"summary.json", "log.npz", "log.stream", "run.rrd", "run.rrd.partial", "video.mp4",
     "scenario.toml"}
)  # fmt: skip
#: The figures of a run (`delta_arc.outputs.plots.write_run_figures`), as PNG and PDF.
FIGURE_STEMS = ("errors", "rho_hat", "torques", "path_3d")


def foreign_entries(out: Path) -> list[str]:
    """The entries of ``out`` that no run of this project writes (sorted)."""
    names = []
    for entry in out.iterdir():
        name = entry.name
        figure = entry.suffix in (".png", ".pdf") and entry.stem in FIGURE_STEMS
        if name not in RUN_ENTRIES and not figure:
            names.append(name)
    return sorted(names)


def check_target(out: Path, overwrite: bool) -> None:
    """Refuses an ``out`` a run may not be written to.

    That is a file, a non-empty directory without ``overwrite`` and, with it, the working
    directory (or one above it) or a directory holding anything but a run (`RUN_ENTRIES`).

    Raises:
        OutputError: Naming what is wrong and what to do.
    """
    if out.exists() and not out.is_dir():
        raise OutputError(out, "is a file, not a directory", "choose a directory for `out_dir`")
    if not out.is_dir():
        return
    try:
        empty = not any(out.iterdir())
        foreign = foreign_entries(out) if overwrite and not empty else []
    except OSError as exc:
        raise OutputError(out, f"cannot list it ({_reason(exc)})") from None
    if empty:
        return
    if not overwrite:
        raise OutputError(
            out,
            "exists and is not empty (a previous run?)",
            "pass `overwrite=True` to replace a previous run there, or choose another `out_dir`",
        )
    cwd = Path.cwd().resolve()
    if cwd == out.resolve() or out.resolve() in cwd.parents:
        raise OutputError(
            out,
            "is the working directory (or holds it): `overwrite=True` would replace it",
            "choose a new directory for `out_dir`, e.g. runs/NAME",
        )
    if foreign:
        more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        shown = ", ".join(foreign[:3]) + more
        raise OutputError(
            out,
            f"holds files no delta-arc run wrote ({shown}): `overwrite=True` replaces only a run",
            "move them away, or choose another `out_dir`",
        )


class _Lock:
    """An exclusive, non-blocking flock on a file beside the output, removed on release."""

    def __init__(self, path: Path, out: Path) -> None:
        import fcntl

        self.path = path
        while True:
            try:
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise OutputError(
                    out, f"cannot write beside it ({_reason(exc)})", "choose a writable `out_dir`"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise OutputError(
                    out,
                    "another delta-arc run is writing it now",
                    "wait for it to finish, or choose another `out_dir`",
                ) from None
            try:  # the holder before us may have removed the file while we opened it
                same = os.fstat(fd).st_ino == os.stat(path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self.fd: int | None = fd
                return
            os.close(fd)

    def release(self) -> None:
        if self.fd is not None:
            self.path.unlink(missing_ok=True)  # while holding it: see the check above
            os.close(self.fd)
            self.fd = None


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _row_bytes(scenario: Scenario) -> int:
    """Bytes of one stored log row of the scenario's robot (its nq and actuated joints)."""
    robot = scenario.robot_settings.build()  # the run's own robot: built once per settings
    if robot is not None:
        return bytes_per_tick(robot.model.nq, robot.n_actuated)
    from delta_arc.robot import loading, mjcf

    path = mjcf.model_path("lumped", scene=False, geometry=scenario.robot())
    return bytes_per_tick(loading.load_model(path, "as-written").nq)


def log_bytes(scenario: Scenario) -> float:
    """Bytes of the run's whole stored log (rows at ``run.log_rate_hz`` times bytes per row)."""
    return _row_bytes(scenario) * scenario.run.logged_rows()


def keeps_log(outputs: Outputs) -> bool:
    """Whether the run keeps its log in memory: for figures or a video."""
    return outputs.figures or outputs.video


def kept_rows(scenario: Scenario) -> int:
    """The most rows of the log kept in memory for the figures and the video."""
    return max(1, int(KEEP_LOG_BYTES // _row_bytes(scenario)))


def check_resources(scenario: Scenario, out_dir: str | Path, *, streaming: bool = False) -> None:
    """Refuses a run whose log would not fit on the disk (or, unless streamed, in memory).

    Estimates from the log's bytes per row times its rows (``run.log_rate_hz`` decimates) against
    the free space of ``out_dir``'s filesystem and, for a log kept in memory (not ``streaming``),
    ``MemAvailable``; a log kept in memory is decimated to at most `KEEP_LOG_BYTES`.

    Raises:
        ResourceError: With the estimate, what is available, and how to make the run fit.
    """
    rs = scenario.run
    row = _row_bytes(scenario)
    hint = "shorten run.duration or set run.log_rate_hz (e.g. 100)"
    disk_needed = DISK_LOG_FACTOR * row * rs.logged_rows()
    probe = Path(out_dir).absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        free = shutil.disk_usage(probe).free
    except OSError:
        free = None
    if free is not None and disk_needed > free:
        raise ResourceError("disk", disk_needed, free, f"{hint}, or write to another disk")
    if not streaming:
        memory_needed = IN_MEMORY_LOG_FACTOR * min(row * rs.logged_rows(), KEEP_LOG_BYTES)
        available = _available_memory()
        if available is not None and memory_needed > available:
            raise ResourceError(
                "memory",
                memory_needed,
                available,
                "shorten run.duration, or set run.log_rate_hz (the figures need the log in memory)",
            )


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


#: The resolved scenario of a run, in its directory (`rerunnable`, `Scenario.to_toml`).
SCENARIO_FILE = "scenario.toml"


def rerunnable(scenario: Scenario) -> Scenario:
    """The scenario with the files it names made absolute, so it loads from any directory.

    The waypoint file and a ``path/to/file.py:Class`` controller given through the Python API
    may be relative to the current directory; the run directory's copy names them absolutely.
    """
    from delta_arc.sim.scenario import resolve_paths

    values = {
        "trajectory.file": scenario.trajectory.file,
        "controller.kind": scenario.controller.kind,
    }
    changed = {k: v for k, v in resolve_paths(values).items() if v and v != values[k]}
    return scenario.with_overrides(changed) if changed else scenario


def simulate_phases(outputs: Outputs) -> list[str]:
    """The phases `simulate_to_directory` goes through with these outputs, in order."""
    phases = ["simulate", "log"]  # the log and the recording stream during "simulate"
    if outputs.figures:
        phases.append("figures")
    if outputs.video:
        phases.append("video")
    return phases


def simulate_to_directory(
    scenario: Scenario,
    out_dir: str | Path,
    outputs: Outputs | None = None,
    progress: bool | Progress = False,
    *,
    controller: Controller | None = None,
    trajectory: Trajectory | None = None,
    overwrite: bool = False,
) -> tuple[runner.RunResult, dict[str, Path]]:
    """Runs a scenario and writes its artefacts into ``out_dir``, as a transaction.

    Args:
        scenario: What to run.
        out_dir: The run directory; refused if it exists and is not empty, unless ``overwrite``.
        outputs: Which artefacts besides summary.json and log.npz.
        progress: A `Progress` display, or True for one on stderr (live on a terminal).
        controller: A controller object instead of the scenario's (see `runner.run`).
        trajectory: A trajectory instead of the scenario's.
        overwrite: Replace a non-empty ``out_dir`` whole.

    Returns:
        The run result and ``{artefact: path}`` of what was written (paths in ``out_dir``).

    Raises:
        OutputError: For an ``out_dir`` that cannot be written (before anything runs).
        ResourceError: For a log that would not fit (before anything runs).
        ConfigError: For a control rate that is not a whole number of physics steps.
    """
    outputs = outputs or Outputs()
    if scenario.run.plant != "ode":
        scenario.run.substeps()  # a bad control rate is refused before anything is created
    if isinstance(progress, Progress):
        display = progress
    else:
        display = Progress("simulate", simulate_phases(outputs), quiet=not progress)
    keep = keeps_log(outputs)
    run_dir = RunDirectory(out_dir, overwrite=overwrite)
    viewer = None
    try:
        check_resources(scenario, run_dir.out, streaming=not keep)
        viewer = _ViewerAtStart(scenario, outputs.viewer_speed) if outputs.viewer else None
        from delta_arc.sim import runner  # MuJoCo, numba, Pinocchio: after the window is up

        tmp = run_dir.path
        (tmp / SCENARIO_FILE).write_text(rerunnable(scenario).to_toml())
        writer = LogWriter(tmp / "log.npz", {"scenario": scenario.to_dict()})
        timed = {"log_file_s": _TimedSink(writer)}
        sinks: list = [timed["log_file_s"]]
        needs_qpos = (
            outputs.rrd
            or outputs.video
            or outputs.spawn
            or outputs.viewer
            or (outputs.connect is not None)
        )
        recorder = _recorder(tmp, outputs)
        if recorder is not None:
            timed["recording_s"] = _TimedSink(recorder)
            sinks.append(timed["recording_s"])
        if viewer is not None:
            sinks.append(viewer.viewer)
        keep_rows = kept_rows(scenario)
        every = runner.kept_every(scenario, keep_rows)
        if keep and every > 1:
            display.notice(
                f"the log ({log_bytes(scenario) / 1e9:.2f} GB) is long: the figures and the video "
                f"show one logged row in {every}; log.npz and the recording hold them all"
            )
        with display.phase("simulate"):
            result = runner.run(
                scenario,
                controller=controller,
                trajectory=trajectory,
                sinks=sinks,
                progress=display,
                record_qpos=needs_qpos,
                keep_log=keep,
                keep_rows=keep_rows,
            )
    except BaseException:
        if viewer is not None:  # refused or failed before the end: the window goes too
            viewer.viewer.close()
        run_dir.abort()
        raise
    written: dict[str, Path] = {"log": writer.path, "scenario": tmp / SCENARIO_FILE}
    timing = result.summary.setdefault("timing", {})
    timing.update({key: sink.seconds for key, sink in timed.items()})
    summary_path = tmp / "summary.json"
    try:
        with display.phase("log"):
            provenance = result.summary.setdefault("provenance", {})
            provenance["command_line"] = list(sys.argv)
            # What scenario.toml does not hold: objects passed instead of its sections.
            provenance["replaced_by_objects"] = [
                name
                for name, obj in (("controller", controller), ("trajectory", trajectory))
                if obj is not None
            ]
            _write_summary(summary_path, result.summary)
            written["summary"] = summary_path
        if recorder is not None and recorder.path is not None and recorder.path.is_file():
            written["rrd"] = recorder.path
        if result.log.size:
            _write_artefacts(result.log, tmp, outputs, display, written, timing)
            _write_summary(summary_path, result.summary)  # with the artefacts' timing
        check_written(written)
    except (OSError, OutputError) as exc:  # a full disk: nothing half-written is committed
        display.close()
        kept = run_dir.keep()
        problem = _reason(exc) if isinstance(exc, OSError) else exc.problem
        raise OutputError(
            run_dir.out,
            f"the run's outputs could not be written ({problem})",
            f"{run_dir.out} is as it was; what was written is in {kept} (free space and rerun)",
        ) from None
    except BaseException:  # interrupted or failing artefacts: what was written is kept
        display.close()
        run_dir.commit()
        raise
    display.close()
    out = run_dir.commit()
    return result, {name: out / path.relative_to(tmp) for name, path in written.items()}


def check_written(written: dict[str, Path]) -> None:
    """Reads back what a run wrote before it is committed: a full disk shows here.

    Raises:
        OutputError: For a summary that does not parse, a log whose archive is cut short, or
            an empty recording.
    """
    import zipfile

    for name in ("summary", "log", "rrd"):
        path = written.get(name)
        if path is None or not path.exists():
            continue
        try:
            if name == "summary":
                json.loads(path.read_text())
            elif name == "log":
                zipfile.ZipFile(path).close()  # its central directory is written last
            elif path.stat().st_size == 0:
                raise ValueError("the file is empty")
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise OutputError(path, f"is incomplete after writing ({exc})") from None


def _write_summary(path: Path, summary: dict[str, Any]) -> None:
    path.write_text(json.dumps(jsonable(summary), indent=2) + "\n")


class _TimedSink:
    """A sink as it is, with the wall time its ``append`` and ``close`` took (``seconds``)."""

    def __init__(self, sink: Any) -> None:
        self.sink, self.seconds = sink, 0.0
        self.thread_safe = bool(getattr(sink, "thread_safe", False))

    def append(self, block: RunLog) -> None:
        start = time.perf_counter()
        try:
            self.sink.append(block)
        finally:
            self.seconds += time.perf_counter() - start

    def close(self, summary: dict[str, Any]) -> None:
        start = time.perf_counter()
        try:
            self.sink.close(summary)
        finally:
            self.seconds += time.perf_counter() - start


def _write_artefacts(
    log: RunLog, tmp: Path, outputs: Outputs, display: Progress, written: dict[str, Path],
    timing: dict[str, float],
) -> None:  # fmt: skip
    if outputs.figures:
        start = time.perf_counter()
        from delta_arc.outputs.plots import write_run_figures

        with display.phase("figures"):
            for path in write_run_figures(log, tmp):
                written[path.stem] = path
        timing["figures_s"] = time.perf_counter() - start
    if outputs.video:
        start = time.perf_counter()
        from delta_arc.outputs.render import VideoSettings, render_video

        with display.phase("video"):
            written["video"] = render_video(
                log, tmp / "video.mp4", VideoSettings(**outputs.video_settings)
            )
        timing["video_s"] = time.perf_counter() - start


def _recorder(tmp: Path, outputs: Outputs):
    """The recording sink the run streams into (None without a recording)."""
    if not (outputs.rrd or outputs.spawn or outputs.connect):
        return None
    from delta_arc.outputs.recording import RecordingWriter

    return RecordingWriter(
        tmp / "run.rrd" if outputs.rrd else None, spawn=outputs.spawn, connect=outputs.connect
    )
