"""``delta-arc interact``: MuJoCo's viewer with the controller running in the control callback.

The scenario's plant runs live in MuJoCo's passive viewer, paced to real time (or ``speed``):
the controller is installed as MuJoCo's control callback (`delta_arc.ControlCallback`), so
whatever moves the robot, MuJoCo's mouse perturbation included (double-click the platform,
then Ctrl + right-drag to push it), reaches the controller through the sensing stage as any
disturbance does. The reference path is drawn, with the point the platform should be at; an
overlay shows the time and the tracking error |r|. After the scenario's duration the reference
holds its last point. A scripted push (``push``: a force on the platform over a time window,
through ``xfrc_applied``) shows the response without a mouse.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from delta_arc.control import Controller
from delta_arc.errors import ConfigError, DependencyError, SimulationDiverged
from delta_arc.sim.scenario import Scenario

FRAME_RATE_HZ = 60.0  # [Hz] of wall time
_PATH_RGBA = np.array([0.2, 0.85, 0.35, 1.0], dtype=np.float32)
_PUSH_RGBA = np.array([0.9, 0.2, 0.2, 1.0], dtype=np.float32)


@dataclass(frozen=True)
class Push:
    """A force on the platform over a time window (through ``xfrc_applied``).

    Attributes:
        force: (3,) force in the world frame [N].
        start: When it starts [s of simulated time].
        duration: How long it lasts [s].
    """

    force: tuple[float, float, float]
    start: float = 1.0
    duration: float = 0.2

    def __post_init__(self) -> None:
        if len(self.force) != 3 or not all(math.isfinite(f) for f in self.force):
            raise ConfigError("push force", self.force, "three finite numbers [N]")
        if not (math.isfinite(self.start) and self.start >= 0):
            raise ConfigError("push start", self.start, "a time >= 0 [s]")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ConfigError("push duration", self.duration, "a duration > 0 [s]")

    def active(self, t: float) -> bool:
        """Whether the push acts at time t."""
        return self.start <= t < self.start + self.duration


@dataclass
class Session:
    """What an interactive session saw, frame by frame.

    Attributes:
        t: Simulated time of each frame [s].
        error: |r| at the last control tick before each frame [rad].
        ticks: Control ticks computed.
        divergence: The first divergence the callback saw, if any.
        frames: Frames handed to the viewer.
    """

    t: list[float] = field(default_factory=list)
    error: list[float] = field(default_factory=list)
    ticks: int = 0
    divergence: SimulationDiverged | None = None
    frames: int = 0

    def peak_error(self, start: float, stop: float) -> float:
        """Largest |r| over the frames in [start, stop) [rad] (nan if none)."""
        t, e = np.array(self.t), np.array(self.error)
        inside = (t >= start) & (t < stop)
        return float(e[inside].max()) if inside.any() else math.nan


def check_display() -> None:
    """Refuses to open a window where there is no display, naming xvfb-run.

    Raises:
        DependencyError: On Linux without ``DISPLAY`` or ``WAYLAND_DISPLAY``.
    """
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise DependencyError(
            "no display for MuJoCo's viewer (DISPLAY is not set); headless, run it under "
            "xvfb-run: xvfb-run -a delta-arc interact ... (Debian: apt-get install xvfb)"
        )


def _launch(model, data):
    """MuJoCo's passive viewer (closed for good on `close`)."""
    from delta_arc.outputs.viewer import _PassiveWindow

    return _PassiveWindow(model, data)


