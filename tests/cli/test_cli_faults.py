"""Faults a run must survive: two writers on one --out, kill -9 midway, reruns, divergence.

The fault table (`FAULTS`) holds every fault of issue 21, one row each, run as a command: in a
subprocess where the process is what the row is about (a signal, a closed stream or pipe, a
ulimit, what MuJoCo reads at import, a hang that only a timeout can catch), else through the
command line's ``main`` in this process (``cli_in_process``, tests/conftest.py), which captures
what a subprocess would show at a fraction of its start-up cost.
"""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from delta_arc.outputs import recording
from delta_arc.sim.runlog import RunLog

CLI = [sys.executable, "-m", "delta_arc"]
ENV = {**os.environ, "MUJOCO_GL": "egl"}
SHORT = ["--set", "run.duration=0.05", "--set", "run.physics_dt=0.00025", "--no-video"]
# Two writers at once: summary, log and recording are what assert_one_run compares; the figures
# (3.5 s of CPU a process, most of each command) are not looked at.
RACING = [*SHORT, "--no-figures"]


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


@pytest.fixture
def run(cli_in_process, tmp_path):
    """The CLI run to the end in this process (cwd: the test's directory), output captured."""
    return lambda argv, cwd=None: cli_in_process(argv, cwd or tmp_path, ENV)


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
    procs = [start(["simulate", "--out", str(out), *RACING], tmp_path) for _ in range(2)]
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
    argv = ["simulate", "--out", str(out), "--overwrite", *RACING]
    procs = [start(argv, tmp_path) for _ in range(2)]
    codes = sorted(p.wait(timeout=300) for p in procs)
    assert codes in ([0, 0], [0, 2])
    assert_one_run(out)
    assert beside(out) == []


def test_overwrite_replaces_the_previous_run_whole(tmp_path, run):
    out = tmp_path / "run"
    out.mkdir()
    (out / "video.mp4").write_bytes(b"the previous run's video")
    (out / "summary.json").write_text('{"old": true}')
    argv = ["simulate", "--out", str(out), "--overwrite", "--no-rrd", "--no-figures", "--quiet"]
    done = run([*argv, *SHORT])
    assert done.returncode == 0, done.stderr
    assert not (out / "video.mp4").exists()  # nothing of the old run is left beside the new
    assert "old" not in json.loads((out / "summary.json").read_text())
    assert RunLog.load(out).size == 200


def test_a_diverged_run_is_moved_into_place_with_what_it_logged(tmp_path, run):
    out = tmp_path / "diverged"
    done = run(["simulate", "--out", str(out), "--no-rrd", "--quiet", "--no-figures", *SHORT,
                "--set", "run.control_rate_hz=1000"])  # fmt: skip
    assert done.returncode == 3
    summary = json.loads((out / "summary.json").read_text())
    assert summary["diverged"] and 0 < RunLog.load(out).size < 50
    assert beside(out) == []


def test_simulate_killed_with_sigkill_leaves_the_previous_run_intact(tmp_path, run):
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

    # Three blocks of t streamed: the second block is then complete in every channel (a kill
    # while a block's channels are being written keeps the blocks before it).
    while streamed_bytes() < 8 * 6000 and time.monotonic() < deadline:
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
    argv = ["simulate", "--out", str(out), "--overwrite", "--quiet", "--no-rrd", "--no-figures"]
    done = run([*argv, *SHORT])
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


