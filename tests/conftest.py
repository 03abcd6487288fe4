"""The test session: the compiled kernels are shared by every worker, compiled once up front.

The suite runs on a worker per core (pytest-xdist, ``addopts`` in pyproject.toml). Every
compiled kernel, the composed loop included, is cached on disk and loaded by every later process
(`delta_arc._jit`), so the workers and the command lines the tests start share them. On a fresh
clone nothing is cached yet: without a warm-up, each worker (and the first command line of a
test that starts one) would compile the same kernels at the same time, and a subprocess with a
timeout could run out of it while compiling. So the controlling process runs one short paper
run before the workers run a test: it compiles (or, when cached, loads in about a second) the
kernels of the default loop. It runs in a thread while the workers start and collect the tests
(several seconds each, nothing compiled), and the first test is handed out once it is done.
"""

from __future__ import annotations

import os
import threading

import pytest

# Headless offscreen rendering in every worker, whatever imports mujoco first. MuJoCo picks its
# GL backend once, when first imported (delta_arc/outputs/render.py): a test module imported
# during collection that imports mujoco (through delta_arc.sim, say) before one that sets
# MUJOCO_GL left a worker with GLFW and no display, and an in-process Renderer failed there
# (the five-bar's frame, when only tests/sim, tests/cli and tests/outputs ran). This conftest
# is imported before any test module, in the controlling process and in each worker.
os.environ.setdefault("MUJOCO_GL", "egl")

_WARM_UP: dict[str, object] = {}


def _package_bytecode() -> None:
    """Compiles the package's modules to bytecode once, when imports are told not to write it.

    With PYTHONDONTWRITEBYTECODE set (as in many CI images), every process that imports
    delta_arc would compile its seventy-odd modules from source again: each worker, and each of
    the command lines and pool workers the tests start, about a quarter of a CPU-second apiece.
    The variable only stops imports from writing; they still read bytecode that is there. So the
    controlling process writes the package's own bytecode into its ``__pycache__`` (where an
    import would put it without the variable), once, before any worker starts. Nothing is
    written beside a test's or a user's files.
    """
    import compileall
    import sys
    from pathlib import Path

    if sys.dont_write_bytecode:
        package = Path(__file__).resolve().parents[1] / "delta_arc"
        compileall.compile_dir(package, quiet=2, workers=1)


def pytest_configure(config: pytest.Config) -> None:
    distributed = getattr(config.option, "dist", "no") != "no" and getattr(config.option, "tx", [])
    if hasattr(config, "workerinput") or not distributed or config.option.collectonly:
        return
    _package_bytecode()

    def warm_up() -> None:
        try:
            import delta_arc as da
            from delta_arc import _jit

            # The nominal model's kernel compiles in a child on the other core, as a first run
            # does on an idle machine, though the workers collecting keep both cores busy now:
            # they are done long before the compile, which would then run on one core alone.
            # (This process runs no test; the workers keep the package's own decision.)
            _jit._spare_cores = lambda window_s=0.1: float(os.cpu_count() or 1)
            da.run(da.load_scenario("paper").with_overrides({"run.duration": 0.0025}))
        except BaseException as exc:  # raised again in the main thread, before any test
            _WARM_UP["error"] = exc

    _WARM_UP["thread"] = thread = threading.Thread(target=warm_up, name="warm-up", daemon=True)
    thread.start()


