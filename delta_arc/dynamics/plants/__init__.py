"""The true plants: the `Plant` protocol and its engines (MuJoCo, the rigid ``ode`` reference).

A new engine is one module here implementing `Plant` (and, to run in the compiled loop,
`Plant.compiled`); ``docs/architecture.md`` says how a batched engine fits. Names load on first
use (the MuJoCo engine loads MuJoCo's library for compiled code); what a scenario checks
(`ODE_MODELS`, `whole_steps`) is defined here, so checking it loads no engine and no numba.
"""

from __future__ import annotations

import importlib
from typing import Any

from delta_arc.errors import ConfigError

#: The reduced models the ``ode`` plant integrates (``run.ode_model``).
ODE_MODELS = ("lumped", "pinocchio-lumped", "pinocchio-distributed")

_LAZY = {
    "CompiledPlant": "delta_arc.dynamics.plants.base",
    "Plant": "delta_arc.dynamics.plants.base",
    "DeltaPlant": "delta_arc.dynamics.plants.mujoco",
    "MujocoPlant": "delta_arc.dynamics.plants.mujoco",
    "OdePlant": "delta_arc.dynamics.plants.ode",
}

__all__ = sorted([*_LAZY, "ODE_MODELS", "whole_steps"])


def whole_steps(control_dt: float, physics_dt: float, rate_hz: float | None = None) -> int:
    """``control_dt / physics_dt`` as the whole number it must be (dm_control's rule).

    ``rate_hz`` is the control rate as the user gave it (for the message; 1 / control_dt).

    Raises:
        ConfigError: If the control period is not a whole number of physics steps.
    """
    ratio = control_dt / physics_dt
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        base = 1.0 / physics_dt
        choices = ", ".join(f"{base / k:g}" for k in (1, 2, 4, 5, 10) if base / k >= 1)
        raise ConfigError(
            "run.control_rate_hz",
            1.0 / control_dt if rate_hz is None else rate_hz,
            f"a rate whose period is a whole number of {physics_dt * 1e3:g} ms physics "
            f"steps (the ratio is {ratio:.4g})",
            f"e.g. {choices} Hz, or change run.physics_dt",
        )
    return n


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_LAZY[name]), name)
