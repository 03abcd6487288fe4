"""The live viewer: pacing to real time, the sink interface, and a real window under Xvfb."""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from delta_arc.errors import ConfigError, DependencyError
from delta_arc.outputs import viewer
from delta_arc.outputs.recording import log_block, synthetic_log

# --- a fake window and clock: pacing without a display ---------------------------------------


class _FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


class _FakeHandle:
    def __init__(self, model, data, close_after: int | None = None) -> None:
        import mujoco

        self.data = data
        self.cam = mujoco.MjvCamera()
        self.user_scn = mujoco.MjvScene(model, maxgeom=1000)
        self.synced: list[np.ndarray] = []
        self.close_after = close_after
        self.closed = False

    def lock(self):
        return contextlib.nullcontext()

    def sync(self) -> None:
        self.synced.append(self.data.qpos.copy())

    def is_running(self) -> bool:
        return not self.closed and (self.close_after is None or len(self.synced) < self.close_after)

    def close(self) -> None:
        self.closed = True


def _fake_viewer(speed: float = 1.0, close_after: int | None = None):
    clock = _FakeClock()
    handles: list[_FakeHandle] = []

    def launch(model, data):
        handles.append(_FakeHandle(model, data, close_after))
        return handles[-1]

    live = viewer.LiveViewer(speed=speed, launch=launch, clock=clock, sleep=clock.sleep)
    return live, clock, handles


@pytest.mark.parametrize("speed", [1.0, 0.5, 4.0])
def test_blocks_are_shown_at_speed_times_real_time(speed) -> None:
    log = synthetic_log(1.0, 2000.0)
    live, clock, handles = _fake_viewer(speed)
    start = clock.now
    for first in range(0, len(log), 250):  # four blocks, as a streaming runner would send them
        live.append(log_block(log, first, first + 250))
    live.close()
    elapsed = clock.now - start
    assert elapsed == pytest.approx((log["t"][-1] - log["t"][0]) / speed, abs=1e-9)
    frames = len(handles[0].synced)
    expected = viewer.FRAME_RATE_HZ * log["t"][-1] / speed
    assert expected <= frames <= expected + 12  # + the last pose of each block
    assert handles[0].closed


def test_each_frame_shows_the_logged_pose_of_its_tick() -> None:
    log = synthetic_log(0.2, 2000.0)
    live, _, handles = _fake_viewer()
    live.append(log)
    shown = np.array(handles[0].synced)
    rows = [np.flatnonzero((log["qpos"] == q).all(axis=1)) for q in shown]
    assert all(len(r) for r in rows)  # every frame is a logged tick's qpos
    ticks = [r[0] for r in rows]
    assert ticks == sorted(ticks) and ticks[-1] == len(log) - 1
    assert handles[0].user_scn.ngeom > 10  # the desired path and the trail are drawn


def test_closing_the_window_skips_the_rest_at_once() -> None:
    log = synthetic_log(2.0, 1000.0)
    live, clock, handles = _fake_viewer(close_after=5)
    start = clock.now
    live.append(log)
    assert len(handles[0].synced) == 5
    assert clock.now - start < 0.1  # no waiting for frames nobody sees
    assert not live.is_running()


def test_a_log_without_qpos_is_shown_from_its_arm_angles() -> None:
    log = synthetic_log(0.1, 2000.0)
    expected = log["qpos"].copy()
    log.arrays["qpos"][:] = np.nan  # as a run with record_qpos=False leaves it
    live, _, handles = _fake_viewer()
    live.append(log)
    np.testing.assert_allclose(handles[0].synced[-1], expected[-1], atol=1e-9)


def test_invalid_speed_and_append_after_close_are_refused() -> None:
    with pytest.raises(ConfigError, match="speed"):
        viewer.LiveViewer(speed=0.0)
    live, _, _ = _fake_viewer()
    live.close()
    with pytest.raises(ConfigError, match="closed"):
        live.append(synthetic_log(0.01, 1000.0))


