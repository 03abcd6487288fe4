"""delta_arc: adaptive robust control of a Delta robot under fuzzy uncertainty, as a testbed."""

import os

# Every matrix here is at most 21 x 21: multithreaded BLAS only adds overhead, and with a busy
# second core OpenBLAS's spinning threads make a control tick ~10x slower. Set before numpy
# loads BLAS; `delta_arc.runner.run` also limits the pools at run time (threadpoolctl).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

# numba caches the compiled kernels (delta_arc/kernels.py) next to their source, else under the
# home directory, and refuses to import them when neither is writable (read-only installs,
# some containers): fall back to the temporary directory there.
if "NUMBA_CACHE_DIR" not in os.environ and not os.access(os.path.dirname(__file__), os.W_OK):
    import tempfile

    os.environ["NUMBA_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), "delta_arc-numba-cache")

from delta_arc.errors import DeltaArcError  # noqa: E402

__all__ = ["DeltaArcError", "__version__"]
__version__ = "0.1.0"
