"""Kept for imports written before `delta_arc.dynamics.plants`: the ode plant is there."""

from delta_arc.dynamics.plants.ode import ODE_MODELS, OdePlant, ode_model

__all__ = ["ODE_MODELS", "OdePlant", "ode_model"]