def test_open_shows_the_robot_at_rest_before_any_block() -> None:
    from delta_arc.robot import mjcf
    from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry

    live, _, handles = _fake_viewer()
    rest = np.full(3, HOME_DELTA)
    live.open({"variant": "distributed"}, rest)
    assert len(handles) == 1 and len(handles[0].synced) == 1  # a window with a frame, no block
    model = handles[0].data.model
    at_rest = mjcf.qpos_from_configuration(
        model, mjcf.closed_chain_configuration(DeltaGeometry(), rest)
    )
    np.testing.assert_allclose(handles[0].synced[0], at_rest, atol=1e-12)
    log = synthetic_log(0.1, 2000.0)
    live.append(log)  # the blocks then take over in the same window
    assert len(handles) == 1
    np.testing.assert_allclose(handles[0].synced[-1], log["qpos"][-1], atol=1e-12)
    live.close()


def test_a_window_opened_in_the_background_raises_its_error_on_the_first_block() -> None:
    def no_display(model, data):
        raise RuntimeError("GLFW: no display")

    live = viewer.LiveViewer(launch=no_display)
    live.open({"variant": "distributed"}, None, background=True)  # returns at once
    with pytest.raises(DependencyError, match="xvfb-run"):
        live.append(synthetic_log(0.01, 1000.0))


def test_simulate_opens_the_window_at_rest_before_the_runs_first_block(tmp_path, monkeypatch):
    import threading

    import delta_arc as da
    from delta_arc.robot import mjcf

    events: list[tuple[str, object]] = []

    class Recorded(_FakeHandle):
        def sync(self) -> None:
            super().sync()
            events.append(("frame", self.data.qpos.copy()))

    def launch(model, data):
        events.append(("window", threading.current_thread().name))
        return Recorded(model, data)

    from delta_arc.sim import runner

    run = runner.run

    def recorded_run(*args, **kwargs):
        events.append(("run", None))
        return run(*args, **kwargs)

    monkeypatch.setattr(viewer, "_launch_passive", launch)
    monkeypatch.setattr(runner, "run", recorded_run)
    rest = [0.3, 0.35, 0.4]
    scenario = da.load_scenario("paper").with_overrides(
        {"run.duration": 0.05, "initial.delta": rest}
    )
    outputs = da.Outputs(figures=False, rrd=False, viewer=True, viewer_speed=100.0)
    da.simulate_to_directory(scenario, tmp_path / "run", outputs)
    # Opened first, the robot at rest on it, and only then the run built and started.
    assert [kind for kind, _ in events[:3]] == ["window", "frame", "run"]
    frames = [qpos for kind, qpos in events if kind == "frame"]
    model = mujoco_model(mjcf.model_path("distributed"))
    config = mjcf.closed_chain_configuration(scenario.robot(), np.array(rest))
    at_rest = mjcf.qpos_from_configuration(model, config)
    np.testing.assert_allclose(frames[0], at_rest, atol=1e-9)  # the first frame: at rest
    assert len(frames) > 1 and not np.allclose(frames[-1], at_rest)  # then the run moves it


def test_an_idle_window_is_held_between_frames_until_the_first_block(monkeypatch) -> None:
    import threading

    class Lockable(_FakeHandle):
        def __init__(self, model, data) -> None:
            super().__init__(model, data)
            self.mutex = threading.Lock()

        def lock(self):
            return self.mutex

    handles: list[Lockable] = []

    def launch(model, data):
        handles.append(Lockable(model, data))
        return handles[-1]

    monkeypatch.setattr(viewer, "IDLE_FIRST_S", 0.05)
    monkeypatch.setattr(viewer, "IDLE_FRAME_S", 0.2)
    live = viewer.LiveViewer(launch=launch)
    live.open({"variant": "distributed"}, None, idle=True)
    mutex = handles[0].mutex
    assert not mutex.locked()  # the first frames: the window draws freely
    deadline = time.monotonic() + 5.0
    while not mutex.locked() and time.monotonic() < deadline:
        time.sleep(0.005)
    assert mutex.locked()  # then held: the window's loop waits between frames
    frames_before = len(handles[0].synced)
    live.append(synthetic_log(0.05, 1000.0))  # the first block ends the hold
    assert not mutex.locked()
    assert len(handles[0].synced) > frames_before
    assert not [t for t in threading.enumerate() if t.name == "viewer-idle"]
    live.close()


