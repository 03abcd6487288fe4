"""Another robot's run is shown as that robot: its scene, its model, its log's size.

The render, the recording, the live viewer and the run directory's size estimate all load the
run's model through the one loader (`delta_arc.robot.mjcf.run_model`), so a five-bar's or a
Stewart platform's run is drawn with its own MJCF (and the scene beside it), never the Delta's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import delta_arc as da
from delta_arc.outputs import render, run_dir, viewer
from delta_arc.robot import loading, mjcf
from delta_arc.sim.runlog import RunLog, bytes_per_tick


@pytest.fixture(scope="module")
def five_bar_run(tmp_path_factory):
    """A 0.1 s five-bar run with its recording and a small video: (scenario, result, files)."""
    scenario = da.load_scenario("five_bar").with_overrides({"run.duration": 0.1})
    outputs = da.Outputs(
        figures=False, rrd=True, video=True, video_settings={"width": 160, "height": 120}
    )
    out = tmp_path_factory.mktemp("five_bar") / "run"
    result, written = da.simulate_to_directory(scenario, out, outputs)
    return scenario, result, written


def _orange(img: np.ndarray) -> int:
    """Pixels of the arms' orange (rgba 0.85 0.45 0.1: the five-bar's and the Delta's)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return int(((r > 120) & (r > g + 40) & (g > b + 25) & (b < 110)).sum())


def test_a_five_bar_run_renders_records_and_replays_its_own_model(five_bar_run) -> None:
    _, result, written = five_bar_run
    assert "output_errors" not in result.summary  # the recording and the video were written
    assert written["video"].stat().st_size > 1000 and written["rrd"].stat().st_size > 1000
    log = RunLog.load(written["log"])
    model, path = mjcf.run_model(log.meta)
    assert path == mjcf.models_dir() / "five_bar_scene.xml"  # its scene: floor, light, camera
    robot = da.Robot.from_mjcf(mjcf.models_dir() / "five_bar.xml")
    assert model.nq == robot.model.nq == log.arrays["qpos"].shape[1] == 4
    # Its loops as the plant had them: the scenario's "tuned" settings, not the file's.
    loops = loading.connect_ids(model)
    np.testing.assert_allclose(model.eq_solref[loops], [loading.DEFAULT_SOLREF] * len(loops))


def test_a_five_bar_frame_shows_the_five_bar_from_its_scene_camera(five_bar_run, tmp_path):
    from PIL import Image

    _, _, written = five_bar_run
    log = RunLog.load(written["log"])
    shot = render.save_frame(log, tmp_path / "f.png", render.VideoSettings(width=320, height=240))
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert _orange(img) > 300  # its two orange arms, seen through its "front" camera
    with pytest.raises(da.UnknownNameError, match="front"):  # a name it lacks is refused
        render.save_frame(log, tmp_path / "g.png", render.VideoSettings(camera="side"))


def test_the_default_camera_is_a_scene_camera_of_each_robot() -> None:
    for name, first in (("five_bar", "front"), ("paper", "overview")):
        scenario = da.load_scenario(name)
        meta = {"scenario": scenario.to_dict(), "variant": "distributed"}
        if scenario.robot_settings.mjcf:
            meta["model_path"] = scenario.robot_settings.mjcf
        model, _ = mjcf.run_model(meta)
        assert render.scene_camera(model, render.DEFAULT_CAMERA) == first
        assert render.scene_camera(model, render.FREE_CAMERA) == render.FREE_CAMERA


def test_a_stewart_run_is_shown_in_the_stewart_scene() -> None:
    scenario = da.load_scenario("stewart")
    meta = {"scenario": scenario.to_dict(), "model_path": scenario.robot_settings.mjcf}
    model, path = mjcf.run_model(meta)
    assert path.name == "stewart_scene.xml"
    assert model.nq == scenario.robot_settings.build().model.nq


def test_the_log_size_estimate_is_the_run_robots_row(five_bar_run) -> None:
    scenario, _, written = five_bar_run
    log = RunLog.load(written["log"])
    logged = sum(a.itemsize * math.prod(a.shape[1:]) for a in log.arrays.values())
    assert run_dir._row_bytes(scenario) == logged == bytes_per_tick(4, 2)
    paper = da.load_scenario("paper")
    assert run_dir._row_bytes(paper) == bytes_per_tick(mjcf.run_model({})[0].nq, 3)


class _Window:
    """A stand-in for MuJoCo's window: what it was asked to show."""

    def __init__(self, model, data) -> None:
        import contextlib

        import mujoco

        self.model, self.data, self.synced = model, data, []
        self.cam = mujoco.MjvCamera()
        self.user_scn = mujoco.MjvScene(model, maxgeom=1000)
        self.lock = contextlib.nullcontext

    def sync(self) -> None:
        self.synced.append(self.data.qpos.copy())

    def is_running(self) -> bool:
        return True

    def close(self) -> None:
        pass


def test_the_live_viewer_shows_a_five_bar_log_in_its_scene(five_bar_run) -> None:
    import mujoco

    _, _, written = five_bar_run
    log = RunLog.load(written["log"])
    windows: list[_Window] = []
    live = viewer.LiveViewer(
        log.meta, speed=100.0, launch=lambda m, d: windows.append(_Window(m, d)) or windows[-1]
    )
    live.append(log)
    live.close()
    model = windows[0].model
    assert model.nq == 4
    front = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front")
    assert windows[0].cam.fixedcamid == front >= 0
    np.testing.assert_allclose(windows[0].synced[-1], log["qpos"][-1])


def test_simulate_viewer_opens_a_five_bar_at_its_keyframe(monkeypatch, tmp_path) -> None:
    windows: list[_Window] = []
    monkeypatch.setattr(
        viewer, "_launch_passive", lambda m, d: windows.append(_Window(m, d)) or windows[-1]
    )
    scenario = da.load_scenario("five_bar").with_overrides({"run.duration": 0.02})
    outputs = da.Outputs(figures=False, rrd=False, viewer=True, viewer_speed=100.0)
    da.simulate_to_directory(scenario, tmp_path / "run", outputs)
    robot = scenario.robot_settings.build()
    assert windows[0].model.nq == robot.model.nq
    np.testing.assert_allclose(windows[0].synced[0], robot.home_qpos, atol=1e-12)
