"""Controllers: the protocol (`Controller`, `KernelController`) and the built-ins."""

from delta_arc.control.arc import ARC, ARCParameters
from delta_arc.control.base import (
    OBS_FIELDS,
    BuildContext,
    CompiledController,
    Controller,
    KernelController,
    NoParameters,
    Observation,
    obs_offset,
    obs_size,
    observation,
)
from delta_arc.control.nominal import NominalControl, NominalParameters
from delta_arc.control.pd import PDGravity, PDParameters
from delta_arc.control.registry import BUILTIN_CONTROLLERS, controller_class

__all__ = [
    "ARC",
    "BUILTIN_CONTROLLERS",
    "OBS_FIELDS",
    "ARCParameters",
    "BuildContext",
    "CompiledController",
    "Controller",
    "KernelController",
    "NoParameters",
    "NominalControl",
    "NominalParameters",
    "Observation",
    "PDGravity",
    "PDParameters",
    "controller_class",
    "obs_offset",
    "obs_size",
    "observation",
]
