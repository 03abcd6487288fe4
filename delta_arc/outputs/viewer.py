"""A live view of a run in MuJoCo's interactive viewer, fed block by block and paced to real time.

`LiveViewer` is a sink with the interface of `delta_arc.outputs.recording.RecordingWriter`:
``append(block)`` takes a block of consecutive ticks (a `RunLog` holding only the new rows) and
shows them at ``speed`` x real time; ``close(summary)`` ends the view. The runner can stream a
run into it as it computes; ``delta-arc view RUN_DIR`` replays a finished log through the same
calls.

Start-up: a live run opens the window before it builds and compiles anything (`LiveViewer.open`)
and shows the robot at rest in its initial configuration until the first block arrives, the
window's drawing held to a frame per `IDLE_FRAME_S` meanwhile (``idle``) so that the set-up has
the CPU; see ``scripts/bench_viewer_start.py``.

Pacing: the first tick shown fixes the clock; tick time ``t`` is shown at wall time
``wall0 + (t - t0) / speed``. Frames are taken at about `FRAME_RATE_HZ` of wall time. When the
producer is slower than that (a live run slower than ``speed`` x real time), frames are shown as
they come, never waited for; when the window is closed, the rest is skipped at once.

The viewer needs a display (``DISPLAY``; under CI, Debian's ``xvfb-run``); the window's contents
draw through GLFW whatever ``MUJOCO_GL`` says for offscreen rendering.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc.errors import ConfigError, DependencyError, first_line
from delta_arc.robot import mjcf
from delta_arc.sim.runlog import RunLog

FRAME_RATE_HZ = 60.0  # [Hz] of wall time
DEFAULT_CAMERA = "overview"
MAX_PATH_SEGMENTS = 240  # per drawn path
#: Shadow map of the window [px]: the scene's 4096 makes every frame of a CPU-rendered (Mesa)
#: window, and the window's start, several times slower, and the window renders beside the run.
SHADOW_SIZE = 1024
#: A window opened before the run's first block (`LiveViewer.open` with ``idle``) draws freely
#: this long [s] after the pose at rest (its first frames), then at most one frame per
#: `IDLE_FRAME_S` until the block comes: a CPU-rendered window (Mesa, Xvfb) otherwise draws as
#: fast as it can and takes the cores the run's set-up needs.
IDLE_FIRST_S = 0.6
IDLE_FRAME_S = 0.5
_DESIRED_RGBA = np.array([0.2, 0.85, 0.35, 1.0], dtype=np.float32)
_ACTUAL_RGBA = np.array([0.95, 0.45, 0.2, 1.0], dtype=np.float32)


def _launch_passive(model, data):
    """MuJoCo's passive viewer, without its side panels (the default ``launch``)."""
    return _PassiveWindow(model, data)


class _PassiveWindow:
    """`mujoco.viewer.launch_passive`'s handle, closed for good: `close` waits for its thread.

    The viewer renders on a daemon thread; closing only asks it to stop. A process that exits
    before that thread has torn GLFW down crashes (SIGSEGV at exit, seen after
    ``simulate --viewer``), so `close` joins it.
    """

    def __init__(self, model, data) -> None:
        import threading

        import mujoco.viewer

        before = set(threading.enumerate())
        self._handle = mujoco.viewer.launch_passive(
            model, data, show_left_ui=False, show_right_ui=False
        )
        self._threads = [t for t in threading.enumerate() if t not in before]
        self.cam = self._handle.cam
        self.user_scn = self._handle.user_scn

    def lock(self):
        return self._handle.lock()

    def sync(self) -> None:
        self._handle.sync()

    def is_running(self) -> bool:
        return self._handle.is_running()

    def close(self, timeout_s: float = 10.0) -> None:
        self._handle.close()
        for thread in self._threads:
            thread.join(timeout_s)


