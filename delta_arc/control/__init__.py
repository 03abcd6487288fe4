"""Controllers: the protocol (`Controller`, `KernelController`) and the built-ins.

Names load on first use: the built-ins' parameters (`delta_arc.control.parameters`) without
their compiled kernels, so a scenario checks a controller's table without loading numba.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from delta_arc.control.arc import ARC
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
    from delta_arc.control.nominal import NominalControl
    from delta_arc.control.parameters import ARCParameters, NominalParameters, PDParameters
    from delta_arc.control.pd import PDGravity
    from delta_arc.control.registry import BUILTIN_CONTROLLERS, controller_class

#: public name -> module that defines it
_LAZY = {
    "ARC": "delta_arc.control.arc",
    "OBS_FIELDS": "delta_arc.control.base",
    "BuildContext": "delta_arc.control.base",
    "CompiledController": "delta_arc.control.base",
    "Controller": "delta_arc.control.base",
    "KernelController": "delta_arc.control.base",
    "NoParameters": "delta_arc.control.base",
    "Observation": "delta_arc.control.base",
    "obs_offset": "delta_arc.control.base",
    "obs_size": "delta_arc.control.base",
    "observation": "delta_arc.control.base",
    "NominalControl": "delta_arc.control.nominal",
    "ARCParameters": "delta_arc.control.parameters",
    "NominalParameters": "delta_arc.control.parameters",
    "PDParameters": "delta_arc.control.parameters",
    "PDGravity": "delta_arc.control.pd",
    "BUILTIN_CONTROLLERS": "delta_arc.control.registry",
    "controller_class": "delta_arc.control.registry",
}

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


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)
