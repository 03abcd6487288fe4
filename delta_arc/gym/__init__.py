"""A Gymnasium environment on the scenario's loop: ``DeltaArcTrack-v0``, registered on import.

``import delta_arc.gym`` then ``gymnasium.make("DeltaArcTrack-v0", scenario="paper",
action="residual", action_period_ticks=8)``; see `DeltaArcTrackEnv` and ``docs/gym.md``.
Needs the ``[gym]`` extra (``pip install 'delta_arc[gym]'``).
"""

from __future__ import annotations

from delta_arc.errors import DependencyError

try:
    import gymnasium
except ImportError:  # pragma: no cover - depends on the environment
    raise DependencyError(
        "delta_arc.gym needs gymnasium: pip install 'delta_arc[gym]' (gymnasium>=1.0)"
    ) from None

from delta_arc.gym.env import DeltaArcTrackEnv  # noqa: E402
from delta_arc.gym.held import HeldAction, PythonResidual  # noqa: E402

ENV_ID = "DeltaArcTrack-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="delta_arc.gym.env:DeltaArcTrackEnv")

__all__ = ["ENV_ID", "DeltaArcTrackEnv", "HeldAction", "PythonResidual"]