class LiveViewer:
    """MuJoCo's interactive viewer showing a run as its blocks arrive, paced to real time.

    Args:
        meta: The run's parameters (`RunLog.meta`, for the model variant); the first block's
            when omitted.
        speed: Simulated seconds per wall second (1 = real time, 0.5 = half speed).
        model_path: Scene MJCF; the committed scene of ``meta["variant"]`` when omitted.
        camera: A scene camera to look through (the mouse can take over), or None for the
            viewer's free camera.
        show_paths: Draw the desired path (as far as it has arrived) and the actual trail.
        launch: ``(model, data) -> handle`` opening the window (default: MuJoCo's
            ``launch_passive``); the handle needs ``sync()``, ``lock()``, ``is_running()``,
            ``close()``, ``cam`` and ``user_scn``. Tests pass a fake.
        clock: Wall clock [s] (default `time.perf_counter`).
        sleep: Waits the given seconds (default `time.sleep`).

    Raises:
        ConfigError: If ``speed`` is not a finite number > 0.
    """

    def __init__(
        self,
        meta: Mapping[str, Any] | None = None,
        *,
        speed: float = 1.0,
        model_path: str | Path | None = None,
        camera: str | None = DEFAULT_CAMERA,
        show_paths: bool = True,
        launch: Callable[[Any, Any], Any] | None = None,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
            raise ConfigError("viewer speed", speed, "a finite speed-up > 0 (1 = real time)")
        self.speed = float(speed)
        self._meta = dict(meta) if meta is not None else None
        self._model_path = Path(model_path) if model_path is not None else None
        self._camera = camera
        self._show_paths = show_paths
        self._launch = launch or _launch_passive
        self._clock = clock
        self._sleep = sleep
        self._handle: Any = None
        self._origin: tuple[float, float] | None = None  # (first tick time, its wall time)
        self._last_time: float | None = None
        self._desired: list[np.ndarray] = []
        self._trail: list[np.ndarray] = []
        self._shown = 0
        self._closed = False
        self._opening: threading.Thread | None = None
        self._open_error: BaseException | None = None
        self._idling: tuple[threading.Thread, threading.Event] | None = None

    # --- lifecycle -------------------------------------------------------------------------------

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    @property
    def frames_shown(self) -> int:
        """Frames handed to the window so far."""
        return self._shown

    def is_running(self) -> bool:
        """Whether the window is open (False before the first block and after closing)."""
        return self._handle is not None and not self._closed and bool(self._handle.is_running())

    def open(
        self, meta: Mapping[str, Any], rest: Any = None, *, background: bool = False,
        idle: bool = False,
    ) -> None:  # fmt: skip
        """Opens the window now, before the first block, with the robot at rest.

        A live run calls it before it builds and compiles anything, so that the window shows
        the robot in its initial configuration while the run sets up instead of nothing. The
        blocks then take over as they arrive.

        Args:
            meta: The run's parameters as far as known (``scenario``, ``variant``,
                ``model_path``): the scene.
            rest: The pose to show: the Delta's (3,) arm angles [rad], or a callable taking
                the scene's compiled model and returning the (nq,) qpos (called on the
                window's thread); None shows the scene's ``qpos0``.
            background: Open it on a thread and return at once (the caller goes on setting
                up the run); `append` and `close` wait for it, and raise what it raised.
            idle: Until the first block, let the window draw at most one frame per
                `IDLE_FRAME_S` once its first frames are drawn (`IDLE_FIRST_S`): the
                run's set-up gets the CPU. It handles the mouse and its close button at each
                of those frames.

        Raises:
            DependencyError: Without a display (at once, or from `append` with ``background``).
            ModelError, ConfigError: For a scene that does not load, or is not the run's.
        """
        if self._handle is not None or self._opening is not None:
            return
        self._meta = dict(meta)
        if not background:
            self._open_at_rest(rest, idle)
            return
        self._opening = threading.Thread(
            target=self._open_at_rest, args=(rest, idle, True), name="viewer-open", daemon=True
        )
        self._opening.start()

    def _open_at_rest(self, rest: Any, idle: bool, keep_error: bool = False) -> None:
        try:
            self._start(self._meta or {}, None)
            if callable(rest):
                self._show(np.asarray(rest(self._model), float), None)
            elif rest is not None:
                geometry = mjcf.run_geometry(self._meta or {}) or _paper_geometry()
                config = mjcf.closed_chain_configuration(geometry, np.asarray(rest, float))
                self._show(mjcf.qpos_from_configuration(self._model, config), None)
            if idle:
                stop = threading.Event()
                thread = threading.Thread(
                    target=self._idle, args=(stop,), name="viewer-idle", daemon=True
                )
                self._idling = (thread, stop)
                thread.start()
        except BaseException as exc:
            if not keep_error:
                raise
            self._open_error = exc

    def _idle(self, stop: threading.Event) -> None:
        """Until ``stop``: the first frames drawn, then the window's loop held between frames.

        MuJoCo's window draws a frame after each time it has taken the viewer's lock, so holding
        the lock pauses it (between frames, never inside one); each release lets it take the
        lock once, handle its input and draw one frame.
        """
        if stop.wait(IDLE_FIRST_S):
            return
        while True:
            with self._handle.lock():
                if stop.wait(IDLE_FRAME_S):
                    return
            if stop.wait(0.02):  # the window's loop takes the lock now
                return

    def _stop_idle(self) -> None:
        if self._idling is not None:
            thread, stop = self._idling
            stop.set()
            thread.join()
            self._idling = None

    def _wait_open(self) -> None:
        """Waits for a window opening on a thread; raises what the opening raised."""
        if self._opening is None:
            return
        self._opening.join()
        self._opening = None
        if self._open_error is not None:
            error, self._open_error = self._open_error, None
            raise error

    def _start(self, meta: Mapping[str, Any], nq: int | None) -> None:
        import mujoco

        from delta_arc.outputs.render import FREE_CAMERA, scene_camera

        self._model, path = mjcf.run_model(dict(meta), self._model_path)
        if nq is not None and nq != self._model.nq:
            raise ConfigError("log qpos width", nq, f"nq = {self._model.nq} of {path}")
        camera = scene_camera(self._model, self._camera or FREE_CAMERA)
        quality = self._model.vis.quality
        quality.shadowsize = min(quality.shadowsize, SHADOW_SIZE)
        quality.offsamples = 0  # the window never renders offscreen: ~0.1 s less to open (Mesa)
        self._data = mujoco.MjData(self._model)
        mujoco.mj_forward(self._model, self._data)
        try:
            self._handle = self._launch(self._model, self._data)
        except Exception as exc:  # no display, no GLFW: say how to get one
            raise DependencyError(
                f"cannot open MuJoCo's viewer ({first_line(exc)}): it needs a display; "
                "headless, run under xvfb-run (Debian: apt-get install xvfb)"
            ) from None
        if camera != FREE_CAMERA:
            with self._handle.lock():
                self._handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                self._handle.cam.fixedcamid = mujoco.mj_name2id(
                    self._model, mujoco.mjtObj.mjOBJ_CAMERA, camera
                )

    # --- the sink interface ----------------------------------------------------------------------

    def append(self, block: RunLog) -> int:
        """Shows a block of consecutive ticks at ``speed`` x real time; returns frames shown.

        Args:
            block: A log holding only the new ticks (`delta_arc.outputs.recording.log_block`).

        Raises:
            ConfigError: If the viewer is closed or the block does not fit the scene's model.
        """
        from delta_arc.outputs.recording import pose_ticks

        if self._closed:
            raise ConfigError("viewer", "closed", "an open viewer (append before close)")
        if len(block) == 0:
            return 0
        self._wait_open()
        self._stop_idle()
        nq = block.arrays["qpos"].shape[1]
        if self._handle is None:
            self._start(self._meta if self._meta is not None else block.meta, nq)
        elif nq != self._model.nq:
            raise ConfigError("log qpos width", nq, f"nq = {self._model.nq} of the open scene")
        t = block["t"]
        if self._origin is None:
            self._origin = (float(t[0]), self._clock())
        frames = pose_ticks(t, FRAME_RATE_HZ / self.speed, self._last_time)
        if frames[-1:].tolist() != [len(block) - 1]:
            frames = np.append(frames, len(block) - 1)  # end on the block's last pose
        self._last_time = float(t[-1])
        qpos = _qpos(block, self._model)
        desired, actual = block["platform_pos_d"], block["platform_pos"]
        self._desired.append(desired[np.all(np.isfinite(desired), axis=1)])
        shown = 0
        for k in frames:
            if not self.is_running():
                break  # the user closed the window: skip the rest
            if np.all(np.isfinite(actual[k])):
                self._trail.append(actual[k].copy())
            if not np.all(np.isfinite(qpos[k])):
                continue
            t0, wall0 = self._origin
            wait = wall0 + (t[k] - t0) / self.speed - self._clock()
            if wait > 0:
                self._sleep(wait)
            self._show(qpos[k], desired[k])
            shown += 1
        self._shown += shown
        return shown

    def _show(self, qpos: np.ndarray, target: np.ndarray | None) -> None:
        import mujoco

        handle = self._handle
        with handle.lock():
            self._data.qpos[:] = qpos
            mujoco.mj_kinematics(self._model, self._data)
            if self._show_paths:
                from delta_arc.outputs.render import _add_polyline, _add_sphere

                scene = handle.user_scn
                scene.ngeom = 0
                for points, rgba in (
                    (np.concatenate([np.zeros((0, 3)), *self._desired]), _DESIRED_RGBA),
                    (np.array(self._trail).reshape(-1, 3), _ACTUAL_RGBA),
                ):
                    if len(points) >= 2:
                        step = max(1, len(points) // MAX_PATH_SEGMENTS)
                        _add_polyline(scene, np.vstack([points[::step], points[-1:]]), rgba, 2.0)
                if target is not None:
                    _add_sphere(scene, target, 0.008, _DESIRED_RGBA)
        handle.sync()

    def wait(self, poll_s: float = 0.05) -> None:
        """Blocks until the user closes the window (returns at once when none is open)."""
        while self.is_running():
            self._sleep(poll_s)

    def close(self, summary: Mapping[str, Any] | None = None) -> None:
        """Closes the window (idempotent). ``summary`` is accepted for the sink interface."""
        del summary
        if self._closed:
            return
        self._closed = True
        try:
            self._wait_open()
        finally:
            self._stop_idle()
            if self._handle is not None:
                self._handle.close()


def _paper_geometry():
    from delta_arc.robot.geometry import DeltaGeometry

    return DeltaGeometry()


def _qpos(block: RunLog, model) -> np.ndarray:
    """The block's MuJoCo qpos; rebuilt from the arm angles when the run did not log it."""
    qpos = block["qpos"]
    if np.all(np.isfinite(qpos[:1])) or not np.all(np.isfinite(block["delta"][:1])):
        return qpos
    config = mjcf.closed_chain_configuration(_paper_geometry(), block["delta"])
    return mjcf.qpos_from_configuration(model, config)


def replay(log: RunLog, *, speed: float = 1.0, wait: bool = False, **kwargs: Any) -> LiveViewer:
    """Shows a finished run in the viewer at ``speed`` x real time (``delta-arc view``).

    Args:
        log: The run's log.
        speed: Simulated seconds per wall second.
        wait: Keep the window open after the run's end until the user closes it.
        **kwargs: Further `LiveViewer` arguments.

    Returns:
        The (closed) viewer, e.g. for `LiveViewer.frames_shown`.
    """
    if len(log) == 0:
        raise ConfigError("log", "0 rows", "at least one tick to show")
    viewer = LiveViewer(log.meta, speed=speed, **kwargs)
    with viewer:
        viewer.append(log)
        if wait:
            viewer.wait()
        viewer.close(log.meta.get("summary"))
    return viewer