def test_a_second_sweep_into_a_running_sweeps_directory_is_refused(tmp_path, run):
    out = tmp_path / "s"
    # Long enough points that the first sweep still runs while three more commands are refused
    # on a loaded machine: 1.5 s points finished first there when each refusal was a new process
    # (~2 s to start); run in this process a refusal takes ~0.1 s, and 3 s points leave ~4 s.
    argv = ["sweep", "--grid", "uncertainty.dm=0,0.2,0.4", "--set", "run.duration=3",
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


# --- the fault table: each fault of issue 21, one row, one real command ---------------------------

BAD_INIT = """
import delta_arc as da

class Broken(da.Controller):
    def __init__(self, model=None):
        raise RuntimeError("no calibration file")

    def compute(self, observation, dt):
        return [0.0, 0.0, 0.0]
"""
EXITING = """
import sys
import delta_arc as da

class Exiting(da.Controller):
    def compute(self, observation, dt):
        sys.exit(0)
"""
RAISING = """
import delta_arc as da

class Raising(da.Controller):
    def compute(self, observation, dt):
        raise ValueError("always")
"""
PRINTING = """
import numpy as np
import delta_arc as da

class Printing(da.Controller):
    def compute(self, observation, dt):
        print("tau", observation.t, "x" * 4000)
        return np.zeros(3)
"""
NO_DEFAULT = """
from dataclasses import dataclass
import numpy as np
import delta_arc as da

@dataclass(frozen=True)
class Gains:
    k: float

class NeedsK(da.Controller):
    Parameters = Gains

    def __init__(self, model=None, k=1.0):
        super().__init__(model)

    def compute(self, observation, dt):
        return np.zeros(3)
"""
META = """
import numpy as np
import delta_arc as da

class Meta(da.Controller):
    def __init__(self, model=None):
        super().__init__(model)
        self.info = {"variant": "distributed", "model_path": "/elsewhere/scene.xml"}

    def compute(self, observation, dt):
        return np.zeros(3)
"""
KERNEL_RAISING = """
import numba
import numpy as np
import delta_arc as da

@numba.njit(cache=True)
def raising_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    if obs[0] > 0.002:
        raise ValueError("kernel gave up")
    for i in range(3):
        tau[i] = grav[i]

class KernelRaising(da.KernelController):
    kernel = raising_step
"""
STUCK = """
import numba
import delta_arc as da

@numba.njit(cache=True)
def stuck_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    while obs[0] > 0.5:  # never returns once t passes 0.5 s
        state[0] += 1.0
    for i in range(3):  # the sliding-mode example's law until then
        r, r_dot = obs[1 + i] - obs[7 + i], obs[4 + i] - obs[10 + i]
        tau[i] = grav[i] - 12.0 * min(1.0, max(-1.0, (r_dot + 5.0 * r) / 0.2))
        for j in range(3):
            rj, rj_dot = obs[1 + j] - obs[7 + j], obs[4 + j] - obs[10 + j]
            acc, vel = obs[13 + j] - 5.0 * rj_dot, obs[10 + j] - 5.0 * rj
            tau[i] += mass[i, j] * acc + cor[i, j] * vel

class Stuck(da.KernelController):
    kernel = stuck_step

    def initial_state(self):
        import numpy as np
        return np.zeros(1)
"""
OBS_WRITER = """
import numpy as np
import delta_arc as da

class ObsWriter(da.Controller):
    def compute(self, observation, dt):
        tau = 5.0 * (observation.delta_d - observation.delta)
        observation.delta_d[:] += 0.01  # "nudges the reference"
        return tau
"""
SIDE_EFFECT = """
from pathlib import Path
import numpy as np
import delta_arc as da

Path(__file__).with_name("IMPORTED").write_text("the scenario's code ran")

class Marked(da.Controller):
    def compute(self, observation, dt):
        return np.zeros(3)
"""


@dataclass
class Fault:
    """One row: the command (``{tmp}`` is the row's directory), its exit status, the line."""

    name: str
    argv: list[str]
    status: int
    says: str
    files: dict[str, str] = field(default_factory=dict)  # written into {tmp} first
    env: dict[str, str] = field(default_factory=dict)
    shell: str | None = None  # run through bash: {cli} is the command line
    check: Callable[[Path], None] | None = None  # more to assert on {tmp}
    setup: Callable[[Path], None] | None = None
    send: int | None = None  # a signal sent once {tmp}/out's log stream has rows
    settle_s: float = 0.3  # then this long into the run before the signal
    process: str = ""  # why the row needs a process of its own (shell and send rows need one)


def controller(kind: str) -> list[str]:
    return ["--set", f"controller.kind={kind}", "--set", "run.plant=mujoco-lumped"]


QUICK = [*SHORT, "--no-rrd", "--no-figures", "--quiet"]


def untouched(name: str, content: str) -> Callable[[Path], None]:
    def check(tmp: Path) -> None:
        assert (tmp / name).read_text() == content

    return check


def run_with_log(diverged_by: str) -> Callable[[Path], None]:
    def check(tmp: Path) -> None:
        summary = json.loads((tmp / "out" / "summary.json").read_text())
        assert summary["diverged"] and diverged_by in summary["divergence_reason"]
        RunLog.load(tmp / "out")  # the log is there, readable
        assert beside(tmp / "out") == []

    return check


def make_fifo(tmp: Path) -> None:
    os.mkfifo(tmp / "path.csv")


def partial_rrd(tmp: Path) -> None:
    out = tmp / "out"
    assert RunLog.load(out).size == 400  # the log is whole (the compiled kernel, 440 kB, fits)
    assert json.loads((out / "summary.json").read_text())["output_errors"]
    assert not (out / "run.rrd").exists() and (out / "run.rrd.partial").is_file()


def replay_log(tmp: Path, *, backward: bool = False, nan: bool = False) -> None:
    """A short log of the lumped robot at rest, its time running backward or a pose NaN."""
    import mujoco

    from delta_arc.robot import mjcf

    model = mujoco.MjModel.from_xml_path(str(mjcf.model_path("lumped")))
    log = RunLog.allocate(20, model.nq, {"variant": "lumped", "plant": "mujoco-lumped"})
    log.size = 20
    log.arrays["t"][:] = np.arange(20) * 0.01
    log.arrays["qpos"][:] = model.qpos0
    for name in ("delta", "delta_d", "platform_pos", "platform_pos_d", "tau"):
        log.arrays[name][:] = 0.0
    if backward:
        log.arrays["t"][10] = 0.05
    if nan:
        log.arrays["qpos"][12] = np.nan
    (tmp / "run").mkdir()
    log.save(tmp / "run" / "log.npz")


def committed_partial_run(tmp: Path) -> None:
    summary = json.loads((tmp / "out" / "summary.json").read_text())
    assert summary["interrupted"] and 0 < RunLog.load(tmp / "out").size < 120000
    assert beside(tmp / "out") == []  # no temporary directory left


def stream_kept(tmp: Path) -> None:
    assert not (tmp / "out").exists()
    (kept,) = [name for name in beside(tmp / "out") if ".tmp-" in name]
    assert RunLog.load(tmp / kept).size > 0  # the stream, readable


def nothing_imported(tmp: Path) -> None:
    assert not (tmp / "IMPORTED").exists()


def untouched_place(out: Path) -> None:
    assert not out.exists() and beside(out) == []


MARKED_WITH_GAIN = """
from dataclasses import dataclass
from pathlib import Path
import numpy as np
import delta_arc as da

Path(__file__).with_name("IMPORTED").write_text("the scenario's code ran")

@dataclass(frozen=True)
class Gain:
    k: float = 1.0

class Marked(da.Controller):
    Parameters = Gain

    def __init__(self, model=None, k=1.0):
        super().__init__(model)

    def compute(self, observation, dt):
        return np.zeros(3)
"""

# A sweep whose base scenario names user code, with one of the user class's parameters set.
SWEEP_OF_MARKED = {
    "marked.py": MARKED_WITH_GAIN,
    "base.toml": '[controller]\nkind = "marked.py:Marked"\nk = 2.0\n'
    '[run]\nplant = "mujoco-lumped"\nduration = 0.05\nphysics_dt = 0.00025\n',
    "spec.toml": 'base = "base.toml"\n[grid]\n"controller.k" = [1.0, 3.0]\n',
}


FAULTS = [
    # --- hangs ---
    Fault(
        "absurd step count asks first",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            "--set",
            "run.physics_dt=1e-9",
            "--set",
            "run.control_rate_hz=4000",
        ],
        2,
        "physics steps",
        process="a hang fails only by the timeout",
    ),  # fmt: skip
    Fault(
        "trajectory file is a device",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            *QUICK,
            "--set",
            "trajectory.kind=waypoints",
            "--set",
            "trajectory.file=/dev/zero",
        ],
        2,
        "a regular CSV file",
        process="a hang fails only by the timeout",
    ),  # fmt: skip
    Fault(
        "trajectory file is a FIFO",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            *QUICK,
            "--set",
            "trajectory.kind=waypoints",
            "--set",
            "trajectory.file={tmp}/path.csv",
        ],
        2,
        "a regular CSV file",
        setup=make_fifo,
        process="a hang fails only by the timeout",
    ),  # fmt: skip
    Fault(
        "rrd past ulimit -f fails fast",
        [],
        1,
        "ulimit -f",
        shell="ulimit -f 900; {cli} simulate --out {tmp}/out --no-figures --quiet "
        "--set run.duration=0.1 --set run.physics_dt=0.00025 --no-video",
        check=partial_rrd,
    ),  # fmt: skip
    Fault(
        "a kernel stuck in a loop ignores Ctrl-C",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            *QUICK[4:],
            "--set",
            "run.duration=2",
            *controller("{tmp}/stuck.py:Stuck"),
        ],
        130,
        "did not return",
        files={"stuck.py": STUCK},
        send=signal.SIGINT,
        settle_s=1.0,  # the rows stream until t = 0.5 s; then the kernel spins
        check=stream_kept,
    ),  # fmt: skip
    # --- lost or corrupted data ---
    Fault(
        "SIGTERM is handled like Ctrl-C",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            "--no-video",
            "--no-figures",
            "--quiet",
            "--set",
            "run.duration=30",
            "--set",
            "trajectory.descent=0",
        ],
        143,
        "interrupted",
        send=signal.SIGTERM,
        check=committed_partial_run,
    ),  # fmt: skip
    Fault(
        "SIGHUP is handled like Ctrl-C",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            "--no-video",
            "--no-figures",
            "--quiet",
            "--set",
            "run.duration=30",
            "--set",
            "trajectory.descent=0",
        ],
        129,
        "interrupted",
        send=signal.SIGHUP,
        check=committed_partial_run,
    ),  # fmt: skip
    Fault(
        "--overwrite of the working directory",
        ["simulate", "--out", ".", "--overwrite", *QUICK],  # run in {tmp}
        2,
        "working directory",
        files={"notes.txt": "mine"},
        check=untouched("notes.txt", "mine"),
    ),  # fmt: skip
    Fault(
        "--overwrite of a directory that holds no run",
        ["simulate", "--out", "{tmp}/d", "--overwrite", *QUICK],
        2,
        "no delta-arc run wrote",
        files={"d/thesis.tex": "x"},
        check=untouched("d/thesis.tex", "x"),
    ),  # fmt: skip
    Fault(
        "controller calls sys.exit(0)",
        ["simulate", "--out", "{tmp}/out", *QUICK, *controller("{tmp}/exiting.py:Exiting")],
        3,
        "sys.exit(0)",
        files={"exiting.py": EXITING},
        check=run_with_log("sys.exit"),
    ),  # fmt: skip
    Fault(
        "controller raises in every compute",
        ["simulate", "--out", "{tmp}/out", *QUICK, *controller("{tmp}/raising.py:Raising")],
        3,
        "ValueError: always",
        files={"raising.py": RAISING},
        check=run_with_log("always"),
    ),  # fmt: skip
    Fault(
        "controller kernel raises",
        ["simulate", "--out", "{tmp}/out", *QUICK, *controller("{tmp}/kraising.py:KernelRaising")],
        3,
        "kernel gave up",
        files={"kraising.py": KERNEL_RAISING},
        check=run_with_log("kernel gave up"),
    ),  # fmt: skip
    # --- untranslated failures ---
    Fault(
        "controller raises in __init__",
        ["simulate", "--out", "{tmp}/out", *QUICK, *controller("{tmp}/broken.py:Broken")],
        2,
        "no calibration file",
        files={"broken.py": BAD_INIT},
    ),  # fmt: skip
    Fault(
        "negative seed",
        ["simulate", "--out", "{tmp}/out", *QUICK, "--set", "run.seed=-1"],
        2,
        "run.seed",
    ),  # fmt: skip
    Fault(
        "MUJOCO_GL=bogus with --no-video",
        ["simulate", "--out", "{tmp}/out", *QUICK],
        2,
        "MUJOCO_GL",
        env={"MUJOCO_GL": "bogus"},
        process="MuJoCo reads MUJOCO_GL when first imported",
    ),  # fmt: skip
    Fault(
        "stderr closed", [], 2, "", shell="{cli} simulate --out {tmp}/out --set run.seed=-1 2>&-"
    ),  # fmt: skip
    Fault(
        "stdout closed",
        [],
        0,
        "",
        shell="{cli} simulate --out {tmp}/out " + " ".join(QUICK) + " >&-",
        check=lambda tmp: RunLog.load(tmp / "out"),
    ),  # fmt: skip
    Fault(
        "printing controller into a closed pipe",
        [],
        141,
        "broken pipe",
        files={"printing.py": PRINTING},
        shell="set -o pipefail; {cli} simulate --out {tmp}/out "
        + " ".join(QUICK)
        + " --set controller.kind={tmp}/printing.py:Printing | head -c 1 >/dev/null",
        check=lambda tmp: _kept_partial_log(tmp / "out"),
    ),
    Fault(
        "a controller printing a line a tick into head -1",
        [],
        141,
        "broken pipe",
        files={"ticks.py": PRINTING.replace(', "x" * 4000', "")},
        shell="set -o pipefail; {cli} simulate --out {tmp}/out "
        + " ".join(QUICK)
        + " --set controller.kind={tmp}/ticks.py:Printing | head -1",
        check=lambda tmp: _kept_partial_log(tmp / "out"),
    ),
    Fault(
        "waypoint times of 1e300",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            *QUICK,
            "--set",
            "trajectory.kind=waypoints",
            "--set",
            "trajectory.file={tmp}/w.csv",
        ],
        2,
        "times within",
        files={"w.csv": "0,0,0,-0.4\n1e300,0,0,-0.4\n"},
    ),  # fmt: skip
    Fault(
        "waypoint steps of 1e-300",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            *QUICK,
            "--set",
            "trajectory.kind=waypoints",
            "--set",
            "trajectory.file={tmp}/w.csv",
        ],
        2,
        "apart",
        files={"w.csv": "0,0,0,-0.4\n1e-300,0,0,-0.4\n1,0,0,-0.4\n"},
    ),  # fmt: skip
    *(
        Fault(
            name,
            ["simulate", "--out", "{tmp}/out", *QUICK, "--set", setting],
            2,
            says,
            check=lambda tmp: untouched_place(tmp / "out"),
        )
        for name, setting, says in [
            (
                "geometry masses so small that MuJoCo's inertia check fails",
                "geometry.ma=1e-12",
                "geometry.ma, geometry.la={'ma': 1e-12, 'la': 0.2} is invalid",
            ),
            (
                "geometry lengths so small that MuJoCo refuses a geom",
                "geometry.parallelogram_width=1e-9",
                "fromto points too close",
            ),
            (
                "a passive arm too light for the generated joints",
                "geometry.mp=0.02",
                "geometry.mp=0.02 is invalid: expected > 0.02 kg",
            ),
        ]
    ),  # fmt: skip
    # --- accepted without a word ---
    Fault(
        "velocity cutoff with measured rates",
        ["simulate", "--out", "{tmp}/out", *QUICK, "--set", "sensing.velocity_cutoff_hz=100"],
        2,
        "no effect",
    ),  # fmt: skip
    Fault(
        "delay longer than the run",
        ["simulate", "--out", "{tmp}/out", *QUICK, "--set", "sensing.delay_ticks=500"],
        2,
        "never see a measurement",
    ),  # fmt: skip
    Fault(
        "controller writes into its observation",
        ["simulate", "--out", "{tmp}/out", *QUICK, *controller("{tmp}/obs_writer.py:ObsWriter")],
        3,
        "the observation's arrays are read-only",
        files={"obs_writer.py": OBS_WRITER},
        check=run_with_log("read-only"),
    ),  # fmt: skip
    Fault(
        "Parameters field without a default",
        ["simulate", "--out", "{tmp}/out", *QUICK, *controller("{tmp}/needs_k.py:NeedsK")],
        2,
        "give k a default",
        files={"needs_k.py": NO_DEFAULT},
    ),  # fmt: skip
    Fault(
        "scipy would raise ode_rtol",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            *QUICK,
            "--set",
            "run.plant=ode",
            "--set",
            "run.ode_rtol=1e-300",
        ],
        2,
        "scipy raises",
    ),
    Fault(
        "CSV field with an underscore",
        [
            "simulate",
            "--out",
            "{tmp}/out",
            *QUICK,
            "--set",
            "trajectory.kind=waypoints",
            "--set",
            "trajectory.file={tmp}/w.csv",
        ],
        2,
        "plain decimals",
        files={"w.csv": "0,0,0,-0.4\n1_0,0,0,-0.4\n"},
    ),  # fmt: skip
    Fault(
        "controller info over the run's metadata",
        ["simulate", "--out", "{tmp}/out", *QUICK, *controller("{tmp}/meta.py:Meta")],
        2,
        "model_path, variant",
        files={"meta.py": META},
    ),  # fmt: skip
    Fault(
        "render a log whose time runs backward",
        ["render", "{tmp}/run", "--fps", "10"],
        2,
        "times that increase",
        setup=lambda tmp: replay_log(tmp, backward=True),
        check=lambda tmp: (
            None if not (tmp / "run" / "video.mp4").exists() else pytest.fail("a video was written")
        ),
    ),  # fmt: skip
    Fault(
        "render a log with a NaN pose",
        ["render", "{tmp}/run", "--fps", "10"],
        2,
        "not finite at row 12",
        setup=lambda tmp: replay_log(tmp, nan=True),
    ),  # fmt: skip
    Fault(
        "--viewer without a display",
        ["simulate", "--out", "{tmp}/out", *QUICK, "--viewer"],
        2,
        "xvfb-run",
        env={"DISPLAY": "", "WAYLAND_DISPLAY": ""},
        check=lambda tmp: None if not beside(tmp / "out") else pytest.fail("left behind"),
    ),
    Fault(
        "view without a display",
        ["view", "{tmp}/run"],
        2,
        "xvfb-run",
        env={"DISPLAY": "", "WAYLAND_DISPLAY": ""},
        setup=replay_log,
    ),  # fmt: skip
    # --- security ---
    Fault(
        "scenario code runs only after the --out check",
        ["simulate", "--out", "{tmp}/full", *QUICK, *controller("{tmp}/marked.py:Marked")],
        2,
        "not empty",
        files={"marked.py": SIDE_EFFECT, "full/keep.txt": "x"},
        check=nothing_imported,
    ),  # fmt: skip
    Fault(
        "a sweep's code runs only after the --out check",
        ["sweep", "{tmp}/spec.toml", "--out", "{tmp}/full", "--quiet"],
        2,
        "holds no sweep",
        files={**SWEEP_OF_MARKED, "full/keep.txt": "x"},
        check=nothing_imported,
    ),  # fmt: skip
    Fault(
        "a large sweep's code runs only once confirmed, and is named",
        ["sweep", "{tmp}/spec.toml", "--out", "{tmp}/never", "--set", "run.duration=30000"],
        2,
        "running user code {tmp}/marked.py:Marked",
        files=SWEEP_OF_MARKED,
        check=lambda tmp: (nothing_imported(tmp), untouched_place(tmp / "never")),
    ),  # fmt: skip
]


