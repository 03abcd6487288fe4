"""Rerun recordings: entities and rows read back, poses, partial logs, crash safety, `inspect`."""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader

from delta_arc.cli import main
from delta_arc.errors import ConfigError, RecordingError
from delta_arc.outputs import recording
from delta_arc.robot import mjcf
from delta_arc.robot.geometry import DeltaGeometry
from delta_arc.sim.runlog import RunLog

RATE_HZ = 2000.0


@pytest.fixture(scope="module")
def log() -> RunLog:
    return recording.synthetic_log(0.25, RATE_HZ)  # 500 ticks


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory, log: RunLog) -> Path:
    return recording.write_recording(log, tmp_path_factory.mktemp("rec") / "run.rrd")


@pytest.fixture(scope="module")
def info(rrd: Path) -> recording.RecordingInfo:
    return recording.read_recording(rrd)


def _rerun_cli() -> str:
    beside = Path(sys.executable).parent / "rerun"
    found = str(beside) if beside.is_file() else shutil.which("rerun")
    # rerun-sdk installs the CLI beside the interpreter: its absence is a broken install.
    assert found is not None, "the rerun CLI (part of rerun-sdk) is missing"
    return found


def _columns(path: Path, entity: str, component: str) -> np.ndarray:
    """All temporal rows of one component of one entity, in time order."""
    rows, times = [], []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        rows += batch.column(component).to_pylist()
        times += batch.column(recording.TIMELINE).cast("int64").to_pylist()
    order = np.argsort(times, kind="stable")
    return np.array([rows[k][0] if len(rows[k]) == 1 else rows[k] for k in order], dtype=float)


# --- the synthetic log ---------------------------------------------------------------------------


def test_synthetic_log_closes_every_loop_of_the_mujoco_model(log) -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path()))
    data = mujoco.MjData(model)
    ends = [mjcf.rod_end_site(i, s) for i in mjcf.ARMS for s in mjcf.SIDES]
    anchors = [mjcf.anchor_site(i, s) for i in mjcf.ARMS for s in mjcf.SIDES]
    site = mujoco.mjtObj.mjOBJ_SITE
    end_ids = [mujoco.mj_name2id(model, site, n) for n in ends]
    anchor_ids = [mujoco.mj_name2id(model, site, n) for n in anchors]
    for tick in (0, 137, len(log) - 1):
        data.qpos[:] = log["qpos"][tick]
        mujoco.mj_kinematics(model, data)
        gap = data.site_xpos[end_ids] - data.site_xpos[anchor_ids]
        assert np.abs(gap).max() < 1e-9
        assert np.allclose(data.site_xpos[anchor_ids].mean(axis=0), log["platform_pos"][tick])


def test_synthetic_log_qpos_matches_qpos_from_configuration(log) -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path()))
    tick = 321
    config = mjcf.closed_chain_configuration(DeltaGeometry(), log["delta"][tick])
    assert np.allclose(log["qpos"][tick], mjcf.qpos_from_configuration(model, config))


# --- what a recording holds ----------------------------------------------------------------------


def test_every_time_series_has_one_row_per_tick_on_sim_time(log, info) -> None:
    for series in recording.TIME_SERIES:
        assert info.entity(series.entity).rows == len(log), series.entity
    assert info.time_range == pytest.approx((log["t"][0], log["t"][-1]), abs=1e-9)


def test_recording_holds_robot_bodies_with_shapes_paths_target_and_run_text(info) -> None:
    paths = {e.path for e in info.entities}
    for body in ("base", "upper_arm_1", "cross_2a", "rod_3b", "platform"):
        assert f"/robot/{body}" in paths
        assert any(p.startswith(f"/robot/{body}/") for p in paths), body
    assert "/robot/upper_arm_1/capsules" in paths
    assert "/robot/platform/cylinders" in paths
    assert "/robot/base/boxes" in paths
    assert not any("carriage" in p for p in paths)  # no geoms, nothing to draw
    desired = info.entity(recording.DESIRED_PATH)
    assert (desired.rows, desired.static_rows) == (0, 1)
    assert "LineStrips3D:strips" in desired.components
    actual = info.entity(recording.ACTUAL_PATH)  # a trail on the time line, style static
    assert actual.rows > 1 and actual.static_rows == 1
    assert "LineStrips3D:strips" in actual.components
    assert "TextDocument:text" in info.entity(recording.SUMMARY).components
    assert info.blueprint


