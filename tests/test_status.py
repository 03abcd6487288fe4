"""Status codes: one reserved range per component, and a user's model read as its own."""

import numpy as np

import delta_arc as da
from delta_arc import status
from delta_arc.dynamics.plants import base as plants
from delta_arc.robot import kinematics
from delta_arc.sim import compiled_loop


def test_every_component_codes_within_its_own_range():
    assert kinematics.STATUS_UNASSEMBLABLE in status.KINEMATICS
    assert kinematics.STATUS_SERIAL + 2 in status.KINEMATICS
    assert kinematics.STATUS_PARALLEL in status.KINEMATICS
    for code in (plants.STATUS_NONFINITE, plants.STATUS_SPEED, plants.STATUS_CLOSURE):
        assert status.component(code) == "plant"
    assert status.component(compiled_loop.STATUS_TORQUE) == "loop"
    ranges = sorted(status.RANGES.values(), key=lambda r: r.start)
    assert all(a.stop <= b.start for a, b in zip(ranges, ranges[1:], strict=False))


class UserModel(da.NominalModel):
    """A user's model on the Delta's geometry (it never evaluates here)."""

    def __init__(self):
        self.geometry = da.DeltaGeometry()
        self.platform_mass = 0.3

    @property
    def name(self):
        return "mine"


def test_a_user_models_code_is_reported_as_its_own_not_as_kinematics():
    delta = np.full(3, 0.3)
    error = UserModel().status_error(status.USER_MODEL.start + 1, delta)
    assert "nominal model 'mine' returned status 1001" in error.reason
    assert "user model range" in error.reason
    kinematic = UserModel().status_error(kinematics.STATUS_PARALLEL, delta)
    assert "parallel singularity" in kinematic.reason
