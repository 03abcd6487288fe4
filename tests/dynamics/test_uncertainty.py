import math

import numpy as np
import pytest

from delta_arc.dynamics.uncertainty import StribeckFriction, Uncertainty
from delta_arc.errors import ConfigError, ShapeError

FRICTION = StribeckFriction()


def test_stribeck_friction_starts_at_static_and_tends_to_coulomb_plus_viscous():
    fn, ra = 15.0, 0.04
    assert FRICTION.torque(np.array([1e-9]), fn)[0] == pytest.approx(0.2 * fn * ra, rel=1e-6)
    fast = 5.0  # far above the Stribeck velocity 0.1 rad/s
    assert FRICTION.torque(np.array([fast]), fn)[0] == pytest.approx(
        0.1 * fn * ra + 2.0 * fast * ra
    )


def test_friction_is_odd_and_zero_at_rest():
    rates = np.array([-0.3, 0.0, 0.07])
    torque = FRICTION.torque(rates, 15.0)
    assert torque[1] == 0.0  # sgn(0) = 0
    np.testing.assert_allclose(FRICTION.torque(-rates, 15.0), -torque)


def test_paper_signals_at_known_times():
    unc = Uncertainty()
    assert unc.platform_mass_at(math.pi / 2) == pytest.approx(0.3 * 1.8)
    assert unc.normal_force_at(3 * math.pi / 2) == pytest.approx(15 * 0.2)
    np.testing.assert_allclose(unc.disturbance_at(0.0), [3.6, 7.2, 10.8])
    np.testing.assert_allclose(unc.disturbance_at(math.pi / 2), [0.4, 0.8, 1.2])


def test_nominal_keeps_nominal_parts_and_drops_the_variations():
    nominal = Uncertainty(phase_e=1.0).nominal()
    for t in (0.0, 0.7, 2.0):
        assert nominal.platform_mass_at(t) == 0.3
        assert nominal.normal_force_at(t) == 15.0
        np.testing.assert_allclose(nominal.disturbance_at(t), [2.0, 4.0, 6.0])


def test_switches_remove_friction_and_disturbance_entirely():
    unc = Uncertainty(friction_on=False, disturbance_on=False)
    np.testing.assert_array_equal(unc.joint_load(0.3, np.array([1.0, -1.0, 0.5])), np.zeros(3))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("dm", -0.1),
        ("dm", 1.0),
        ("dfn", -1.0),
        ("dfe", math.inf),
        ("platform_mass", 0.0),
        ("normal_force", -1.0),
    ],
)
def test_invalid_uncertainty_is_named(field, value):
    with pytest.raises(ConfigError, match=f"uncertainty.{field}="):
        Uncertainty(**{field: value})


def test_invalid_friction_constant_is_named():
    with pytest.raises(ConfigError, match="friction.stribeck_velocity="):
        StribeckFriction(stribeck_velocity=0.0)


def test_float_fast_path_equals_the_array_joint_load():
    unc = Uncertainty(phase_e=0.3, phase_n=1.1)
    rng = np.random.default_rng(0)
    for t in rng.uniform(0, 10, 20):
        rates = rng.normal(0, 0.3, 3)
        rates[0] = 0.0
        fast = unc.joint_load_floats(t, rates.tolist())
        np.testing.assert_allclose(fast, unc.joint_load(t, rates), rtol=1e-14)


def test_joint_load_of_the_wrong_number_of_rates_is_refused():
    with pytest.raises(ShapeError, match="rates"):
        Uncertainty().joint_load_floats(0.0, [1.0])
