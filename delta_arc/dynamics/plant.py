"""Kept for imports written before `delta_arc.dynamics.plants`: the MuJoCo plant is there."""

from delta_arc.dynamics.plants.mujoco import DeltaPlant, MujocoPlant, closure_error

__all__ = ["DeltaPlant", "MujocoPlant", "closure_error"]
