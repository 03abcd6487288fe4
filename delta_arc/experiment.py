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
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from delta_arc.errors import OutputError, ResourceError
from delta_arc.progress import COMPILE_NOTICE, Progress
from delta_arc.runlog import LogWriter, RunLog, bytes_per_tick
from delta_arc.scenario import Scenario

if TYPE_CHECKING:  # the runner (MuJoCo, numba, scipy) loads only when a run starts
    from delta_arc import runner

#: Ticks per block fed to the `LogWriter` (about 1.8 MB of a 4 kHz log with qpos).
LOG_BLOCK_TICKS = 4096

#: Resident bytes per tick of the current runner, in units of the log's bytes per tick: the
#: log, the compiled loop's row buffer, the reference and the figures' copies (7 MB per simulated
#: second measured at 4 kHz with qpos). Until the runner streams; then the log is flat.
IN_MEMORY_LOG_FACTOR = 4.0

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
        video_settings: Keyword arguments of `delta_arc.render.VideoSettings`.
    """

    figures: bool = True
    rrd: bool = True
    spawn: bool = False
    connect: str | None = None
    video: bool = False
    video_settings: dict[str, Any] = field(default_factory=dict)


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
        _check_target(self.out, overwrite)
        parent = self.out.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(
                self.out, f"cannot create its parent ({_reason(exc)})", "choose a writable --out"
            ) from None
        self._lock = _Lock(parent / f".{self.out.name}.lock", self.out)
        try:
            self.path = parent / f".{self.out.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
            self.path.mkdir()
        except OSError as exc:
            self._lock.release()
            raise OutputError(
                self.out, f"cannot write beside it ({_reason(exc)})", "choose a writable --out"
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

    def abort(self) -> None:
        """Removes the temporary directory; ``out_dir`` stays as it was."""
        if not self.done:
            self.done = True
            shutil.rmtree(self.path, ignore_errors=True)
            self._lock.release()


def _check_target(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise OutputError(out, "is a file, not a directory", "choose a directory path for --out")
    if out.is_dir() and not overwrite:
        try:
            empty = not any(out.iterdir())
        except OSError as exc:
            raise OutputError(out, f"cannot list it ({_reason(exc)})") from None
        if not empty:
            raise OutputError(
                out,
                "exists and is not empty (a previous run?)",
                "pass --overwrite to replace it whole, or choose another --out",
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
                    out, f"cannot write beside it ({_reason(exc)})", "choose a writable --out"
                ) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise OutputError(
                    out,
                    "another delta-arc run is writing it now",
                    "wait for it to finish, or choose another --out",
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


def _robot_nq() -> int:
    import mujoco

    from delta_arc import mjcf

    return mujoco.MjModel.from_xml_path(str(mjcf.model_path("lumped", scene=False))).nq


def check_resources(scenario: Scenario, out_dir: str | Path, *, streaming: bool = False) -> None:
    """Refuses a run whose log would not fit on the disk (or, unless streamed, in memory).

    Estimates from the log's bytes per row times its rows (``run.log_rate_hz`` decimates) against
    the free space of ``out_dir``'s filesystem and, for a runner that holds the whole log,
    ``MemAvailable``.

    Raises:
        ResourceError: With the estimate, what is available, and how to make the run fit.
    """
    rs = scenario.run
    row = bytes_per_tick(_robot_nq())
    hint = "shorten run.duration or set run.log_rate_hz (e.g. --set run.log_rate_hz=100)"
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
    if not streaming:  # until the runner streams
        memory_needed = IN_MEMORY_LOG_FACTOR * row * rs.ticks()
        available = _available_memory()
        if available is not None and memory_needed > available:
            raise ResourceError(
                "memory",
                memory_needed,
                available,
                "shorten run.duration (this runner holds every tick in memory)",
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


def simulate_phases(outputs: Outputs) -> list[str]:
    """The phases `simulate_to_directory` goes through with these outputs, in order."""
    phases = ["simulate", "log"]
    if outputs.figures:
        phases.append("figures")
    if outputs.rrd or outputs.spawn or outputs.connect:
        phases.append("recording")
    if outputs.video:
        phases.append("video")
    return phases


def simulate_to_directory(
    scenario: Scenario,
    out_dir: str | Path,
    outputs: Outputs | None = None,
    progress: bool | Progress = False,
    *,
    overwrite: bool = False,
) -> tuple[runner.RunResult, dict[str, Path]]:
    """Runs a scenario and writes its artefacts into ``out_dir``, as a transaction.

    Args:
        scenario: What to run.
        out_dir: The run directory; refused if it exists and is not empty, unless ``overwrite``.
        outputs: Which artefacts besides summary.json and log.npz.
        progress: A `Progress` display, or True for one on stderr (live on a terminal).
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
    run_dir = RunDirectory(out_dir, overwrite=overwrite)
    try:
        check_resources(scenario, run_dir.out)
        tmp = run_dir.path
        writer = LogWriter(tmp / "log.npz", {"scenario": scenario.to_dict()})
        needs_qpos = outputs.rrd or outputs.video or outputs.spawn or outputs.connect is not None
        result = _run_with_progress(scenario, display, needs_qpos)
    except BaseException:
        run_dir.abort()
        raise
    written: dict[str, Path] = {}
    try:
        with display.phase("log"):
            written["log"] = _write_log_in_blocks(result, writer)
            summary_path = tmp / "summary.json"
            summary_path.write_text(json.dumps(jsonable(result.summary), indent=2) + "\n")
            written["summary"] = summary_path
        if result.log.size:
            _write_artefacts(result.log, tmp, outputs, display, written)
    finally:  # diverged, interrupted or failing artefacts: what was written is kept
        display.close()
        out = run_dir.commit()
    return result, {name: out / path.relative_to(tmp) for name, path in written.items()}


