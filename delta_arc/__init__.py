"""delta_arc: a testbed for controlling a Delta parallel robot under uncertainty.

The public API, everything a user needs (see the README's "Python API" and ``docs/api.md``):

- scenarios: `load_scenario`, `scenario_from_dict`, `Scenario` (``with_overrides``);
- the robot and its models: `Robot` (any closed chain, `Robot.from_mjcf`), `DeltaRobot`,
  `DeltaGeometry`, `Plant` (+ `CompiledPlant`), `MujocoPlant`, `DeltaPlant`, `OdePlant`,
  `Uncertainty`,
  `NominalModel` (+ `CompiledNominal`), `LumpedNominal`, `PinocchioNominal`;
- controllers: `Controller` (Python), `KernelController` (compiled), `CompiledController`,
  `Observation` (read in kernels through `observation` / `obs_offset`), the built-ins `ARC`,
  `NominalControl`, `PDGravity`;
- trajectories: `Trajectory`, `JointTrajectory`, `Helix`, `PickAndPlace`, `FixedPoint`,
  `Waypoints`, `JointWaypoints`;
- running: `run` (-> `RunResult` with its `RunLog`), `build_controller`, `build_nominal`,
  `build_plant`, `build_trajectory`, `build_uncertainty`; `ControlCallback` (the controller in
  MuJoCo's control callback, inside your own ``mj_step`` loop or viewer);
- outputs: `simulate_to_directory` (summary, log, figures, recording, video), `Outputs`;
- errors: `DeltaArcError` and every subclass the library raises (`delta_arc.errors`).

Names load on first use, so ``import delta_arc`` (and the command line) stays fast.
"""

from __future__ import annotations

import importlib
import os
from typing import TYPE_CHECKING, Any

# Every matrix here is at most 21 x 21: multithreaded BLAS only adds overhead, and with a busy
# second core OpenBLAS's spinning threads make a control tick ~10x slower. Set before numpy
# loads BLAS; `delta_arc.run` also limits the pools at run time (threadpoolctl).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from delta_arc.errors import (  # noqa: E402
    CacheError,
    ConfigError,
    ConfigurationOutsideWorkspace,
    DeltaArcError,
    DependencyError,
    InputFileError,
    ModelError,
    NotConfirmed,
    OutputError,
    RecordingError,
    ResourceError,
    ShapeError,
    SimulationDiverged,
    SweepMismatch,
    UnassemblableConfiguration,
    UnknownNameError,
    UnreachablePath,
    UnreachablePoint,
)

__version__ = "0.2.0"

#: public name -> module that defines it
_LAZY = {
    "Scenario": "delta_arc.sim.scenario",
    "DeltaGeometry": "delta_arc.robot.geometry",
    "Robot": "delta_arc.robot.base",
    "DeltaRobot": "delta_arc.robot.delta",
    "DeltaPlant": "delta_arc.dynamics.plants.mujoco",
    "OdePlant": "delta_arc.dynamics.plants.ode",
    "Uncertainty": "delta_arc.dynamics.uncertainty_model",
    "NominalModel": "delta_arc.dynamics.nominal",
    "CompiledNominal": "delta_arc.dynamics.nominal",
    "DynamicsTerms": "delta_arc.dynamics.nominal",
    "LumpedNominal": "delta_arc.dynamics.nominal",
    "PinocchioNominal": "delta_arc.dynamics.nominal",
    "Controller": "delta_arc.control",
    "KernelController": "delta_arc.control",
    "CompiledController": "delta_arc.control",
    "BuildContext": "delta_arc.control",
    "observation": "delta_arc.control",
    "obs_offset": "delta_arc.control",
    "Plant": "delta_arc.dynamics.plants.base",
    "CompiledPlant": "delta_arc.dynamics.plants.base",
    "MujocoPlant": "delta_arc.dynamics.plants.mujoco",
    "Observation": "delta_arc.control",
    "ARC": "delta_arc.control",
    "ARCParameters": "delta_arc.control",
    "NominalControl": "delta_arc.control",
    "PDGravity": "delta_arc.control",
    "Trajectory": "delta_arc.trajectory",
    "JointTrajectory": "delta_arc.trajectory",
    "JointReference": "delta_arc.trajectory",
    "Helix": "delta_arc.trajectory",
    "PickAndPlace": "delta_arc.trajectory",
    "FixedPoint": "delta_arc.trajectory",
    "Waypoints": "delta_arc.trajectory",
    "JointWaypoints": "delta_arc.trajectory",
    "run": "delta_arc.sim.runner",
    "RunResult": "delta_arc.sim.runner",
    "build_controller": "delta_arc.sim.runner",
    "build_nominal": "delta_arc.sim.runner",
    "build_plant": "delta_arc.sim.runner",
    "build_trajectory": "delta_arc.sim.runner",
    "build_uncertainty": "delta_arc.sim.runner",
    "RunLog": "delta_arc.sim.runlog",
    "ControlCallback": "delta_arc.sim.callback",
    "simulate_to_directory": "delta_arc.outputs.run_dir",
    "Outputs": "delta_arc.outputs.run_dir",
}
_RENAMED = {"load_scenario": ("delta_arc.sim.scenario", "load"),
            "scenario_from_dict": ("delta_arc.sim.scenario", "from_dict")}  # fmt: skip

