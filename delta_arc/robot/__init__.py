"""What the robot is: the `Robot` protocol for any closed chain, and the Delta (`DeltaRobot`)."""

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
from delta_arc.robot.kinematics import ScalarKinematics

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
