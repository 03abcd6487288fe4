"""Bad input through the command line: one line on stderr, a non-zero exit, nothing touched.

Each case runs the command line inside one shared world (a real previous run directory, a sweep
directory of another spec, broken scenario, spec and log files) and checks the exit status, that
stderr is exactly one non-empty line without a traceback, and that every file of the world is
byte-for-byte as before (nothing replaced, no temporary file left behind). The cases run in this
process (``run_cli_in_process`` in tests/conftest.py: the output captured at the file descriptors,
a fresh interpreter's warnings, a traceback for what escapes ``main``), as a subprocess spent most
of its time importing; a sample of them also runs as ``python -m delta_arc`` in a subprocess, the
whole path a user's shell takes.
"""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from delta_arc import design
from delta_arc.errors import DeltaArcError
from delta_arc.outputs import render
from delta_arc.outputs.run_dir import simulate_to_directory
from delta_arc.sim import scenario as sc
from delta_arc.sim.runlog import LogWriter, RunLog
from delta_arc.studies import sweep

CLI = [sys.executable, "-m", "delta_arc"]
TINY = ["--set", "run.duration=0.01", "--no-video", "--no-rrd", "--no-figures", "--quiet"]
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYTHONDONTWRITEBYTECODE": "1"}
GRID_100 = ",".join(f"{k / 1000:g}" for k in range(100))
OTHER_SPEC = {"name": "other", "base": "paper", "grid": {"uncertainty.dm": [0.1]}}


def run_cli_subprocess(argv, cwd, timeout=120, **kwargs):
    return subprocess.run(
        [*CLI, *argv],
        cwd=cwd,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=kwargs.pop("stdin", subprocess.DEVNULL),
        **kwargs,
    )


def tree_digest(root: Path) -> dict[str, str]:
    """Every path under root -> hash of its bytes ("dir" for directories)."""
    out = {}
    for path in sorted(root.rglob("*")):
        rel = str(path.relative_to(root))
        out[rel] = "dir" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def world(tmp_path_factory, cli_in_process):
    root = tmp_path_factory.mktemp("world")
    # A real previous run: summary, log, figures and recording of one run.
    argv = ["simulate", "--out", "prev", "--set", "run.duration=0.01", "--no-video"]
    done = cli_in_process(argv, root, ENV)
    assert done.returncode == 0, done.stderr
    (root / "afile.txt").write_text("not a directory\n")
    files = {
        "empty.toml": b"",
        "blank.toml": b"  \n\n# only a comment\n",
        "latin1.toml": "[run]\nduration = 1.0 # d\xe9j\xe0\n".encode("latin-1"),
        "binary.toml": bytes(range(256)) * 4,
        "syntax.toml": b"[run\nduration = \n",
        "section.toml": b"[rocket]\nthrust = 1\n",
        "key.toml": b"[run]\nwarp = 9\n",
        "type.toml": b'[run]\nduration = "long"\n',
        "negative.toml": b"[run]\nduration = -1.0\n",
        "notable.toml": b"run = 5\n",
        "empty_spec.toml": b"",
        "latin1_spec.toml": '[grid]\n"uncertainty.dm" = [0.0] # \xe9\n'.encode("latin-1"),
        "table_spec.toml": b"[bogus]\nx = 1\n",
        "axis_spec.toml": b'[grid]\n"uncertainty.dm" = []\n',
        "key_spec.toml": b'[grid]\n"run.warp" = [1, 2]\n',
        "scalar_spec.toml": b'[grid]\n"uncertainty.dm" = 0.5\n',
        "base_spec.toml": b'base = "nowhere"\n[grid]\n"uncertainty.dm" = [0.0]\n',
    }
    for name, data in files.items():
        (root / name).write_bytes(data)
    (root / "dir.toml").mkdir()
    for name, data in {"empty": b"", "text": b"hello, not a zip", "cut": None}.items():
        (root / f"{name}_log").mkdir()
        if data is None:
            data = (root / "prev" / "log.npz").read_bytes()[:400]
        (root / f"{name}_log" / "log.npz").write_bytes(data)
    (root / "nochan_log").mkdir()
    np.savez(root / "nochan_log" / "log.npz", t=np.zeros(3))
    (root / "nolog").mkdir()
    (root / "nolog" / "notes.txt").write_text("no log here\n")
    other = root / "other_sweep"
    (other / "points").mkdir(parents=True)
    (other / "spec.json").write_text(json.dumps({**OTHER_SPEC, "spec_hash": "0" * 64}))
    (other / "results.csv").write_text(
        "point_id,status\n" + "".join(f"{k},ok\n" for k in range(15))
    )
    (root / "garbage.rrd").write_bytes(b"not a recording")
    return root


