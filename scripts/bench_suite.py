"""The README's two quick-start commands in a fresh clone, as a new user runs them, timed.

Clones this repository's ``HEAD`` (committed work only) into a temporary directory and runs the
README's quick-start commands there as they are written, with a fresh ``XDG_CACHE_HOME``: a new
virtual environment, no compiled kernel, no cache (pip's own download cache is the one thing
reused, as on any machine that installed these packages before). Prints:

- the machine's **load** and the speed of **bare physics** (``mj_step`` alone on the Delta, in
  us per tick, before and after: a quiet 2-core machine here reads about 23; more means the
  machine was busy, which is how to read the rest);
- **command 1** (the main job: install, then the paper scenario with its summary, recording and
  video): its whole wall time and the phases of the run's ``summary.json`` ``timing``;
- **command 2** (install the test extras, then the test suite): its whole wall time and the time
  pytest reports for the suite alone, with its pass / fail line.

``--cold`` skips command 1: the suite then compiles every kernel itself, as CI runs it on a clean
clone. ``--env NAME=VALUE`` sets a variable for both commands (``NUMBA_CPU_NAME=generic`` emulates
another CPU).

Usage:
    python scripts/bench_suite.py [--cold] [--env NAME=VALUE ...] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def quick_start_commands(readme: str) -> list[str]:
    """The README's quick-start commands (the first ``bash`` block of "## Quick start")."""
    section = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```bash\n(.*?)```", section, re.S)
    if block is None:
        raise SystemExit("bench_suite: the README's quick start has no bash block")
    return [line for line in block.group(1).splitlines() if line.strip()]


def bare_us_per_tick() -> float:
    """``mj_step`` alone on the Delta at the paper's rates, us per control tick (2 steps)."""
    if str(ROOT / "scripts") not in sys.path:
        sys.path.insert(0, str(ROOT / "scripts"))
    from bench_sim import constant_torque_steps_per_second

    return 2e6 / constant_torque_steps_per_second(1 / 8000, seconds=1.0)


def run_command(command: str, cwd: Path, env: dict[str, str], log: Path) -> tuple[float, int]:
    """Runs one shell command line; returns (wall s, exit status); its output goes to ``log``."""
    start = time.perf_counter()
    with open(log, "w") as out:
        status = subprocess.run(
            ["bash", "-c", command], cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT
        ).returncode
    return time.perf_counter() - start, status


def fresh_env(cache: Path, extra: list[str]) -> dict[str, str]:
    """This process's environment for a new user: no virtual environment, a fresh cache."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    path = env.get("PATH", "").split(os.pathsep)
    venv_bin = str(Path(sys.prefix) / "bin") if sys.prefix != sys.base_prefix else None
    env["PATH"] = os.pathsep.join(p for p in path if p != venv_bin)
    env["XDG_CACHE_HOME"] = str(cache)
    for item in extra:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise SystemExit(f"bench_suite: --env {item!r} is not NAME=VALUE")
        env[name] = value
    return env


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cold", action="store_true", help="the suite alone, no main job first")
    parser.add_argument("--env", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--keep", type=Path, help="clone there and keep it (must not exist)")
    args = parser.parse_args()
    if args.keep is not None and args.keep.exists():
        raise SystemExit(f"bench_suite: --keep {args.keep} exists; name a new directory")
    base = args.keep or Path(tempfile.mkdtemp(prefix="bench_suite_"))
    clone, cache = base / "clone", base / "cache"
    keep = args.keep is not None
    try:
        head = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, check=True,
        ).stdout.strip()  # fmt: skip
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        env = fresh_env(cache, args.env)
        commands = quick_start_commands((clone / "README.md").read_text())
        if len(commands) != 2:
            raise SystemExit(f"bench_suite: the quick start has {len(commands)} commands, not 2")
        shown = " ".join(args.env) or "no extra variables"
        print(f"clone of {head} in {clone} ({shown})")
        print(f"load: {os.getloadavg()[0]:.1f} (1-minute average, {os.cpu_count()} CPUs)")
        print(f"bare physics before: {bare_us_per_tick():.1f} us per tick")
        if not args.cold:
            wall, status = run_command(commands[0], clone, env, base / "command1.log")
            print(f"command 1: {wall:.0f} s, exit {status}  ({commands[0]})")
            if status != 0:
                keep = True
                raise SystemExit(f"bench_suite: command 1 failed; its output: {base}/command1.log")
            summary = json.loads((clone / "runs" / "paper" / "summary.json").read_text())
            timing = summary.get("timing", {})
            parts = ", ".join(f"{k.removesuffix('_s')} {v:.1f} s" for k, v in timing.items())
            print(f"  timing: {parts}")
            speed = f"{summary['wall_time_s']:.2f} s, {summary['realtime_factor']:.1f} x real time"
            print(f"  simulate phase (wall_time_s): {speed}")
            print(f"  rms_joint_error_rad_after_1s: {summary['rms_joint_error_rad_after_1s']!r}")
        wall, status = run_command(commands[1], clone, env, base / "command2.log")
        lines = (base / "command2.log").read_text().splitlines()
        result = next((line for line in reversed(lines) if re.search(r" in [\d.]+s", line)), "")
        print(f"command 2: {wall:.0f} s, exit {status}  ({commands[1]})")
        print(f"  pytest: {result.strip('= ') or 'no result line (see command2.log)'}")
        print(f"bare physics after: {bare_us_per_tick():.1f} us per tick")
        if status != 0:
            keep = True
            raise SystemExit(f"bench_suite: command 2 failed; its output: {base}/command2.log")
    finally:
        if not keep:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
