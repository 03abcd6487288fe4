"""What the robot is: the `Robot` protocol for any closed chain, and the Delta (`DeltaRobot`).

`ScalarKinematics` (compiled kernels) loads on first use, so the geometry (and a scenario, and
the command line) does not load numba.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from delta_arc.robot import loading, mjcf
from delta_arc.robot.base import Robot
from delta_arc.robot.delta import DeltaRobot
from delta_arc.robot.geometry import (
    ARM_AZIMUTHS,
    ARM_ROTATIONS,
    GRAVITY,
    HOME_DELTA,
    DeltaGeometry,
)

if TYPE_CHECKING:
    from delta_arc.robot.kinematics import ScalarKinematics

#: public name -> module that defines it (loaded on first use)
_LAZY = {"ScalarKinematics": "delta_arc.robot.kinematics"}

__all__ = [
    "ARM_AZIMUTHS",
    "ARM_ROTATIONS",
    "GRAVITY",
    "HOME_DELTA",
    "DeltaGeometry",
    "DeltaRobot",
    "Robot",
    "ScalarKinematics",
    "loading",
    "mjcf",
]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)