P = "prev"  # the previous run directory, relative to the world
CASES = [
    # --- simulate: the output directory
    ("out-is-a-file", ["simulate", "--out", "afile.txt", *TINY], 2),
    ("out-exists-not-empty", ["simulate", "--out", P, *TINY], 2),
    ("out-is-cwd", ["simulate", "--out", ".", *TINY], 2),
    ("out-empty-string", ["simulate", "--out", "", *TINY], 2),
    ("out-under-a-file", ["simulate", "--out", "afile.txt/run", *TINY], 2),
    ("out-not-writable", ["simulate", "--out", "/proc/delta_arc_run", *TINY], 2),
    ("out-in-sys", ["simulate", "--out", "/sys/delta_arc_run", *TINY], 2),
    ("out-missing", ["simulate", *TINY], 2),
    # --- simulate: scenario files
    ("scenario-missing", ["simulate", "--out", "n", "--scenario", "nowhere.toml"], 2),
    ("scenario-unknown-name", ["simulate", "--out", "n", "--scenario", "nowhere"], 2),
    ("scenario-empty", ["simulate", "--out", "n", "--scenario", "empty.toml"], 2),
    ("scenario-blank", ["simulate", "--out", "n", "--scenario", "blank.toml"], 2),
    ("scenario-latin1", ["simulate", "--out", "n", "--scenario", "latin1.toml"], 2),
    ("scenario-binary", ["simulate", "--out", "n", "--scenario", "binary.toml"], 2),
    ("scenario-syntax", ["simulate", "--out", "n", "--scenario", "syntax.toml"], 2),
    ("scenario-is-a-dir", ["simulate", "--out", "n", "--scenario", "dir.toml"], 2),
    ("scenario-unreadable", ["simulate", "--out", "n", "--scenario", "/proc/self/mem"], 2),
    ("scenario-section", ["simulate", "--out", "n", "--scenario", "section.toml"], 2),
    ("scenario-key", ["simulate", "--out", "n", "--scenario", "key.toml"], 2),
    ("scenario-type", ["simulate", "--out", "n", "--scenario", "type.toml"], 2),
    ("scenario-negative", ["simulate", "--out", "n", "--scenario", "negative.toml"], 2),
    ("scenario-not-a-table", ["simulate", "--out", "n", "--scenario", "notable.toml"], 2),
    # --- simulate: values
    ("duration-zero", ["simulate", "--out", "n", "--duration", "0"], 2),
    ("duration-negative", ["simulate", "--out", "n", "--duration", "-1"], 2),
    ("duration-nan", ["simulate", "--out", "n", "--duration", "nan"], 2),
    ("duration-inf", ["simulate", "--out", "n", "--duration", "inf"], 2),
    ("duration-word", ["simulate", "--out", "n", "--duration", "long"], 2),
    ("duration-under-one-tick", ["simulate", "--out", "n", "--duration", "0.0001"], 2),
    ("duration-log-too-big", ["simulate", "--out", "n", "--duration", "1e7", "--no-video"], 2),
    ("log-rate-not-dividing", ["simulate", "--out", "n", "--set", "run.log_rate_hz=7"], 2),
    ("log-rate-negative", ["simulate", "--out", "n", "--set", "run.log_rate_hz=-1"], 2),
    ("log-rate-above-control", ["simulate", "--out", "n", "--set", "run.log_rate_hz=8000"], 2),
    ("set-without-equals", ["simulate", "--out", "n", "--set", "run.duration"], 2),
    ("set-unknown-section", ["simulate", "--out", "n", "--set", "rocket.thrust=1"], 2),
    ("set-unknown-key", ["simulate", "--out", "n", "--set", "run.warp=9"], 2),
    ("set-gamma-negative", ["simulate", "--out", "n", "--set", "controller.gamma=-1"], 2),
    ("set-gamma-word", ["simulate", "--out", "n", "--set", "controller.gamma=big"], 2),
    ("set-plant-unknown", ["simulate", "--out", "n", "--set", "run.plant=mars"], 2),
    ("set-vector-short", ["simulate", "--out", "n", "--set", "initial.delta=[1,2]"], 2),
    ("set-bool-number", ["simulate", "--out", "n", "--set", "uncertainty.friction_on=3"], 2),
    ("set-physics-dt-zero", ["simulate", "--out", "n", "--set", "run.physics_dt=0"], 2),
    ("set-dm-one", ["simulate", "--out", "n", "--set", "uncertainty.dm=1"], 2),
    ("control-rate-not-whole", ["simulate", "--out", "n", "--control-rate", "3000"], 2),
    ("controller-unknown", ["simulate", "--out", "n", "--controller", "fuzzy"], 2),
    ("unreachable-path", ["simulate", "--out", "n", *TINY, "--set", "trajectory.radius=1"], 2),
    ("video-odd-width", ["simulate", "--out", "n", "--video-width", "641"], 2),
    ("video-fps-zero", ["simulate", "--out", "n", "--video-fps", "0"], 2),
    ("video-fps-nan", ["simulate", "--out", "n", "--video-fps", "nan"], 2),
    ("video-speed-negative", ["simulate", "--out", "n", "--video-speed", "-1"], 2),
    ("unknown-option", ["simulate", "--out", "n", "--warp"], 2),
    ("no-command", [], 2),
    ("unknown-command", ["launch"], 2),
    # --- design
    ("beta-overflow", ["design", "--beta", "1e308", "1e308", "1e308"], 2),
    ("beta-huge-one", ["design", "--beta", "1e300", "1", "1"], 2),
    ("beta-tiny-third", ["design", "--beta", "1", "1", "1e-308"], 2),
    ("beta-zero", ["design", "--beta", "0", "1", "1"], 2),
    ("beta-negative", ["design", "--beta", "-1", "1", "1"], 2),
    ("beta-nan", ["design", "--beta", "nan", "1", "1"], 2),
    ("beta-two-values", ["design", "--beta", "1", "1"], 2),
    ("plot-a-directory", ["design", "--plot", P], 2),
    ("plot-not-png", ["design", "--plot", "j.txt"], 2),
    ("plot-no-suffix", ["design", "--plot", "j"], 2),
    ("plot-not-writable", ["design", "--plot", "/proc/j.png"], 2),
    ("plot-with-table2", ["design", "--table2", "--plot", "j.png"], 2),
    ("kappa0-word", ["design", "--kappa0", "big"], 2),
    ("kappa0-negative", ["design", "--kappa0", "-1"], 2),
    ("mode-unknown", ["design", "--mode", "fuzzy"], 2),
    # --- render
    ("render-missing", ["render", "nowhere"], 2),
    ("render-empty-log", ["render", "empty_log"], 2),
    ("render-text-log", ["render", "text_log"], 2),
    ("render-truncated-log", ["render", "cut_log"], 2),
    ("render-log-lacks-channels", ["render", "nochan_log"], 2),
    ("render-dir-without-log", ["render", "nolog"], 2),
    ("render-out-a-directory", ["render", P, "--out", "nolog"], 2),
    ("render-out-not-mp4", ["render", P, "--out", "v.avi"], 2),
    ("render-out-not-writable", ["render", P, "--out", "/proc/v.mp4"], 2),
    ("render-odd-width", ["render", P, "--video-width", "641"], 2),
    ("render-fps-zero", ["render", P, "--video-fps", "0"], 2),
    ("render-camera-unknown", ["render", P, "--camera", "drone", "--out", "v.mp4"], 2),
    ("render-too-wide", ["render", P, "--video-width", "100000", "--out", "v.mp4"], 2),
    # --- inspect
    ("inspect-missing", ["inspect", "nowhere.rrd"], 2),
    ("inspect-garbage", ["inspect", "garbage.rrd"], 2),
    ("inspect-a-directory", ["inspect", P], 2),
    # --- sweep
    ("sweep-no-spec", ["sweep", "--out", "s"], 2),
    ("sweep-unknown-spec", ["sweep", "nowhere", "--out", "s"], 2),
    ("sweep-empty-spec", ["sweep", "empty_spec.toml", "--out", "s"], 2),
    ("sweep-latin1-spec", ["sweep", "latin1_spec.toml", "--out", "s"], 2),
    ("sweep-binary-spec", ["sweep", "binary.toml", "--out", "s"], 2),
    ("sweep-unknown-table", ["sweep", "table_spec.toml", "--out", "s"], 2),
    ("sweep-empty-axis", ["sweep", "axis_spec.toml", "--out", "s"], 2),
    ("sweep-unknown-key", ["sweep", "key_spec.toml", "--out", "s"], 2),
    ("sweep-scalar-axis", ["sweep", "scalar_spec.toml", "--out", "s"], 2),
    ("sweep-unknown-base", ["sweep", "base_spec.toml", "--out", "s"], 2),
    ("sweep-grid-no-equals", ["sweep", "--grid", "uncertainty.dm", "--out", "s"], 2),
    ("sweep-grid-unknown-key", ["sweep", "--grid", "run.warp=1,2", "--out", "s"], 2),
    ("sweep-grid-bad-value", ["sweep", "--grid", "uncertainty.dm=0,1", "--out", "s"], 2),
    ("sweep-same-point-twice", ["sweep", "--grid", "uncertainty.dm=0,0", "--out", "s"], 2),
    ("sweep-out-a-file", ["sweep", "--grid", "uncertainty.dm=0", "--out", "afile.txt"], 2),
    ("sweep-out-a-run-dir", ["sweep", "--grid", "uncertainty.dm=0", "--out", P], 2),
    ("sweep-out-not-writable", ["sweep", "--grid", "uncertainty.dm=0", "--out", "/proc/s"], 2),
    (
        "sweep-resume-other-spec",
        ["sweep", "--grid", "uncertainty.dm=0", "--resume", "--out", "other_sweep"],
        2,
    ),  # fmt: skip
    ("sweep-into-other-spec", ["sweep", "--grid", "uncertainty.dm=0", "--out", "other_sweep"], 2),
    ("sweep-resume-nothing", ["sweep", "--grid", "uncertainty.dm=0", "--resume", "--out", "s"], 2),
    (
        "sweep-10000-points-no-tty",
        [
            "sweep",
            "--grid",
            f"uncertainty.dm={GRID_100}",
            "--grid",
            f"uncertainty.dfe={GRID_100}",
            "--out",
            "s",
        ],
        2,
    ),  # fmt: skip
    (
        "sweep-workers-zero",
        ["sweep", "--grid", "uncertainty.dm=0", "--workers", "0", "--out", "s"],
        2,
    ),  # fmt: skip
    (
        "sweep-dask-with-serial",
        [
            "sweep",
            "--grid",
            "uncertainty.dm=0",
            "--executor",
            "serial",
            "--dask",
            "local",
            "--out",
            "s",
        ],
        2,
    ),  # fmt: skip
    (
        "sweep-executor-unknown",
        ["sweep", "--grid", "uncertainty.dm=0", "--executor", "gpu", "--out", "s"],
        2,
    ),  # fmt: skip
    (
        "sweep-set-unknown-key",
        ["sweep", "--grid", "uncertainty.dm=0", "--set", "run.warp=1", "--out", "s"],
        2,
    ),  # fmt: skip
    (
        "sweep-short-duration",
        ["sweep", "--grid", "uncertainty.dm=0", "--set", "run.duration=1e-5", "--out", "s"],
        2,
    ),  # fmt: skip
    # --- reproduce
    ("reproduce-out-a-file", ["reproduce", "--out", "afile.txt", "--quick"], 2),
]