@contextlib.contextmanager
def not_ignored(signum: int) -> Iterator[None]:
    """A child started in this block gets ``signum`` at its default action, ignored here or not.

    A child inherits an ignored signal, and the command leaves an ignored signal ignored, as
    ``nohup`` asks: a suite started in the background by a shell without job control (SIGINT
    ignored) or under ``nohup`` (SIGHUP) would otherwise send a signal its child never sees.
    A handler that does nothing is reset to the default action in the child, and ignores the
    signal here meanwhile.
    """
    ignored = signal.getsignal(signum) == signal.SIG_IGN
    if ignored:
        signal.signal(signum, lambda *_: None)
    try:
        yield
    finally:
        if ignored:
            signal.signal(signum, signal.SIG_IGN)


def signalled(command, tmp: Path, env, signum: int, settle_s: float) -> subprocess.CompletedProcess:
    """Runs command, sends signum ``settle_s`` after its log stream has rows; waits (<= 60 s)."""
    with not_ignored(signum):
        proc = subprocess.Popen(
            command, cwd=tmp, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if any(p.stat().st_size >= 8 * 200 for p in tmp.glob(".out.tmp-*/log.stream/t.f8")):
            break
        time.sleep(0.05)
    time.sleep(settle_s)  # into the run (or into the stuck kernel)
    proc.send_signal(signum)
    try:
        out, err = proc.communicate(timeout=60)  # no hang: the watchdog's grace is 3 s
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail(f"still running 60 s after {signal.Signals(signum).name}")
    return subprocess.CompletedProcess(command, proc.returncode, out, err)


@pytest.mark.parametrize("fault", FAULTS, ids=[f.name for f in FAULTS])
def test_fault(fault: Fault, tmp_path, cli_in_process):
    write_files(tmp_path, fault.files)
    if fault.setup is not None:
        fault.setup(tmp_path)
    env = {**ENV, **fault.env}
    if fault.shell is not None:
        cli = " ".join(CLI)
        command = ["bash", "-c", fault.shell.format(tmp=tmp_path, cli=cli)]
    else:
        command = [*CLI, *(a.format(tmp=tmp_path) for a in fault.argv)]
    if fault.shell is None and fault.send is None and not fault.process:
        argv = [a.format(tmp=tmp_path) for a in fault.argv]
        done = cli_in_process(argv, tmp_path, env)
    elif fault.send is None:
        done = subprocess.run(
            command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240,
            stdin=subprocess.DEVNULL,
        )  # fmt: skip
    else:
        done = signalled(command, tmp_path, env, fault.send, fault.settle_s)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == fault.status, done.stderr
    assert "Traceback" not in done.stderr and "a bug" not in done.stderr, done.stderr
    if fault.says:
        problems = [line for line in lines if "error" in line or "interrupted" in line]
        says = fault.says.replace("{tmp}", str(tmp_path))
        assert len(problems) == 1 and says in problems[0], lines
        assert "--set" in problems[0] or ";" in problems[0] or "(" in problems[0]  # a hint
    if fault.check is not None:
        fault.check(tmp_path)


def _kept_partial_log(out: Path) -> None:
    """A run stopped by a closed pipe is kept as Ctrl-C keeps one: its log, marked interrupted."""
    log = RunLog.load(out)  # the rows before the pipe closed (none if it closed at once)
    assert log.meta["summary"]["interrupted"] and not log.meta["summary"]["diverged"]


def write_files(tmp: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_text(text)


def test_a_large_sweep_answered_no_imports_nothing_and_named_its_code(tmp_path):
    import pty

    write_files(tmp_path, SWEEP_OF_MARKED)
    argv = ["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "never"),
            "--set", "run.duration=30000"]  # fmt: skip
    primary, secondary = pty.openpty()  # stdin a terminal: the sweep asks
    proc = subprocess.Popen([*CLI, *argv], cwd=tmp_path, env=ENV, stdin=secondary,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    os.close(secondary)
    os.write(primary, b"n\n")
    out, err = proc.communicate(timeout=120)
    os.close(primary)
    assert proc.returncode == 2, err
    assert f"running user code {tmp_path}/marked.py:Marked; run it? [y/N]" in out
    assert "not confirmed" in err and "nothing was run" in err
    nothing_imported(tmp_path)
    untouched_place(tmp_path / "never")


def test_a_sweep_of_user_code_imports_it_once_it_runs(tmp_path, run):
    write_files(tmp_path, SWEEP_OF_MARKED)
    done = run(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "s"), "--quiet",
                "--executor", "serial"], cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "IMPORTED").is_file()
    points = sorted((tmp_path / "s" / "points").glob("*/point.json"))
    ks = sorted(json.loads(p.read_text())["scenario"]["controller"]["k"] for p in points)
    assert ks == [1.0, 3.0]  # the user class's parameter, swept
    bad = run(["sweep", str(tmp_path / "spec.toml"), "--out", str(tmp_path / "t"), "--quiet",
               "--set", "controller.gain=1"], cwd=tmp_path)  # fmt: skip
    assert bad.returncode == 2 and "controller.gain" in bad.stderr  # checked once imported


# --- the fault table through the API: what no single command shows ------------------------------


DASK_PROBE = """
import json, sys, urllib.request
import distributed, psutil
from delta_arc.studies import sweep

if __name__ == "__main__":
    cluster, client = sweep.dask_client(None, 2)
    assert client.submit(sum, [1, 2]).result() == 3
    procs = [psutil.Process()] + psutil.Process().children(recursive=True)
    ports = [c.laddr for p in procs for c in p.net_connections("inet") if c.status == "LISTEN"]
    comms = [cluster.scheduler_address, *(n.address for n in cluster.workers.values()),
             *client.scheduler_info()["workers"]]
    served = []
    for ip, port in ports:
        try:
            with urllib.request.urlopen(f"http://{ip}:{port}/health", timeout=2) as r:
                served.append(r.read().decode()[:80])
        except Exception:
            pass
    try:
        distributed.Client(cluster.scheduler_address, timeout="3s").close()
        foreign = "connected"
    except Exception as exc:
        foreign = type(exc).__name__
    print(json.dumps({"comms": comms, "listening": [f"{ip}:{port}" for ip, port in ports],
                      "served": served, "foreign": foreign}))
    client.close()
    cluster.close()
"""


def dask_is_private(tmp: Path) -> None:
    (tmp / "probe.py").write_text(DASK_PROBE)
    done = subprocess.run([sys.executable, "probe.py"], cwd=tmp, env=ENV, capture_output=True,
                          text=True, timeout=240)  # fmt: skip
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.splitlines()[-1])
    # scheduler, two nannies, two workers: each a TLS comm on loopback
    assert len(set(found["comms"])) == 5
    assert all(a.startswith("tls://127.0.0.1:") for a in found["comms"]), found["comms"]
    # ... and nothing else listens: no dashboard, no HTTP health or metrics route
    assert sorted(found["listening"]) == sorted(a.removeprefix("tls://") for a in found["comms"])
    assert found["served"] == []  # no port answers plain HTTP
    assert found["foreign"] != "connected"  # a client without this run's certificate is refused


