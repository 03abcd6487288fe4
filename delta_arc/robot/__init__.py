"""What the robot is: its dimensions (`DeltaGeometry`), closed-form kinematics and its MJCF."""

from delta_arc.robot import mjcf
from delta_arc.robot.geometry import (
    ARM_AZIMUTHS,
    ARM_ROTATIONS,
    GRAVITY,
    HOME_DELTA,
    DeltaGeometry,
)
from delta_arc.robot.kinematics import ScalarKinematics

__all__ = [
    "ARM_AZIMUTHS",
    "ARM_ROTATIONS",
    "GRAVITY",
    "HOME_DELTA",
    "DeltaGeometry",
    "ScalarKinematics",
    "mjcf",
]
