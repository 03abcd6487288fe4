"""The test session: the compiled kernels are shared by every worker, compiled once up front.

The suite runs on a worker per core (pytest-xdist, ``addopts`` in pyproject.toml). Every
compiled kernel, the composed loop included, is cached on disk and loaded by every later process
(`delta_arc._jit`), so the workers and the command lines the tests start share them. On a fresh
clone nothing is cached yet: without a warm-up, each worker (and the first command line of a
test that starts one) would compile the same kernels at the same time, and a subprocess with a
timeout could run out of it while compiling. So the controlling process runs one short paper
run before the workers start: it compiles (or, when cached, loads in about a second) the
kernels of the default loop.
"""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    distributed = getattr(config.option, "dist", "no") != "no" and getattr(config.option, "tx", [])
    if hasattr(config, "workerinput") or not distributed or config.option.collectonly:
        return
    import delta_arc as da

    da.run(da.load_scenario("paper").with_overrides({"run.duration": 0.0025}))