def caches_are_private(tmp: Path) -> None:
    from numba.core import config

    from delta_arc import _cache

    env = {"XDG_CACHE_HOME": "relative/cache", "HOME": str(tmp / "home")}
    with pytest.MonkeyPatch.context() as mp:
        for key, value in env.items():
            mp.setenv(key, value)
        mp.setattr(config, "CACHE_DIR", "")  # a NUMBA_CACHE_DIR of the caller's would be its choice
        mp.chdir(tmp)
        made = _cache.user_cache_dir("numba")
        assert made == tmp / "home" / ".cache" / "delta_arc" / "numba"  # relative XDG ignored
        assert not (tmp / "relative").exists()
        for d in (made, made.parent):
            assert d.stat().st_mode & 0o777 == 0o700
        made.chmod(0o777)  # planted by another user's process, say
        with pytest.raises(_cache.CacheError, match="writable by others"):
            _cache.user_cache_dir("numba")
        from delta_arc import _jit
        from delta_arc.sim.sensing import sense

        # A kernel the package directory cannot hold is refused, not cached in $TMPDIR.
        fn = sense.py_func
        with pytest.raises(_cache.CacheError, match="writable by others"):
            _jit._UserWideLocator.from_function(fn, fn.__code__.co_filename)
        (tmp / "ro").mkdir(mode=0o500)
        mp.setenv("HOME", str(tmp / "ro"))
        if os.geteuid() != 0:  # root writes anywhere
            with pytest.raises(_cache.CacheError, match="XDG_CACHE_HOME"):
                _cache.user_cache_dir("models")


