"""Videos: frame times, frame count and duration, non-blank moving frames, errors, `render`."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from delta_arc.cli import main
from delta_arc.errors import ConfigError, DependencyError, UnknownNameError
from delta_arc.outputs import render
from delta_arc.outputs.recording import synthetic_log

SMALL = render.VideoSettings(fps=30.0, width=160, height=120)


def _frames(path: Path) -> np.ndarray:
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    width, height = meta["size"]
    return np.stack([np.frombuffer(f, np.uint8).reshape(height, width, 3) for f in reader])


@pytest.fixture(scope="module")
def moving_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log = synthetic_log(1.0, 2000.0)
    return render.render_video(log, tmp_path_factory.mktemp("video") / "video.mp4", SMALL)


# --- frame times ---------------------------------------------------------------------------------


def test_each_frame_shows_the_last_tick_at_or_before_its_time() -> None:
    t = np.arange(100) * 0.01  # 1 s at 100 Hz
    ticks = render.frame_ticks(t, render.VideoSettings(fps=30.0), tick_dt=0.01)
    frame_times = np.arange(len(ticks)) / 30.0
    assert np.all(t[ticks] <= frame_times + 1e-12)
    assert np.all(frame_times - t[ticks] < 0.01)
    assert ticks[0] == 0


@pytest.mark.parametrize(
    ("fps", "speed", "frames"),
    [(30.0, 1.0, 30), (24.0, 1.0, 24), (30.0, 2.0, 15), (10.0, 0.5, 20)],
)
def test_frame_count_is_duration_times_fps_over_speed(fps, speed, frames) -> None:
    t = np.arange(2000) / 2000.0  # a 1 s run at 2 kHz
    settings = render.VideoSettings(fps=fps, speed=speed)
    assert len(render.frame_ticks(t, settings, tick_dt=1 / 2000.0)) == frames


def test_a_one_tick_log_gives_one_frame() -> None:
    assert render.frame_ticks(np.zeros(1), SMALL).tolist() == [0]


# --- the video -----------------------------------------------------------------------------------


def test_video_is_h264_yuv420p_with_the_expected_frames_and_duration(moving_video) -> None:
    info = render.probe_video(moving_video)
    assert (info.frames, info.width, info.height) == (30, 160, 120)
    assert info.duration_s == pytest.approx(1.0, abs=1e-6)
    assert info.fps == pytest.approx(30.0)
    assert (info.codec, info.pix_fmt) == ("h264", "yuv420p")


def test_frames_are_not_blank_and_change_while_the_robot_moves(moving_video) -> None:
    frames = _frames(moving_video).astype(float)
    assert frames.shape == (30, 120, 160, 3)
    assert frames.std(axis=(1, 2, 3)).min() > 15.0
    change = np.abs(np.diff(frames, axis=0)).mean(axis=(1, 2, 3))
    assert change.min() > 0.2


def test_frames_stay_the_same_while_the_robot_stands_still(tmp_path) -> None:
    still = synthetic_log(0.5, 2000.0, amplitude_rad=0.0)
    no_text = dataclasses.replace(SMALL, overlay=False)  # the overlay's clock moves on
    path = render.render_video(still, tmp_path / "still.mp4", no_text)
    frames = _frames(path).astype(float)
    assert len(frames) == 15
    assert np.abs(np.diff(frames, axis=0)).mean(axis=(1, 2, 3)).max() < 0.05


def test_overlay_writes_time_error_and_rho_hat_in_the_top_left_corner_only(tmp_path) -> None:
    log = synthetic_log(0.2, 2000.0)
    settings = dataclasses.replace(SMALL, width=320, height=240)
    with_text = _frames(render.render_video(log, tmp_path / "a.mp4", settings)).astype(float)
    plain = dataclasses.replace(settings, overlay=False)
    without = _frames(render.render_video(log, tmp_path / "b.mp4", plain)).astype(float)
    diff = np.abs(with_text - without).mean(axis=(0, 3))  # (H, W)
    assert diff[:24, :80].mean() > 20.0  # the darkened box with white text
    # Elsewhere only the encoder's rounding differs.
    assert diff[120:, 160:].mean() < diff[:24, :80].mean() / 10
    box = with_text[:, 4:60, 4:150]
    assert (box > 200).mean() > 0.02  # white glyphs on the dark box
    # The clock moves on while the robot moves: the text differs between first and last frame.
    assert np.abs(with_text[0, :60, :150] - with_text[-1, :60, :150]).mean() > 1.0


def test_every_camera_the_help_lists_renders(tmp_path) -> None:
    names = render.scene_cameras()
    assert {"overview", "side", "bottom"} <= set(names) and "top" not in names
    log = synthetic_log(0.01, 100.0)  # one frame
    for name in names:
        settings = dataclasses.replace(SMALL, camera=name)
        frames = _frames(render.render_video(log, tmp_path / f"{name}.mp4", settings))
        assert frames.astype(float).std() > 15.0, name


def test_rendering_in_a_subprocess_gives_the_same_video(moving_video, tmp_path) -> None:
    log = synthetic_log(1.0, 2000.0)
    path = render.render_video(log, tmp_path / "sub.mp4", SMALL, in_process=False)
    here, there = _frames(moving_video).astype(float), _frames(path).astype(float)
    assert here.shape == there.shape
    assert np.abs(here - there).mean() < 1.0  # same scene; only encoder noise may differ


def test_writing_replaces_the_file_without_leaving_a_temporary(moving_video) -> None:
    leftovers = [p.name for p in moving_video.parent.iterdir() if "tmp" in p.name]
    assert leftovers == []


# --- errors --------------------------------------------------------------------------------------


def test_a_size_beyond_the_framebuffer_names_the_offwidth_fix(tmp_path) -> None:
    log = synthetic_log(0.05, 2000.0)
    with pytest.raises(ConfigError, match="offwidth") as raised:
        render.render_video(
            log, tmp_path / "big.mp4", render.VideoSettings(width=3840, height=2160)
        )
    assert "1920x1080" in str(raised.value)
    assert "<visual><global" in str(raised.value)
    assert not (tmp_path / "big.mp4").exists()


def test_an_unknown_camera_lists_the_scene_cameras(tmp_path) -> None:
    log = synthetic_log(0.05, 2000.0)
    with pytest.raises(UnknownNameError, match="overview") as raised:
        render.render_video(log, tmp_path / "v.mp4", render.VideoSettings(camera="nadir"))
    assert set(raised.value.valid) == {"overview", "side", "bottom", "free"}


def test_a_log_without_qpos_is_refused_with_the_fix(tmp_path) -> None:
    log = synthetic_log(0.05, 2000.0)
    log.arrays["qpos"][:] = np.nan
    with pytest.raises(ConfigError, match="record_qpos=True"):
        render.render_video(log, tmp_path / "v.mp4", SMALL)


def test_frames_after_a_non_finite_qpos_show_the_last_finite_pose(tmp_path) -> None:
    log = synthetic_log(0.2, 2000.0)
    log.arrays["qpos"][200:] = np.nan  # diverged after 0.1 s
    frames = _frames(render.render_video(log, tmp_path / "v.mp4", SMALL)).astype(float)
    assert len(frames) == 6
    assert frames.std(axis=(1, 2, 3)).min() > 15.0
    moving = np.abs(np.diff(frames[:4], axis=0)).mean(axis=(1, 2, 3))
    frozen = np.abs(np.diff(frames[3:], axis=0)).mean(axis=(1, 2, 3))  # all show tick 199
    assert moving.min() > 0.2
    assert frozen.max() < moving.min() / 3  # what is left is the encoder refining the image


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("width", {"width": 161}),
        ("height", {"height": 0}),
        ("fps", {"fps": 0.0}),
        ("speed", {"speed": -1.0}),
        ("quality", {"quality": "ultra"}),
    ],
)
def test_invalid_video_settings_name_the_field(field, kwargs) -> None:
    with pytest.raises(ConfigError) as raised:
        render.VideoSettings(**kwargs)
    assert raised.value.field == field


def test_no_working_backend_raises_dependency_error_naming_what_to_install(
    tmp_path, monkeypatch
) -> None:
    monkeypatch.setattr(render, "FALLBACK_BACKENDS", ("bogus",))
    with pytest.raises(DependencyError, match="libosmesa6") as raised:
        render.render_video(
            synthetic_log(0.05, 2000.0), tmp_path / "v.mp4", SMALL, in_process=False
        )
    assert "MUJOCO_GL=bogus" in str(raised.value)


def test_mujoco_gl_must_be_set_before_mujoco_is_imported() -> None:
    # The finding documented in delta_arc/render.py, checked in a clean interpreter.
    script = textwrap.dedent(
        """
        import os
        import mujoco
        os.environ["MUJOCO_GL"] = "egl"
        from delta_arc.robot import mjcf
        from delta_arc.outputs import render
        from delta_arc.errors import DependencyError
        from delta_arc.outputs.recording import synthetic_log
        try:
            render.render_video(
                synthetic_log(0.02, 2000.0), "unused.mp4",
                render.VideoSettings(width=64, height=48), in_process=True,
            )
        except DependencyError as exc:
            print("refused:", exc)
        else:
            print("rendered")
        """
    )
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True
    )
    assert "refused:" in done.stdout, done.stdout + done.stderr
    assert "libosmesa6" in done.stdout


# --- `delta-arc render` --------------------------------------------------------------------------


def test_cli_render_rerenders_a_saved_run_into_its_directory(tmp_path, capsys) -> None:
    run_dir = tmp_path / "run"
    synthetic_log(0.5, 2000.0).save(run_dir / "log.npz")
    code = main(
        [
            "render",
            str(run_dir),
            "--video-width",
            "160",
            "--video-height",
            "120",
            "--video-fps",
            "20",
            "--video-speed",
            "0.5",
        ]
    )
    assert code == 0
    info = render.probe_video(run_dir / "video.mp4")
    assert (info.frames, info.width, info.height) == (20, 160, 120)
    assert str(run_dir / "video.mp4") in capsys.readouterr().err


def test_cli_render_uses_the_variant_from_the_log_meta(tmp_path, monkeypatch) -> None:
    synthetic_log(0.1, 2000.0, variant="lumped").save(tmp_path / "log.npz")
    asked = []
    model_path = render.mjcf.model_path
    monkeypatch.setattr(
        render.mjcf, "model_path", lambda v, **kw: asked.append(v) or model_path(v, **kw)
    )
    out = tmp_path / "lumped.mp4"
    argv = [
        "render",
        str(tmp_path / "log.npz"),
        "--video-width",
        "64",
        "--video-height",
        "48",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert render.probe_video(out).frames == 3
    assert asked == ["lumped"]


def test_cli_render_without_a_log_fails_cleanly_with_exit_2(tmp_path, capsys) -> None:
    code = main(["render", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1
    assert "log.npz" in err[0]


def test_cli_render_too_large_fails_cleanly_with_the_offwidth_hint(tmp_path, capsys) -> None:
    synthetic_log(0.05, 2000.0).save(tmp_path / "log.npz")
    code = main(["render", str(tmp_path), "--video-width", "2560", "--video-height", "1440"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1
    assert "offwidth" in err[0]
