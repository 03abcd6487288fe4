"""Faults a run must survive: two writers on one --out, kill -9 midway, reruns, divergence."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from delta_arc.outputs import recording
from delta_arc.sim.runlog import RunLog

CLI = [sys.executable, "-m", "delta_arc"]
ENV = {**os.environ, "MUJOCO_GL": "egl"}
SHORT = ["--set", "run.duration=0.05", "--set", "run.physics_dt=0.00025", "--no-video"]


def start(argv, cwd, **kwargs):
    return subprocess.Popen(
        [*CLI, *argv],
        cwd=cwd,
        env=ENV,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def run(argv, cwd=None):
    """The CLI run to the end (at most 300 s), output captured."""
    return subprocess.run(
        [*CLI, *argv], cwd=cwd, env=ENV, capture_output=True, text=True, timeout=300
    )


def beside(out: Path) -> list[str]:
    """Names next to out that belong to it (temporary dirs, locks, kept runs)."""
    return sorted(p.name for p in out.parent.iterdir() if out.name in p.name and p != out)


def children(pid: int) -> list[int]:
    """Pids whose parent is pid (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def assert_one_run(out: Path) -> None:
    """summary.json, log.npz and run.rrd of out come from one and the same run."""
    summary = json.loads((out / "summary.json").read_text())
    log = RunLog.load(out / "log.npz")
    rrd = recording.read_recording(out / "run.rrd")
    assert log.size == round(summary["final_time_s"] * summary["control_rate_hz"])
    assert log.meta["summary"]["wall_time_s"] == summary["wall_time_s"]
    assert rrd.summary["wall_time_s"] == pytest.approx(summary["wall_time_s"])


def test_two_runs_on_one_out_at_once_never_mix(tmp_path):
    out = tmp_path / "same"
    procs = [start(["simulate", "--out", str(out), *SHORT], tmp_path) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes in (
        [0, 0],
        [0, 2],
    )  # both complete (impossible without --overwrite), or one refused
    for code, err in results:
        if code == 2:
            lines = [line for line in err.splitlines() if line.strip()]
            assert len(lines) == 1 and "Traceback" not in err
            assert "another delta-arc run" in lines[0] or "not empty" in lines[0]
    assert_one_run(out)
    assert beside(out) == []  # no temporary directory, lock or kept run left


def test_two_overwriting_runs_at_once_leave_one_complete_run(tmp_path):
    out = tmp_path / "same"
    argv = ["simulate", "--out", str(out), "--overwrite", *SHORT]
    procs = [start(argv, tmp_path) for _ in range(2)]
    codes = sorted(p.wait(timeout=300) for p in procs)
    assert codes in ([0, 0], [0, 2])
    assert_one_run(out)
    assert beside(out) == []


def test_overwrite_replaces_the_previous_run_whole(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "video.mp4").write_bytes(b"the previous run's video")
    (out / "summary.json").write_text('{"old": true}')
    done = run(["simulate", "--out", str(out), "--overwrite", "--no-rrd", "--quiet", *SHORT])
    assert done.returncode == 0, done.stderr
    assert not (out / "video.mp4").exists()  # nothing of the old run is left beside the new
    assert "old" not in json.loads((out / "summary.json").read_text())
    assert RunLog.load(out).size == 200


def test_a_diverged_run_is_moved_into_place_with_what_it_logged(tmp_path):
    out = tmp_path / "diverged"
    done = run(["simulate", "--out", str(out), "--no-rrd", "--quiet", "--no-figures", *SHORT,
                "--set", "run.control_rate_hz=1000"])  # fmt: skip
    assert done.returncode == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"] and 0 < RunLog.load(out).size < 50
    assert beside(out) == []


def test_simulate_killed_with_sigkill_leaves_the_previous_run_intact(tmp_path):
    out = tmp_path / "prev"
    out.mkdir()
    files = {"summary.json": b'{"previous": true}', "log.npz": b"previous log", "run.rrd": b"r"}
    for name, data in files.items():
        (out / name).write_bytes(data)
    argv = ["simulate", "--out", str(out), "--overwrite", "--no-video"]
    long_run = ["--set", "run.duration=30", "--set", "trajectory.descent=0"]
    proc = start([*argv, *long_run], tmp_path)
    deadline = time.monotonic() + 120

    def streamed_bytes() -> int:  # the stream's time channel, once the run has appended
        return sum(p.stat().st_size for p in tmp_path.glob(".prev.tmp-*/log.stream/t.f8"))

    while streamed_bytes() < 8 * 4000 and time.monotonic() < deadline:  # a second streamed
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == files
    (tmp,) = [out.parent / name for name in beside(out) if ".tmp-" in name]
    partial = RunLog.load(tmp)  # the run's stream: every block it had appended
    assert partial.meta["stream"]["partial"] and partial.size >= 4000
    np.testing.assert_allclose(partial["t"], np.arange(partial.size) * 0.00025, atol=1e-12)
    assert partial.meta["scenario"]["run"]["duration"] == 30.0
    # The next run takes the directory over: the dead run's lock does not block it.
    done = run(["simulate", "--out", str(out), "--overwrite", "--quiet", "--no-rrd", *SHORT])
    assert done.returncode == 0, done.stderr
    assert RunLog.load(out).size == 200


def descendants(pid: int) -> list[int]:
    """Children, grandchildren, ... of pid."""
    found, todo = [], [pid]
    while todo:
        kids = children(todo.pop())
        found += kids
        todo += kids
    return found


@pytest.mark.parametrize("executor", ["process", "dask"])
def test_a_sweep_killed_with_sigkill_leaves_no_worker_behind(tmp_path, executor):
    proc = start(
        ["sweep", "--grid", "uncertainty.dm=0,0.2,0.4,0.6", "--set", "run.duration=20",
         "--executor", executor, "--workers", "2", "--quiet", "--out", str(tmp_path / "s")],
        tmp_path,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    kids: list[int] = []
    while not (tmp_path / "s" / "spec.json").is_file() and time.monotonic() < deadline:
        time.sleep(0.1)  # the executor is up (nothing is written before)
    time.sleep(2.0)  # the points are running
    kids = descendants(proc.pid)
    assert len(kids) >= 2, "the pool never started"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    deadline = time.monotonic() + 60  # a Dask worker outlives its scheduler by 10 s
    while any(alive(pid) for pid in kids) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [pid for pid in kids if alive(pid)]


def test_a_second_sweep_into_a_running_sweeps_directory_is_refused(tmp_path):
    out = tmp_path / "s"
    argv = ["sweep", "--grid", "uncertainty.dm=0,0.2,0.4", "--set", "run.duration=1.5",
            "--executor", "serial", "--quiet", "--out", str(out)]  # fmt: skip
    first = start(argv, tmp_path)
    deadline = time.monotonic() + 120
    while not (out / "spec.json").is_file() and time.monotonic() < deadline:
        time.sleep(0.05)  # the first sweep holds the directory
    assert first.poll() is None, first.stderr.read()
    for extra in ([], ["--resume"], ["--overwrite"]):
        second = run([*argv, *extra], cwd=tmp_path)
        lines = [line for line in second.stderr.splitlines() if line.strip()]
        assert second.returncode == 2, second.stderr
        assert len(lines) == 1 and "another sweep is running there" in lines[0], lines
    assert first.wait(timeout=300) == 0, first.stderr.read()
    with open(out / "results.csv") as f:
        assert len(f.readlines()) == 1 + 3  # the first sweep's three points, unmixed
