"""delta_arc: adaptive robust control of a Delta robot under fuzzy uncertainty, as a testbed."""

from delta_arc.errors import DeltaArcError

__all__ = ["DeltaArcError", "__version__"]
__version__ = "0.1.0"