#: The cases also run as a subprocess: an argparse error, a scenario file, a value, another command.
IN_A_SUBPROCESS = ("unknown-option", "scenario-syntax", "set-gamma-negative", "render-text-log",
                   "sweep-grid-unknown-key")  # fmt: skip


@pytest.mark.parametrize(("argv", "status"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_leaves_everything_as_it_was(world, argv, status, cli_in_process):
    check_bad_input(world, argv, status, lambda: cli_in_process(argv, world, ENV))


@pytest.mark.parametrize("name", IN_A_SUBPROCESS)
def test_bad_input_through_a_fresh_interpreter_is_one_line_too(world, name):
    ((argv, status),) = [c[1:] for c in CASES if c[0] == name]
    check_bad_input(world, argv, status, lambda: run_cli_subprocess(argv, world))


def check_bad_input(world, argv, status, run):
    before = tree_digest(world)
    done = run()
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert "Traceback" not in done.stderr, done.stderr
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("delta-arc") and "error" in lines[0], lines[0]
    assert done.returncode == status, done.stderr
    assert tree_digest(world) == before  # nothing replaced, created, or left behind


def test_there_are_at_least_sixty_cases():
    assert len(CASES) >= 60 and len({c[0] for c in CASES}) == len(CASES)


def test_a_closed_output_pipe_is_one_line_and_status_141(world):
    proc = subprocess.Popen(
        [*CLI, "design", "--table2"],
        cwd=world,
        env=ENV,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    proc.stdout.close()  # as `| head` does once it has read enough
    stderr = proc.stderr.read()
    assert proc.wait(timeout=60) == 141
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "broken pipe" in lines[0] and "Traceback" not in stderr


# --- the Python API raises the project's errors, with the same messages ---------------------------


def _api_cases(world: Path):
    paper = sc.load("paper")
    writer = LogWriter(world.parent / "api_log" / "log.npz")
    writer.close()
    return {
        "load-none": lambda: sc.load(None),
        "load-int": lambda: sc.load(42),
        "load-empty-name": lambda: sc.load(""),
        "load-empty-file": lambda: sc.load(world / "empty.toml"),
        "load-latin1": lambda: sc.load(world / "latin1.toml"),
        "load-unreadable": lambda: sc.load("/proc/self/mem"),
        "from-dict-list": lambda: sc.from_dict([1, 2]),
        "from-dict-section-not-table": lambda: sc.from_dict({"run": 5}),
        "from-dict-bad-type": lambda: sc.from_dict({"run": {"duration": "long"}}),
        "duration-under-one-tick": lambda: paper.with_overrides({"run.duration": 1e-5}),
        "log-rate": lambda: paper.with_overrides({"run.log_rate_hz": 7}),
        "spec-empty": lambda: sweep.spec_from_dict({}),
        "spec-not-a-table": lambda: sweep.spec_from_dict([1]),
        "spec-file-empty": lambda: sweep.load_spec(world / "empty_spec.toml"),
        "spec-empty-axis": lambda: sweep.SweepSpec(grid={"uncertainty.dm": []}),
        "sweep-other-spec": lambda: sweep.run_sweep(
            sweep.SweepSpec(grid={"uncertainty.dm": [0.0]}), world / "other_sweep", resume=True
        ),
        "sweep-out-file": lambda: sweep.run_sweep(
            sweep.SweepSpec(grid={"uncertainty.dm": [0.0]}), world / "afile.txt"
        ),
        "log-empty": lambda: RunLog.load(world / "empty_log"),
        "log-truncated": lambda: RunLog.load(world / "cut_log" / "log.npz"),
        "log-no-log": lambda: RunLog.load(world / "nolog"),
        "writer-close-twice": lambda: writer.close(),
        "simulate-into-previous": lambda: simulate_to_directory(paper, world / P),
        "simulate-into-file": lambda: simulate_to_directory(paper, world / "afile.txt"),
        "design-overflow": lambda: design.design((1e308, 1e308, 1e308)),
        "video-path-dir": lambda: render.check_video_path(world / "nolog"),
    }


def test_python_api_errors_are_the_projects_own(world):
    before = tree_digest(world)
    cases = _api_cases(world)
    assert len(cases) >= 25
    for name, call in cases.items():
        with pytest.raises(DeltaArcError) as info:
            call()
        assert "\n" not in str(info.value), name
    assert tree_digest(world) == before
