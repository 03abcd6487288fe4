"""How long a user waits: a warm run's whole process, a first run, the cache, the loop's speed.

Prints, in one command on this machine:

- **baseline**: ``python -c pass`` and ``python -c "import numpy, numba, mujoco"`` (what any run
  pays; on a loaded machine these grow too, which is how to read the rest);
- **warm run**: ``delta-arc simulate --duration 0.1 --no-figures --no-rrd --no-video`` as a
  whole process (wall and CPU seconds, fastest of ``--repeats``), after one run that warms the
  caches (with a per-user cache of its own, so no other process on the machine writes to it);
- **cache files added by a warm run**: numba's files (``*.nbi``, ``*.nbc``) under the package
  and every file of that per-user cache, before and after one more warm run, and the cache saves
  numba reports (``NUMBA_DEBUG_CACHE=1``);
- **first run in a fresh cache**: the same command on a copy of the package and its models in a
  temporary directory, with a temporary ``XDG_CACHE_HOME`` (so every kernel compiles, nothing
  is reused), the whole process (compiling included);
- **whole loop / bare physics** for the Pinocchio default and the closed form, and the
  summary's implied wall time against the whole-loop measurement (`bench_sim.measure`: the
  marginal of a ``--long`` minus a ``--short`` run against ``mj_step`` on the same path).

Usage:
    python scripts/bench_startup.py [--repeats 3] [--short 2] [--long 12] [--no-fresh] [--no-loop]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SIMULATE = ["simulate", "--duration", "0.1", "--no-figures", "--no-rrd", "--no-video", "--quiet"]


def timed(argv: list[str], env: dict[str, str] | None = None, cwd: Path | None = None):
    """Runs a process; returns (wall s, CPU s of the process, its stdout)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    out = subprocess.run(argv, env=env, cwd=cwd, capture_output=True, text=True, timeout=900)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed:\n{out.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stdout


def fastest(argv: list[str], repeats: int, **kwargs) -> tuple[float, float]:
    runs = [timed(argv, **kwargs)[:2] for _ in range(repeats)]
    return min(w for w, _ in runs), min(c for _, c in runs)


def cache_files(package: Path, caches: list[Path]) -> set[Path]:
    """Numba's files in the package's ``__pycache__`` and every file of the given caches."""
    found = set(package.rglob("*.nb[ic]"))
    return found | {p for root in caches if root.exists() for p in root.rglob("*") if p.is_file()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure (fastest kept)")
    parser.add_argument("--short", type=float, default=2.0, help="shorter run of the loop [s]")
    parser.add_argument("--long", type=float, default=12.0, help="longer run of the loop [s]")
    parser.add_argument("--no-fresh", action="store_true", help="skip the first-run figure")
    parser.add_argument("--no-loop", action="store_true", help="skip the whole-loop figures")
    args = parser.parse_args()
    python = sys.executable
    script = Path(python).with_name("delta-arc")  # the console script, as a user runs it
    cli = [str(script)] if script.exists() else [python, "-m", "delta_arc"]
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp_dir:
        tmp = Path(tmp_dir)
        out = [*SIMULATE, "--overwrite", "--out", str(tmp / "run")]
        print(f"load: {os.getloadavg()[0]:.1f} (1-minute average, {os.cpu_count()} CPUs)")
        wall, cpu = fastest([python, "-c", "pass"], args.repeats)
        print(f"baseline  python -c pass: {wall:.2f} s wall, {cpu:.2f} s CPU")
        wall, cpu = fastest([python, "-c", "import numpy, numba, mujoco"], args.repeats)
        print(f"baseline  import numpy, numba, mujoco: {wall:.2f} s wall, {cpu:.2f} s CPU")

        # A user cache of its own (warmed by a first run), so that no other process on the
        # machine adds files to the one counted; the package's own caches stay where they are.
        env = {**os.environ, "XDG_CACHE_HOME": str(tmp / "user-cache")}
        env.pop("NUMBA_CACHE_DIR", None)
        timed([*cli, *out], env=env)  # warms every cache this configuration uses
        wall, cpu = fastest([*cli, *out], args.repeats, env=env)
        print(f"warm      delta-arc {' '.join(SIMULATE[:-1])}: {wall:.2f} s wall, {cpu:.2f} s CPU")

        from delta_arc import _jit

        caches = [tmp / "user-cache"]
        before = cache_files(_jit.PACKAGE_DIR, caches)
        _, _, log = timed([*cli, *out], env={**env, "NUMBA_DEBUG_CACHE": "1"})
        added = cache_files(_jit.PACKAGE_DIR, caches) - before
        saves = [line for line in log.splitlines() if line.startswith("[cache] data saved")]
        print(f"cache     files added by a warm run: {len(added)}; numba cache saves: {len(saves)}")
        for path in sorted(added):
            print(f"            {path}")

        if not args.no_fresh:
            copy = tmp / "fresh"
            ignore = shutil.ignore_patterns("__pycache__")
            shutil.copytree(ROOT / "delta_arc", copy / "delta_arc", ignore=ignore)
            shutil.copytree(ROOT / "models", copy / "models")
            env = {**os.environ, "PYTHONPATH": str(copy), "XDG_CACHE_HOME": str(tmp / "cache")}
            env.pop("NUMBA_CACHE_DIR", None)
            wall, cpu, _ = timed([python, "-m", "delta_arc", *out], env=env, cwd=copy)
            print(f"fresh     first run, fresh cache: {wall:.1f} s wall, {cpu:.1f} s CPU")

    if args.no_loop:
        return
    sys.path.insert(0, str(ROOT / "scripts"))
    from bench_sim import measure

    import delta_arc as da

    base = da.load_scenario("paper")
    for nominal in (base.controller.nominal_model, "lumped"):
        s = base.with_overrides({"controller.nominal_model": nominal})
        f = measure(s, None, args.short, args.long, args.repeats)
        print(
            f"loop      ARC, {nominal}: whole loop / bare physics {f['bare'] / f['whole']:.3f} "
            f"(block only {f['bare'] / f['block']:.3f}); summary's wall time vs the whole loop "
            f"{f['summary'] / f['whole'] - 1:+.1%}"
        )


if __name__ == "__main__":
    main()