def _write_artefacts(
    log: RunLog, tmp: Path, outputs: Outputs, display: Progress, written: dict[str, Path]
) -> None:
    if outputs.figures:
        from delta_arc.plots import write_run_figures

        with display.phase("figures"):
            for path in write_run_figures(log, tmp):
                written[path.stem] = path
    if outputs.rrd or outputs.spawn or outputs.connect:
        from delta_arc.recording import write_recording

        with display.phase("recording"):
            rrd = write_recording(
                log,
                tmp / "run.rrd" if outputs.rrd else None,
                spawn=outputs.spawn,
                connect=outputs.connect,
            )
        if rrd is not None:
            written["rrd"] = rrd
    if outputs.video:
        from delta_arc.render import VideoSettings, render_video

        with display.phase("video"):
            written["video"] = render_video(
                log, tmp / "video.mp4", VideoSettings(**outputs.video_settings)
            )


# --- until the runner streams --------------------------------------------------------------------
# The runner still takes ``progress: bool`` and returns the whole log in memory. These adapters
# give the rest of the flow its final shape: the main session's runner calls
# ``progress(phase, done, total)`` and appends blocks to a `LogWriter` itself; replace both.


def _run_with_progress(scenario: Scenario, display: Progress, record_qpos: bool):
    """Calls `runner.run` with the display (until the runner streams)."""
    from delta_arc import runner

    if _will_compile(scenario):
        display.notice(COMPILE_NOTICE)
    with display.phase("simulate"):
        result = runner.run(scenario, progress=display.live, record_qpos=record_qpos)
    return result


def _write_log_in_blocks(result: runner.RunResult, writer: LogWriter) -> Path:
    """Feeds the finished log to a `LogWriter` block by block (until the runner streams)."""
    log = result.log
    writer.meta.update({k: v for k, v in log.meta.items() if k != "summary"})
    for start in range(0, log.size, LOG_BLOCK_TICKS):
        writer.append(log.rows(start, start + LOG_BLOCK_TICKS))
    return writer.close(result.summary)


def _will_compile(scenario: Scenario) -> bool:
    """Whether the run's compiled loop finds no numba cache of its kernels (a first run)."""
    import importlib.util

    if scenario.run.plant == "ode" or scenario.run.loop not in ("auto", "compiled"):
        return False
    spec = importlib.util.find_spec("delta_arc.kernels")
    if spec is None or spec.origin is None:
        return False
    cache_dirs = [Path(spec.origin).parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        cache_dirs.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    return not any(any(d.rglob("kernels.tick-*.nbi")) for d in cache_dirs if d.is_dir())
