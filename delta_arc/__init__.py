"""delta_arc: adaptive robust control of a Delta robot under fuzzy uncertainty, as a testbed."""

import os

# Every matrix here is at most 21 x 21: multithreaded BLAS only adds overhead, and with a busy
# second core OpenBLAS's spinning threads make a control tick ~10x slower. Set before numpy
# loads BLAS; `delta_arc.runner.run` also limits the pools at run time (threadpoolctl).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from delta_arc.errors import DeltaArcError  # noqa: E402

__all__ = ["DeltaArcError", "__version__"]
__version__ = "0.1.0"
