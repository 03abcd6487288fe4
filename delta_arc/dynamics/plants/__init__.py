"""The true plants: the `Plant` protocol and its engines (MuJoCo, the rigid ``ode`` reference).

A new engine is one module here implementing `Plant` (and, to run in the compiled loop,
`Plant.compiled`); ``docs/architecture.md`` says how a batched engine fits. Names load on first
use (the MuJoCo engine loads MuJoCo's library for compiled code).
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "CompiledPlant": "delta_arc.dynamics.plants.base",
    "Plant": "delta_arc.dynamics.plants.base",
    "DeltaPlant": "delta_arc.dynamics.plants.mujoco",
    "MujocoPlant": "delta_arc.dynamics.plants.mujoco",
    "OdePlant": "delta_arc.dynamics.plants.ode",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)