def cached_model_is_checked(tmp: Path) -> None:
    from delta_arc.robot import mjcf
    from delta_arc.robot.geometry import DeltaGeometry

    geometry = DeltaGeometry(la=0.21)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(tmp / "cache"))
        first = mjcf.generated_models_dir(geometry)
        robot = first / "delta.xml"
        text = robot.read_text()
        robot.write_text(text.replace('gravity="0 0 -9.8"', 'gravity="0 0 0"', 1))
        again = mjcf.generated_models_dir(geometry)
        assert (again / "delta.xml").read_text() == text  # regenerated, not used as edited


def full_disk_keeps_the_previous_run(tmp: Path) -> None:
    import errno

    from delta_arc.errors import OutputError
    from delta_arc.outputs.run_dir import Outputs, simulate_to_directory
    from delta_arc.sim import scenario as sc

    out = tmp / "out"
    out.mkdir()
    (out / "summary.json").write_text('{"previous": true}')
    real = Path.write_text

    def full(self, *args, **kwargs):
        if self.name == "summary.json" and ".tmp-" in str(self.parent):
            real(self, "")  # the 0-byte summary a full disk leaves
            raise OSError(errno.ENOSPC, "No space left on device", str(self))
        return real(self, *args, **kwargs)

    s = sc.load("paper").with_overrides({"run.duration": 0.01, "run.physics_dt": 0.00025})
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Path, "write_text", full)
        with pytest.raises(OutputError, match="No space left on device") as info:
            simulate_to_directory(s, out, Outputs(figures=False, rrd=False), overwrite=True)
    assert "\n" not in str(info.value)
    assert (out / "summary.json").read_text() == '{"previous": true}'  # not replaced
    (kept,) = beside(out)
    assert RunLog.load(tmp / kept).size == 40  # the new run's log, kept beside