def test_moving_bodies_get_a_pose_per_frame_and_the_base_a_static_one(log, info) -> None:
    frames = len(recording.pose_ticks(log["t"], recording.DEFAULT_POSE_RATE_HZ))
    # 0.25 s at 60 Hz: 15 frames, and the last tick so the final pose is shown
    assert frames == 15
    assert info.entity("robot/platform").rows == frames + 1
    assert info.entity(recording.TARGET).rows == frames + 1
    base = info.entity("robot/base")
    assert (base.rows, base.static_rows) == (0, 1)


def test_pose_rate_sets_the_number_of_pose_frames(log, tmp_path) -> None:
    path = recording.write_recording(log, tmp_path / "slow.rrd", pose_rate_hz=20.0)
    assert recording.read_recording(path).entity("robot/platform").rows == 5 + 1


def test_body_poses_match_mujoco_with_quaternions_in_xyzw_order(log, rrd) -> None:
    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path()))
    data = mujoco.MjData(model)
    ticks = np.append(recording.pose_ticks(log["t"], recording.DEFAULT_POSE_RATE_HZ), len(log) - 1)
    for body in ("upper_arm_2", "rod_1a", "platform"):
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
        translation = _columns(rrd, f"/robot/{body}", "Transform3D:translation")
        quaternion = _columns(rrd, f"/robot/{body}", "Transform3D:quaternion")
        assert translation.shape == (len(ticks), 3)
        for row, tick in ((0, ticks[0]), (7, ticks[7]), (-1, ticks[-1])):
            data.qpos[:] = log["qpos"][tick]
            mujoco.mj_kinematics(model, data)
            w, x, y, z = data.xquat[bid]
            assert np.allclose(translation[row], data.xpos[bid], atol=1e-6)
            # either sign is the same rotation
            q = quaternion[row] * np.sign(quaternion[row] @ [x, y, z, w])
            assert np.allclose(q, [x, y, z, w], atol=1e-6), body


def test_logged_scalars_equal_the_log(log, rrd) -> None:
    tau = _columns(rrd, "/plots/torque/tau", "Scalars:scalars")
    angles = _columns(rrd, "/plots/joint_angle/arm_2", "Scalars:scalars")
    rho = _columns(rrd, "/plots/adaptive/rho_hat", "Scalars:scalars")
    assert np.allclose(tau, log["tau"])
    assert np.allclose(angles, np.stack([log["delta"][:, 1], log["delta_d"][:, 1]], axis=1))
    assert np.allclose(rho, log["rho_hat"])


def test_parameters_and_summary_read_back_with_their_types(log, info) -> None:
    assert info.summary == log.meta["summary"]
    assert info.parameters["variant"] == "distributed"
    assert info.parameters["control_rate_hz"] == RATE_HZ
    assert "summary" not in info.parameters