def interact(
    scenario: Scenario,
    controller: Controller | None = None,
    *,
    speed: float = 1.0,
    exit_after: float | None = None,
    push: Push | None = None,
    launch: Callable[[Any, Any], Any] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
) -> Session:
    """Runs the scenario live in MuJoCo's viewer with the controller in the control callback.

    Args:
        scenario: The scenario (a MuJoCo plant).
        controller: A controller instead of the scenario's.
        speed: Simulated seconds per wall second.
        exit_after: Close the window after this much simulated time (None: when the user
            closes it).
        push: A scripted force on the platform.
        launch: ``(model, data) -> handle`` (default: MuJoCo's passive viewer); tests pass a
            fake.
        clock: Wall clock [s].
        sleep: Waits the given seconds.

    Returns:
        What the session saw (`Session`).

    Raises:
        ConfigError: For a bad speed or duration, or a scenario the callback cannot run.
        DependencyError: Without a display.
    """
    import mujoco

    from delta_arc.sim.callback import ControlCallback

    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise ConfigError("speed", speed, "a finite speed-up > 0 (1 = real time)")
    if exit_after is not None and not (math.isfinite(exit_after) and exit_after > 0):
        raise ConfigError("exit_after", exit_after, "a simulated time > 0 [s]")
    cb = ControlCallback.from_scenario(scenario, controller)
    if launch is None:
        check_display()
        launch = _launch
    m, d = cb.model, cb.data
    platform = cb.payload_body
    path = _platform_path(cb)
    try:
        handle = launch(m, d)
    except Exception as exc:  # no display, no GLFW: say how to get one
        raise DependencyError(
            f"cannot open MuJoCo's viewer ({str(exc).strip().splitlines()[0] if str(exc) else exc}"
            "): it needs a display; headless, run under xvfb-run (Debian: apt-get install xvfb)"
        ) from None
    _aim_camera(handle, cb)
    session = Session()
    physics_dt = m.opt.timestep
    try:
        with cb:
            wall0, done = clock(), 0  # physics steps done, counted as integers
            last = round(exit_after / physics_dt) if exit_after is not None else None
            while handle.is_running():
                due = int((clock() - wall0) * speed / physics_dt)
                if last is not None:
                    due = min(due, last)
                steps = min(due - done, int(0.1 * speed / physics_dt) + 1)  # a frame at most
                with handle.lock():
                    for _ in range(max(steps, 0)):
                        done += 1
                        if push is not None:
                            on = push.active(d.time)
                            d.xfrc_applied[platform, :3] = push.force if on else 0.0
                        mujoco.mj_step(m, d)
                    _draw(handle, cb, path, push, platform)
                    _overlay(handle, cb)
                handle.sync()
                session.frames += 1
                session.t.append(float(d.time))
                session.error.append(cb.tracking_error)
                if last is not None and done >= last:
                    break
                wait = wall0 + done * physics_dt / speed + 1.0 / FRAME_RATE_HZ - clock()
                sleep(min(max(wait, 0.0), 1.0 / FRAME_RATE_HZ))
    finally:
        handle.close()
    session.ticks, session.divergence = cb.ticks, cb.divergence
    return session


def _platform_path(cb) -> np.ndarray:
    """(K, 3) the reference platform path over the sampled duration, for drawing [m]."""
    duration = max(cb.duration, cb.dt)
    t = np.linspace(0.0, duration, 240)
    p, _, _ = cb.trajectory.platform(t)
    return np.asarray(p)


def _aim_camera(handle, cb) -> None:
    """The free camera, looking at the platform from the side and above (the mouse moves it)."""
    import mujoco

    with handle.lock():
        cam = handle.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = cb.plant.end_effector_pos + np.array([0.0, 0.0, 0.15])
        cam.distance, cam.azimuth, cam.elevation = 1.1, 135.0, -20.0


def _draw(handle, cb, path: np.ndarray, push: Push | None, platform: int) -> None:
    """The reference path, the current target, a push arrow (under the viewer's lock)."""
    import mujoco

    from delta_arc.outputs.render import _add_polyline, _add_sphere

    scene = handle.user_scn
    scene.ngeom = 0
    _add_polyline(scene, path, _PATH_RGBA, 2.0)
    t = cb.control_time
    p, _, _ = cb.trajectory.platform(np.array([min(t, cb.duration)]))
    _add_sphere(scene, np.asarray(p)[0], 0.008, _PATH_RGBA)
    if push is not None and push.active(cb.data.time) and scene.ngeom < scene.maxgeom:
        start = cb.data.xpos[platform]
        force = np.asarray(push.force)
        end = start + 0.01 * force  # 1 cm per newton
        mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3),
                            np.zeros(3), np.zeros(9), _PUSH_RGBA)  # fmt: skip
        mujoco.mjv_connector(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_ARROW, 0.006,
                             start, end)  # fmt: skip
        scene.ngeom += 1


def _overlay(handle, cb) -> None:
    """The t and |r| as a label beside the platform (in the user scene, under the lock).

    (The viewer's own ``set_texts`` waits for its render thread while holding the GIL that
    thread may need: it can deadlock a passive viewer, so the text goes into the scene.)
    """
    import mujoco

    scene = handle.user_scn
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    where = cb.plant.end_effector_pos + np.array([0.0, 0.0, 0.06])
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, 1e-4), where,
                        np.eye(3).ravel(), np.zeros(4, np.float32))  # fmt: skip
    geom.label = f"t {cb.data.time:.2f} s  |r| {cb.tracking_error:.2e} rad"
    scene.ngeom += 1


__all__ = ["FRAME_RATE_HZ", "Push", "Session", "check_display", "interact"]