OBS_KERNELS = """
import numba
import delta_arc as da

@numba.njit(cache=True)
def pd_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    t, q, q_dot, q_d, q_d_dot, q_d_ddot = da.observation(obs, tau.shape[0])
    for j in range(tau.shape[0]):
        tau[j] = grav[j] + 20.0 * (q_d[j] - q[j]) + 1.0 * (q_d_dot[j] - q_dot[j])

@numba.njit(cache=True)
def writing_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    pd_step(obs, mass, cor, grav, params, state, dt, tau, signals)
    for k in range(obs.shape[0]):  # the whole observation, time and reference included
        obs[k] += 0.01

class Clean(da.KernelController):
    kernel = pd_step

class Writing(da.KernelController):
    kernel = writing_step
"""


def observation_writes_change_nothing(tmp: Path) -> None:
    """What a controller writes into its observation: refused (Python), ignored (a kernel)."""
    import sys

    from delta_arc.sim import runner
    from delta_arc.sim import scenario as sc

    (tmp / "obs_kernels.py").write_text(OBS_KERNELS)
    (tmp / "obs_writer.py").write_text(OBS_WRITER)
    base = sc.load("paper").with_overrides(
        {"run.duration": 0.05, "run.physics_dt": 0.00025, "run.plant": "mujoco-lumped"}
    )
    try:
        for loop in ("compiled", "python"):  # the kernel: its writes reach no array of the loop
            runs = [
                runner.run(base.with_overrides(
                    {"run.loop": loop, "controller.kind": f"{tmp}/obs_kernels.py:{name}"}))
                for name in ("Clean", "Writing")
            ]  # fmt: skip
            clean, writing = runs
            assert clean.summary["loop"] == writing.summary["loop"] == loop
            assert not writing.summary["diverged"] and writing.log.size == 200
            for name in clean.log.arrays:  # the log, plant state included, bit for bit
                np.testing.assert_array_equal(writing.log[name], clean.log[name], err_msg=name)
            for key in ("max_joint_error_rad", "final_joint_error_rad", "max_abs_torque_nm"):
                assert writing.summary[key] == clean.summary[key], key
        # A Python controller's observation is read-only: its write is refused at once.
        writer = {"run.loop": "python", "controller.kind": f"{tmp}/obs_writer.py:ObsWriter"}
        refused = runner.run(base.with_overrides(writer))
        assert refused.summary["diverged"] and refused.summary["diverged_at_s"] == 0.0
        assert "read-only" in refused.summary["divergence_reason"]
    finally:
        for name in ("obs_kernels", "obs_writer"):
            sys.modules.pop(name, None)