def test_rerun_rrd_verify_accepts_the_file(rrd) -> None:
    done = subprocess.run(
        [_rerun_cli(), "rrd", "verify", str(rrd)], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0, done.stderr


# --- partial and incremental recordings ----------------------------------------------------------


@pytest.mark.parametrize("rows", [1, 3])
def test_a_log_that_stopped_after_a_few_ticks_gives_a_readable_recording(
    log, tmp_path, rows
) -> None:
    partial = RunLog(arrays=log.arrays, size=rows, meta=log.meta)
    path = recording.write_recording(partial, tmp_path / "partial.rrd")
    info = recording.read_recording(path)
    assert info.entity("plots/error/r").rows == rows
    assert info.entity("robot/platform").rows >= 1
    assert info.time_range == pytest.approx((0.0, (rows - 1) / RATE_HZ))


def test_a_log_without_qpos_still_records_every_time_series(log, tmp_path) -> None:
    arrays = dict(log.arrays, qpos=np.full_like(log.arrays["qpos"], np.nan))
    no_qpos = RunLog(arrays=arrays, size=len(log), meta=log.meta)
    info = recording.read_recording(recording.write_recording(no_qpos, tmp_path / "nq.rrd"))
    assert info.entity("plots/error/r_dot").rows == len(log)
    assert info.entity("robot/platform/cylinders").static_rows == 1
    assert "/robot/platform" not in {e.path for e in info.entities if e.rows}


def test_a_log_for_another_model_is_refused_and_leaves_no_file(log, tmp_path) -> None:
    arrays = dict(log.arrays, qpos=np.zeros((len(log), log.arrays["qpos"].shape[1] + 1)))
    other = RunLog(arrays=arrays, size=len(log), meta=log.meta)
    with pytest.raises(ConfigError, match="qpos width"):
        recording.write_recording(other, tmp_path / "other.rrd")
    assert list(tmp_path.iterdir()) == []


def test_an_empty_log_is_refused(log, tmp_path) -> None:
    empty = RunLog(arrays=log.arrays, size=0, meta=log.meta)
    with pytest.raises(ConfigError, match="at least one tick"):
        recording.write_recording(empty, tmp_path / "empty.rrd")
    assert not (tmp_path / "empty.rrd").exists()


def test_recorder_sends_only_new_rows_and_finishes_the_file_when_the_run_raises(
    log, tmp_path
) -> None:
    path = tmp_path / "live.rrd"
    growing = RunLog(arrays=log.arrays, size=0, meta=log.meta)
    with pytest.raises(RuntimeError, match="diverged"):
        with recording.RunRecorder(path) as recorder:
            for size in (100, 100, 250):
                growing.size = size
                recorder.append(growing)
            assert recorder.rows_sent == 250
            assert not path.exists()  # still being written to path.rrd.tmp
            raise RuntimeError("diverged")
    info = recording.read_recording(path)
    assert info.has_footer
    assert info.entity("plots/torque/tau").rows == 250
    assert not path.with_name(path.name + ".tmp").exists()


def test_after_a_hard_crash_the_tmp_file_holds_every_appended_row(tmp_path) -> None:
    path = tmp_path / "crash.rrd"
    script = textwrap.dedent(
        f"""
        import os
        from delta_arc.outputs import recording
        log = recording.synthetic_log(0.1, {RATE_HZ})
        log.size = 120
        recorder = recording.RunRecorder({str(path)!r})
        recorder.append(log)
        os._exit(7)  # no close, no footer
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 7, done.stderr
    assert not path.exists()
    info = recording.read_recording(path.with_name(path.name + ".tmp"))
    assert not info.has_footer
    assert info.entity("plots/torque/tau").rows == 120


def test_recorder_needs_a_file_or_a_viewer() -> None:
    with pytest.raises(ConfigError, match="spawn"):
        recording.RunRecorder(None)


def test_a_running_viewer_gets_the_recording_and_the_file_is_written_too(log, tmp_path) -> None:
    import rerun as rr

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = rr.RecordingStream("delta_arc_test_server")
    url = server.serve_grpc(grpc_port=port)
    path = recording.write_recording(log, tmp_path / "both.rrd", connect=f"127.0.0.1:{port}")
    assert url == f"rerun+http://127.0.0.1:{port}/proxy"
    assert recording.read_recording(path).entity("plots/torque/tau").rows == len(log)
    server.disconnect()


def test_with_a_viewer_a_small_batch_waits_at_most_the_viewer_wait(log, tmp_path, monkeypatch):
    import rerun as rr

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = rr.RecordingStream("delta_arc_test_server")
    server.serve_grpc(grpc_port=port)
    clock = [0.0]
    monkeypatch.setattr(recording.time, "monotonic", lambda: clock[0])
    writer = recording.RecordingWriter(connect=f"127.0.0.1:{port}", batch_rows=10_000)
    sent = []
    for k, start in enumerate(range(0, 200, 50)):
        clock[0] = 0.2 * k  # 0.2 s of wall time between blocks
        writer.append(recording.log_block(log, start, start + 50))
        sent.append(writer.rows_sent)
    writer.close()
    server.disconnect()
    # The first block waits; at 0.6 s (>= VIEWER_MAX_WAIT_S = 0.5 s after it) all four go.
    assert recording.VIEWER_MAX_WAIT_S == 0.5
    assert sent == [0, 0, 0, 200]


@pytest.mark.parametrize(
    ("address", "url"),
    [
        ("127.0.0.1:9876", "rerun+http://127.0.0.1:9876/proxy"),
        ("viewer.local:9000", "rerun+http://viewer.local:9000/proxy"),
        ("rerun+http://10.0.0.2:9876/proxy", "rerun+http://10.0.0.2:9876/proxy"),
    ],
)
def test_viewer_address_becomes_a_grpc_proxy_url(address, url) -> None:
    assert recording.viewer_url(address) == url


@pytest.mark.parametrize("address", ["9876", "localhost", "http://x:1/proxy:"])
def test_a_malformed_viewer_address_is_refused_with_the_expected_form(address) -> None:
    with pytest.raises(ConfigError, match="HOST:PORT"):
        recording.viewer_url(address)


# --- reading back and `delta-arc inspect` --------------------------------------------------------


def test_inspect_prints_entity_paths_time_range_rows_and_summary(rrd, log, capsys) -> None:
    code = main(["inspect", str(rrd)])
    out = capsys.readouterr().out
    assert code == 0
    assert "/robot/platform" in out
    assert "/plots/torque/tau" in out
    assert f"sim_time: 0 .. {log['t'][-1]:.6g} s" in out
    tau_line = next(line for line in out.splitlines() if "/plots/torque/tau" in line)
    assert f" {len(log)} " in tau_line
    for name in log.meta["summary"]:
        assert name in out


def test_inspect_json_parses_with_rows_and_summary(rrd, log, capsys) -> None:
    code = main(["inspect", str(rrd), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    rows = {e["path"]: e["rows"] for e in data["entities"]}
    assert rows["/plots/loop_closure_error"] == len(log)
    assert data["timeline"] == "sim_time"
    assert data["time_range_s"] == pytest.approx([0.0, log["t"][-1]])
    assert data["summary"] == log.meta["summary"]
    assert data["blueprint"] is True


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        (b"not a recording\n" * 50, "not a Rerun recording"),
        (b"", "not a Rerun recording"),
        (None, "no such file"),
    ],
    ids=["text", "empty", "missing"],
)
def test_inspect_on_a_non_recording_fails_with_one_line_and_exit_2(
    tmp_path, capsys, content, problem
) -> None:
    path = tmp_path / "run.rrd"
    if content is not None:
        path.write_bytes(content)
    code = main(["inspect", str(path)])
    captured = capsys.readouterr()
    assert code == 2
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("delta-arc inspect: error: ")
    assert str(path) in lines[0]
    assert problem in lines[0]


def test_read_recording_raises_recording_error_on_a_directory(tmp_path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        recording.read_recording(tmp_path)


def test_inspect_reads_the_crash_file_and_says_it_has_no_footer(tmp_path, log, capsys) -> None:
    # A footer-less file, as a killed writer leaves it: copy the bytes a RunRecorder had flushed.
    path = tmp_path / "x.rrd"
    recorder = recording.RunRecorder(path)
    recorder.append(log)
    shutil.copy(path.with_name(path.name + ".tmp"), tmp_path / "crashed.rrd")
    recorder.close()
    code = main(["inspect", str(tmp_path / "crashed.rrd")])
    assert code == 0
    assert "no footer" in capsys.readouterr().out


def test_writing_leaves_the_global_rerun_recording_alone(log, tmp_path) -> None:
    import rerun as rr

    before = rr.get_global_data_recording()
    recording.write_recording(log, tmp_path / "a.rrd")
    recording.write_recording(log, tmp_path / "b.rrd")
    assert rr.get_global_data_recording() is before
    ids = {recording.read_recording(tmp_path / n).recording_id for n in ("a.rrd", "b.rrd")}
    assert len(ids) == 2


def test_writer_fed_in_blocks_gives_the_rows_of_a_one_shot_recording(log, rrd, tmp_path) -> None:
    path = tmp_path / "blocks.rrd"
    with recording.RecordingWriter(path, log.meta) as writer:
        for start in range(0, len(log), 120):
            writer.append(recording.log_block(log, start, start + 120))
        writer.close(log.meta["summary"])
    blocks, whole = recording.read_recording(path), recording.read_recording(rrd)
    assert [e.path for e in blocks.entities] == [e.path for e in whole.entities]
    for series in recording.TIME_SERIES:
        assert blocks.entity(series.entity).rows == len(log)
    # Each block also shows the pose at its last tick: a few more pose rows, never fewer.
    assert blocks.entity("robot/platform").rows >= whole.entity("robot/platform").rows
    assert blocks.summary == whole.summary
    np.testing.assert_array_equal(
        _columns(path, "/plots/torque/tau", "Scalars:scalars"),
        _columns(rrd, "/plots/torque/tau", "Scalars:scalars"),
    )


def _temporal_chunks(path: Path, entity: str) -> int:
    return sum(
        1
        for chunk in RrdReader(path).stream().to_chunks()
        if chunk.entity_path == entity and not chunk.is_static
    )


def test_small_blocks_are_sent_in_batches_of_batch_rows(log, rrd, tmp_path) -> None:
    # Rerun keeps an index entry per chunk until the file is finished: small blocks sent one by
    # one made a long run's memory grow. Batches bound the chunks; the rows are the same.
    path = tmp_path / "batched.rrd"
    with recording.RecordingWriter(path, log.meta, batch_rows=200) as writer:
        sent = []
        for start in range(0, len(log), 50):
            writer.append(recording.log_block(log, start, start + 50))
            sent.append((writer.rows_appended, writer.rows_sent))
        writer.close(log.meta["summary"])
    assert sent[:4] == [(50, 0), (100, 0), (150, 0), (200, 200)]
    assert sent[-1] == (500, 400)  # the last 100 rows wait for close
    entity = "/plots/torque/tau"
    assert _temporal_chunks(path, entity) == 3  # 200 + 200 + 100 rows
    np.testing.assert_array_equal(
        _columns(path, entity, "Scalars:scalars"), _columns(rrd, entity, "Scalars:scalars")
    )
    unbatched = tmp_path / "unbatched.rrd"
    with recording.RecordingWriter(unbatched, log.meta, batch_rows=1) as writer:
        for start in range(0, len(log), 50):
            writer.append(recording.log_block(log, start, start + 50))
    assert _temporal_chunks(unbatched, entity) == 10


def test_a_writer_reuses_no_block_the_caller_changes_afterwards(log, rrd, tmp_path) -> None:
    path = tmp_path / "copied.rrd"
    with recording.RecordingWriter(path, log.meta) as writer:
        for start in range(0, len(log), 100):
            block = RunLog(
                arrays={k: np.array(v[start : start + 100]) for k, v in log.arrays.items()},
                size=min(100, len(log) - start),
                meta=log.meta,
            )
            writer.append(block)
            for values in block.arrays.values():
                values[:] = np.nan  # the caller reuses its buffer
        writer.close(log.meta["summary"])
    entity = "/plots/torque/tau"
    np.testing.assert_array_equal(
        _columns(path, entity, "Scalars:scalars"), _columns(rrd, entity, "Scalars:scalars")
    )


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "100"])
def test_batch_rows_must_be_a_whole_number_of_rows(bad, tmp_path) -> None:
    with pytest.raises(ConfigError, match="batch_rows"):
        recording.RecordingWriter(tmp_path / "r.rrd", batch_rows=bad)


def test_the_desired_path_sample_is_bounded_and_even() -> None:
    sample = recording._EvenSample(100)
    points = np.arange(3 * 10_001, dtype=float).reshape(-1, 3)
    for start in range(0, len(points), 37):
        sample.add(points[start : start + 37])
    kept = sample.points()
    assert len(kept) <= 101
    steps = np.diff(kept[:-1, 0]) / 3
    assert steps.min() == steps.max() == sample.stride  # evenly spread, from the first point
    np.testing.assert_array_equal(kept[0], points[0])
    np.testing.assert_array_equal(kept[-1], points[-1])  # and the last


def test_a_block_that_starts_before_the_last_tick_is_refused(log, tmp_path) -> None:
    with recording.RecordingWriter(tmp_path / "r.rrd", log.meta) as writer:
        writer.append(recording.log_block(log, 0, 100))
        with pytest.raises(RecordingError, match="block starting"):
            writer.append(recording.log_block(log, 50, 150))


def test_actual_path_is_a_trail_that_grows_with_time_and_ends_at_the_last_position(
    log, rrd
) -> None:
    lengths, last = [], None
    for chunk in RrdReader(rrd).stream().to_chunks():
        if chunk.entity_path == "/" + recording.ACTUAL_PATH and not chunk.is_static:
            for row in chunk.to_record_batch().column("LineStrips3D:strips").to_pylist():
                lengths.append(len(row[0]))
                last = np.array(row[0][-1])
    assert lengths == list(range(1, len(lengths) + 1))  # one more point per pose frame
    np.testing.assert_allclose(last, log["platform_pos"][-1], atol=1e-6)


def test_recording_carries_provenance_as_a_document_and_values(info) -> None:
    from delta_arc.outputs import provenance

    entity = info.entity(recording.PROVENANCE)
    assert "TextDocument:text" in entity.components
    assert {"delta_arc", "git_commit", "libraries", "command_line"} <= set(entity.components)
    assert provenance.package_version()


# --- the recording as a user sees it: the native viewer's screenshot -----------------------------


def _orange(img: np.ndarray) -> np.ndarray:
    """Pixels of the robot's orange upper arms (rgba 0.85 0.45 0.1), lit or shaded."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return (r > 120) & (r > g + 40) & (g > b + 25) & (b < 110)


@pytest.mark.skipif(
    shutil.which("xvfb-run") is None, reason="needs xvfb-run (apt-get install xvfb)"
)
def test_native_viewer_draws_the_robot_and_the_plots_of_a_short_run(tmp_path) -> None:
    from PIL import Image

    from delta_arc.outputs.run_dir import Outputs, simulate_to_directory
    from delta_arc.sim import scenario as sc

    scenario = sc.load("paper").with_overrides({"run.duration": 0.5})
    _, written = simulate_to_directory(scenario, tmp_path, Outputs(figures=False, video=False))
    shot = tmp_path / "shot.png"
    done = subprocess.run(
        [
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1200x750x24",
            _rerun_cli(),
            str(written["rrd"]),
            "--window-size",
            "1200x750",  # logical points; the screenshot has two pixels a point
            "--screenshot-to",
            str(shot),
        ],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert done.returncode == 0 and shot.is_file(), done.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("RGB"))
    h, w, _ = img.shape
    # The default blueprint: the 3-D view top left (2/5 of the width), the plots on the right.
    view_3d = img[int(0.08 * h) : int(0.55 * h), int(0.01 * w) : int(0.38 * w)]
    plots = img[int(0.08 * h) : int(0.72 * h), int(0.42 * w) : int(0.99 * w)]
    assert _orange(view_3d).mean() > 0.005  # the upper arms are drawn
    assert view_3d.std(axis=(0, 1)).mean() > 15.0  # more than an empty background
    # Each arm's series colour appears in the plots (the lines, not just their legends).
    for colour in recording._ARM_COLORS:
        close = np.abs(plots.astype(int) - colour).max(axis=2) < 40
        assert close.mean() > 2e-4, colour
    assert plots.std(axis=(0, 1)).mean() > 10.0
