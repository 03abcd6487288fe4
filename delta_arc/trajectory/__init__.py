"""Desired motions: the protocol (`Trajectory`, `JointTrajectory`) and the built-in paths."""

from delta_arc.trajectory.base import JointReference, JointTrajectory, Trajectory, UnreachablePath
from delta_arc.trajectory.fixed_point import FixedPoint
from delta_arc.trajectory.helix import Helix
from delta_arc.trajectory.joint_waypoints import JointWaypoints, task_waypoints_in_joints
from delta_arc.trajectory.pick_and_place import PickAndPlace
from delta_arc.trajectory.waypoints import Waypoints

#: The built-in Cartesian paths by scenario ``trajectory.kind``.
TRAJECTORIES = {
    "helix": Helix,
    "pick_and_place": PickAndPlace,
    "fixed_point": FixedPoint,
    "waypoints": Waypoints,
}

__all__ = [
    "TRAJECTORIES",
    "FixedPoint",
    "Helix",
    "JointReference",
    "JointTrajectory",
    "JointWaypoints",
    "PickAndPlace",
    "Trajectory",
    "UnreachablePath",
    "Waypoints",
    "task_waypoints_in_joints",
]