__all__ = [
    "ARC",
    "ARCParameters",
    "BuildContext",
    "CacheError",
    "CompiledController",
    "CompiledNominal",
    "CompiledPlant",
    "ConfigError",
    "ConfigurationOutsideWorkspace",
    "ControlCallback",
    "Controller",
    "DeltaArcError",
    "DeltaGeometry",
    "DeltaPlant",
    "DeltaRobot",
    "DependencyError",
    "DynamicsTerms",
    "FixedPoint",
    "Helix",
    "InputFileError",
    "JointReference",
    "JointTrajectory",
    "JointWaypoints",
    "KernelController",
    "LumpedNominal",
    "ModelError",
    "MujocoPlant",
    "NominalControl",
    "NominalModel",
    "NotConfirmed",
    "Observation",
    "OdePlant",
    "OutputError",
    "Outputs",
    "PDGravity",
    "PickAndPlace",
    "PinocchioNominal",
    "Plant",
    "RecordingError",
    "ResourceError",
    "Robot",
    "RunLog",
    "RunResult",
    "Scenario",
    "ShapeError",
    "SimulationDiverged",
    "SweepMismatch",
    "Trajectory",
    "UnassemblableConfiguration",
    "Uncertainty",
    "UnknownNameError",
    "UnreachablePath",
    "UnreachablePoint",
    "Waypoints",
    "__version__",
    "build_controller",
    "build_nominal",
    "build_plant",
    "build_trajectory",
    "build_uncertainty",
    "load_scenario",
    "obs_offset",
    "observation",
    "run",
    "scenario_from_dict",
    "simulate_to_directory",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    elif name in _RENAMED:
        module, attr = _RENAMED[name]
        value = getattr(importlib.import_module(module), attr)
    else:
        raise AttributeError(f"module 'delta_arc' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what type checkers and IDEs see
    from delta_arc.control import (
        ARC,
        ARCParameters,
        BuildContext,
        CompiledController,
        Controller,
        KernelController,
        NominalControl,
        Observation,
        PDGravity,
        obs_offset,
        observation,
    )
    from delta_arc.dynamics.nominal import (
        CompiledNominal,
        DynamicsTerms,
        LumpedNominal,
        NominalModel,
        PinocchioNominal,
    )
    from delta_arc.dynamics.plants.base import CompiledPlant, Plant
    from delta_arc.dynamics.plants.mujoco import DeltaPlant, MujocoPlant
    from delta_arc.dynamics.plants.ode import OdePlant
    from delta_arc.dynamics.uncertainty_model import Uncertainty
    from delta_arc.outputs.run_dir import Outputs, simulate_to_directory
    from delta_arc.robot.base import Robot
    from delta_arc.robot.delta import DeltaRobot
    from delta_arc.robot.geometry import DeltaGeometry
    from delta_arc.sim.runlog import RunLog
    from delta_arc.sim.runner import (
        RunResult,
        build_controller,
        build_nominal,
        build_plant,
        build_trajectory,
        build_uncertainty,
        run,
    )
    from delta_arc.sim.scenario import Scenario
    from delta_arc.sim.scenario import from_dict as scenario_from_dict
    from delta_arc.sim.scenario import load as load_scenario
    from delta_arc.trajectory import (
        FixedPoint,
        Helix,
        JointReference,
        JointTrajectory,
        JointWaypoints,
        PickAndPlace,
        Trajectory,
        Waypoints,
    )