def mujoco_model(path):
    import mujoco

    return mujoco.MjModel.from_xml_path(str(path))


# --- a real window under Xvfb ------------------------------------------------------------------


def _screen_tools():
    """The screen tools of scripts/bench_viewer_start.py: Xvfb with a file screen, its pixels."""
    import importlib.util

    path = Path(__file__).resolve().parents[2] / "scripts" / "bench_viewer_start.py"
    spec = importlib.util.spec_from_file_location("bench_viewer_start", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_SCREEN = _screen_tools()
_read_xwd, _robot_orange = _SCREEN.read_screen, _SCREEN.robot_mask


@pytest.fixture(scope="module")
def xvfb(tmp_path_factory):
    """An Xvfb server whose screen is readable as a file: (DISPLAY, framebuffer path)."""
    if shutil.which("xvfb-run") is None or shutil.which("Xvfb") is None:
        if os.environ.get("CI"):  # .ci/run installs it: its absence there is a failure
            pytest.fail("Xvfb is missing: .ci/run should have installed it")
        pytest.skip("needs Xvfb (apt-get install xvfb)")
    server, display, screen = _SCREEN.start_xvfb(tmp_path_factory.mktemp("xvfb"))
    yield display, screen
    server.terminate()
    server.wait(timeout=10)


def _watch_screen(command: list[str], display: str, screen: Path, timeout_s: float = 120.0):
    """Runs ``command`` on the display; returns (process result, most orange screen seen)."""
    env = dict(os.environ, DISPLAY=display)
    proc = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    best, best_count = None, -1
    deadline = time.monotonic() + timeout_s
    while proc.poll() is None and time.monotonic() < deadline:
        img = _read_xwd(screen)
        count = int(_robot_orange(img).sum())
        if count > best_count:
            best, best_count = img.copy(), count
        time.sleep(0.2)
    if proc.poll() is None:
        proc.kill()
    out, err = proc.communicate()
    return proc.returncode, err.decode(errors="replace"), best


def _assert_robot_on_screen(img: np.ndarray) -> None:
    assert img is not None
    orange = _robot_orange(img)
    assert orange.sum() > 2000  # the upper arms
    ys, xs = np.nonzero(orange)
    assert xs.max() - xs.min() > 100  # more than one arm, across the picture
    assert img.std(axis=(0, 1)).mean() > 20.0


def test_view_replays_a_run_in_a_real_window_that_shows_the_robot(xvfb, tmp_path) -> None:
    display, screen = xvfb
    run_dir = tmp_path / "run"
    synthetic_log(0.5, 2000.0).save(run_dir / "log.npz")
    # At a tenth of real time the window shows the replay for 5 s: under a loaded machine's
    # software rendering (the suite's other worker compiling) a quarter, 2 s, left the polled
    # screen a single frame of the robot, half drawn.
    command = [sys.executable, "-m", "delta_arc", "view", str(run_dir), "--viewer-speed", "0.1"]
    shot = tmp_path / "last.png"
    command += ["--exit-at-end", "--screenshot", str(shot)]
    code, err, img = _watch_screen(command, display, screen)
    assert code == 0, err[-2000:]
    assert "showed" in err
    _assert_robot_on_screen(img)
    _assert_robot_on_screen(_png(shot))  # the saved frame shows the robot too


def _png(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def test_simulate_viewer_shows_the_run_in_a_real_window(xvfb, tmp_path) -> None:
    display, screen = xvfb
    command = [
        sys.executable,
        "-m",
        "delta_arc",
        "simulate",
        "--out",
        str(tmp_path / "sim"),
        "--duration",
        "0.3",
        "--no-video",
        "--no-rrd",
        "--no-figures",
        "--quiet",
        "--viewer",
        "--viewer-speed",
        "0.1",  # 3 s in the window, as for `view` above
        "--screenshot",
        str(tmp_path / "last.png"),
    ]
    code, err, img = _watch_screen(command, display, screen, timeout_s=180.0)
    assert code == 0, err[-2000:]
    _assert_robot_on_screen(_png(tmp_path / "last.png"))
    _assert_robot_on_screen(img)
    assert (tmp_path / "sim" / "summary.json").is_file()
