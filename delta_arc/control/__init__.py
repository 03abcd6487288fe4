"""Controllers: one per module over the small base in `delta_arc.control.base`."""

from delta_arc.control.arc import ARC, ARCParameters
from delta_arc.control.base import Controller, Observation
from delta_arc.control.nominal import NominalControl
from delta_arc.control.pd import PDGravity

__all__ = ["ARC", "ARCParameters", "Controller", "NominalControl", "Observation", "PDGravity"]
