"""delta-arc interact: the controller in the callback under MuJoCo's viewer, pushed, recovering."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import pytest

import delta_arc as da
from delta_arc.outputs import interactive

# The real-window helpers (an Xvfb with a readable screen, the robot's orange) of the viewer's
# tests, shared rather than copied.
_spec = importlib.util.spec_from_file_location(
    "_viewer_tests", Path(__file__).with_name("test_viewer.py")
)
_viewer_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_viewer_tests)
xvfb = _viewer_tests.xvfb

# The nominal plant (uncertainty bounds 0): ARC tracks to a small error, so a push stands out.
NOMINAL = {"uncertainty.dm": 0.0, "uncertainty.dfn": 0.0, "uncertainty.dfe": 0.0}
PUSH = interactive.Push((60.0, 0.0, 0.0), start=1.5, duration=0.2)


class _Handle:
    """A viewer without a window: records syncs, keeps the user scene."""

    def __init__(self, model, data) -> None:
        self.cam = mujoco.MjvCamera()
        self.user_scn = mujoco.MjvScene(model, maxgeom=1000)
        self.syncs = 0
        self.closed = False

    def lock(self):
        return contextlib.nullcontext()

    def sync(self) -> None:
        self.syncs += 1

    def is_running(self) -> bool:
        return not self.closed

    def close(self) -> None:
        self.closed = True


class _Clock:
    """Wall time that runs at 1/60 s per call: the session is paced without waiting."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0 / 60.0
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


def test_a_push_through_xfrc_applied_is_corrected_by_the_controller():
    scenario = da.load_scenario("paper").with_overrides({**NOMINAL, "run.duration": 3.0})
    handles: list[_Handle] = []

    def launch(model, data):
        handles.append(_Handle(model, data))
        return handles[-1]

    clock = _Clock()
    session = interactive.interact(
        scenario, exit_after=3.0, push=PUSH, launch=launch, clock=clock, sleep=clock.sleep
    )
    assert session.divergence is None
    assert session.ticks == 12000  # 3 s at 4 kHz
    assert session.t[-1] == pytest.approx(3.0, abs=1e-9)
    before = session.peak_error(1.0, 1.5)
    during = session.peak_error(1.5, 2.0)
    after = session.peak_error(2.6, 3.01)
    assert during > 5 * before  # the push moved the arms off the path
    assert after < during / 5  # and the controller brought them back
    scene = handles[0].user_scn
    labels = [scene.geoms[k].label for k in range(scene.ngeom)]
    assert any(label.startswith("t 3.00 s  |r|") for label in labels)
    assert scene.ngeom > 200  # the reference path's segments
    assert handles[0].closed and handles[0].syncs == session.frames
    assert mujoco.get_mjcb_control() is None  # the callback is uninstalled


def test_interact_in_a_real_window_shows_the_robot_and_recovers_from_a_push(xvfb):
    display, screen = xvfb
    command = [
        sys.executable, "-m", "delta_arc", "interact", "--exit-after", "3",
        "--push", "60", "0", "0", "--push-at", "1.5", "--push-for", "0.2",
        *[x for key, value in NOMINAL.items() for x in ("--set", f"{key}={value}")],
    ]  # fmt: skip
    proc = subprocess.Popen(
        command, env=dict(os.environ, DISPLAY=display), stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    best, best_count, deadline = None, -1, time.monotonic() + 400.0
    while proc.poll() is None and time.monotonic() < deadline:  # the most robot seen on screen
        img = _viewer_tests._read_xwd(screen)
        count = int(_viewer_tests._robot_orange(img).sum())
        if count > best_count:
            best, best_count = img.copy(), count
        time.sleep(0.2)
    if proc.poll() is None:
        proc.kill()
    out, err = proc.communicate()
    assert proc.returncode == 0, err[-2000:]
    _viewer_tests._assert_robot_on_screen(best)
    found = re.search(r"\|r\| (\S+) rad at the end, peak (\S+) rad", out)
    assert found is not None, out
    end, peak = float(found[1]), float(found[2])
    assert end < peak / 5  # the push showed and the controller recovered


def test_without_a_display_interact_is_one_line_naming_xvfb_run():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    done = subprocess.run(
        [sys.executable, "-m", "delta_arc", "interact", "--exit-after", "1"],
        env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "xvfb-run" in lines[0], done.stderr


def test_bad_input_is_refused_before_any_window():
    with pytest.raises(da.ConfigError, match="push force"):
        interactive.Push((1.0, float("nan"), 0.0))
    with pytest.raises(da.ConfigError, match="speed"):
        interactive.interact(da.load_scenario("paper"), speed=0.0, launch=_Handle)
    with pytest.raises(da.ConfigError, match="run.plant"):  # the callback needs MuJoCo
        ode = da.load_scenario("paper").with_overrides({"run.plant": "ode"})
        interactive.interact(ode, launch=_Handle)
    assert [PUSH.active(t) for t in (1.49, 1.5, 1.69, 1.7)] == [False, True, True, False]