#: The test files that take longest (seconds, their tests' durations summed, in a full run of
#: the suite on a 2-core machine with the kernels cached), heaviest first, down to 4 s. Each
#: worker runs whole files (``--dist loadfile``) in the order collected, so these go first and
#: the two workers end together, instead of one running a long file alone at the end (unlisted,
#: test_examples.py and test_notebook.py came last and left the other worker idle for 7 s).
_LONGEST_FIRST = (
    "tests/cli/test_cli_faults.py",  # 49
    "tests/test_jit.py",  # 23: compiles in fresh processes
    "tests/studies/test_robustness.py",  # 22
    "tests/studies/test_sweep.py",  # 18
    "tests/outputs/test_viewer.py",  # 18
    "tests/dynamics/test_fidelity.py",  # 17
    "tests/studies/test_reproduce.py",  # 14
    "tests/outputs/test_render.py",  # 12
    "tests/outputs/test_recording.py",  # 12
    "tests/sim/test_runner.py",  # 12
    "tests/outputs/test_interact.py",  # 8
    "tests/test_readme.py",  # 8
    "tests/cli/test_cli_bad_inputs.py",  # 7
    "tests/sim/test_paper_unchanged.py",  # 6
    "tests/cli/test_cli_simulate.py",  # 6
    "tests/studies/test_compare.py",  # 6
    "tests/test_examples.py",  # 5
    "tests/sim/test_callback.py",  # 5
    "tests/studies/test_sweep_plugins.py",  # 5
    "tests/test_notebook.py",  # 4
    "tests/outputs/test_run_dir.py",  # 4
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Puts the files of `_LONGEST_FIRST` first, in that order; the rest keep theirs."""
    rank = {name: i for i, name in enumerate(_LONGEST_FIRST)}
    late = len(rank)
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], late))  # stable


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_node_collection_finished(node, ids) -> None:
    """Holds the scheduling of the first tests until the warm-up has compiled the kernels."""
    thread = _WARM_UP.get("thread")
    if isinstance(thread, threading.Thread):
        thread.join()
    if "error" in _WARM_UP:
        raise _WARM_UP.pop("error")  # type: ignore[misc]


# --- the command line in this process ------------------------------------------------------------

#: The warning filters of a fresh interpreter started without -W or PYTHONWARNINGS.
_FRESH_WARNING_FILTERS = (
    ("default", DeprecationWarning, "__main__"),
    ("ignore", DeprecationWarning, ""),
    ("ignore", PendingDeprecationWarning, ""),
    ("ignore", ImportWarning, ""),
    ("ignore", ResourceWarning, ""),
)


def run_cli_in_process(argv, cwd, env=None, timeout=None):
    """``python -m delta_arc ARGV`` run by this process: a CompletedProcess as subprocess.run's.

    For the tests whose subject is what a command does and says, not the process boundary
    (signals, pipes, closed streams, what a fresh interpreter loads stay subprocesses). What a
    separate process would show is kept: the working directory, the environment (``None``
    values unset), stdin on /dev/null, stdout and stderr captured at the file descriptors (what
    a C library prints too), the warnings a fresh interpreter prints, a traceback and status 1
    for an exception that escapes ``main``, SystemExit's status, and no bytecode written next to
    the user's files with PYTHONDONTWRITEBYTECODE. The user modules a command imports from its
    directory are forgotten afterwards, as they die with a process. ``timeout`` is accepted
    for the call sites shared with subprocess.run and not enforced.
    """
    import io
    import os
    import subprocess
    import sys
    import tempfile
    import traceback
    import warnings

    from delta_arc.cli import main

    env = dict(env or {})
    cwd = os.fspath(cwd)
    saved_env = {key: os.environ.get(key) for key in env}
    saved_cwd, saved_bytecode = os.getcwd(), sys.dont_write_bytecode
    saved_streams = sys.stdin, sys.stdout, sys.stderr
    modules = set(sys.modules)
    sys.stdout.flush()
    sys.stderr.flush()
    saved_fds = [os.dup(fd) for fd in (0, 1, 2)]
    status = None
    with tempfile.TemporaryFile() as out_file, tempfile.TemporaryFile() as err_file:
        devnull = os.open(os.devnull, os.O_RDONLY)
        try:
            for key, value in env.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
            sys.dont_write_bytecode = saved_bytecode or bool(env.get("PYTHONDONTWRITEBYTECODE"))
            os.chdir(cwd)
            os.dup2(devnull, 0)
            os.dup2(out_file.fileno(), 1)
            os.dup2(err_file.fileno(), 2)
            sys.stdin = open(os.devnull)  # noqa: SIM115 (closed in finally)
            sys.stdout = io.TextIOWrapper(os.fdopen(os.dup(1), "wb"), line_buffering=True)
            sys.stderr = io.TextIOWrapper(os.fdopen(os.dup(2), "wb"), line_buffering=True)
            with warnings.catch_warnings(record=True) as caught:
                warnings.resetwarnings()
                for action, category, module in _FRESH_WARNING_FILTERS:
                    warnings.filterwarnings(action, category=category, module=module, append=True)
                try:
                    status = main([str(a) for a in argv])
                except SystemExit as exc:
                    code = exc.code
                    if code is None or isinstance(code, int):
                        status = code or 0
                    else:
                        print(code, file=sys.stderr)
                        status = 1
                except BaseException:
                    traceback.print_exc()
                    status = 1
                for w in caught:
                    sys.stderr.write(
                        warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line)
                    )
        finally:
            for stream in (sys.stdin, sys.stdout, sys.stderr):
                if stream not in saved_streams:
                    try:
                        stream.close()
                    except (OSError, ValueError):
                        pass
            sys.stdin, sys.stdout, sys.stderr = saved_streams
            for fd, saved in zip((0, 1, 2), saved_fds, strict=True):
                os.dup2(saved, fd)
                os.close(saved)
            os.close(devnull)
            os.chdir(saved_cwd)
            sys.dont_write_bytecode = saved_bytecode
            for key, value in saved_env.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
            for name in set(sys.modules) - modules:
                where = getattr(sys.modules[name], "__file__", None) or ""
                if where.startswith(cwd) or "delta_arc_user_" in name:
                    del sys.modules[name]
        out_file.seek(0)
        err_file.seek(0)
        stdout = out_file.read().decode(errors="replace")
        stderr = err_file.read().decode(errors="replace")
    return subprocess.CompletedProcess(["delta-arc", *map(str, argv)], status, stdout, stderr)


@pytest.fixture(scope="session")
def cli_in_process():
    """`run_cli_in_process`, for tests of any scope."""
    return run_cli_in_process