def callback_observation_is_read_only(tmp: Path) -> None:
    """The MuJoCo control callback hands a Python controller read-only arrays too."""
    import sys

    import mujoco

    from delta_arc.sim import scenario as sc
    from delta_arc.sim.callback import ControlCallback

    (tmp / "obs_writer.py").write_text(OBS_WRITER)
    s = sc.load("paper").with_overrides(
        {"run.duration": 0.05, "run.physics_dt": 0.00025, "run.plant": "mujoco-lumped",
         "controller.kind": f"{tmp}/obs_writer.py:ObsWriter"}
    )  # fmt: skip
    try:
        with ControlCallback.from_scenario(s) as cb:
            for _ in range(40):
                mujoco.mj_step(cb.model, cb.data)
            problem = cb.divergence
        assert problem is not None and "read-only" in problem.reason and problem.time == 0.0
    finally:
        sys.modules.pop("obs_writer", None)


API_FAULTS = {
    "local Dask cluster: TLS comms on loopback, no HTTP port": dask_is_private,
    "caches: private 0700, relative XDG ignored, no shared fallback": caches_are_private,
    "an edited cached model is regenerated": cached_model_is_checked,
    "a full disk keeps the previous run and the new log": full_disk_keeps_the_previous_run,
    "observation writes: refused in Python, isolated in kernels": observation_writes_change_nothing,
    "observation writes through the control callback": callback_observation_is_read_only,
}


@pytest.mark.parametrize("check", list(API_FAULTS.values()), ids=list(API_FAULTS))
def test_fault_through_the_api(check, tmp_path):
    check(tmp_path)
