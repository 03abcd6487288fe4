import math

import numpy as np
import pytest

from delta_arc.control import ARC, ARCParameters, NominalControl, Observation, PDGravity
from delta_arc.dynamics.nominal import LumpedNominal
from delta_arc.dynamics.uncertainty import Uncertainty
from delta_arc.errors import ConfigError
from delta_arc.robot.geometry import HOME_DELTA

MODEL = LumpedNominal()
HOME = np.full(3, HOME_DELTA)


def observation(r=(0.0, 0.0, 0.0), r_dot=(0.0, 0.0, 0.0), t=0.0):
    d_d = HOME + np.array([0.01, -0.02, 0.03])
    d_d_dot = np.array([0.2, -0.1, 0.05])
    d_d_ddot = np.array([-0.3, 0.4, 0.1])
    return Observation(t, d_d + np.array(r), d_d_dot + np.array(r_dot), d_d, d_d_dot, d_d_ddot)


def test_on_the_reference_c1_is_the_nominal_inverse_dynamics_plus_nominal_loads():
    unc = Uncertainty()
    ctrl = NominalControl(MODEL, uncertainty=unc)
    o = observation()
    tau = ctrl.step(o, 1e-3)
    expected = MODEL.inverse_dynamics(
        o.delta_d, o.delta_d_dot, o.delta_d_ddot
    ) + unc.nominal().joint_load(0.0, o.delta_dot)
    np.testing.assert_allclose(tau, expected, rtol=1e-12)


def test_nominal_controller_ignores_the_uncertainty_bounds():
    o = observation(r=(0.01, 0, 0))
    a = NominalControl(MODEL, uncertainty=Uncertainty(dm=0.0, dfn=0.0, dfe=0.0)).step(o, 1e-3)
    b = NominalControl(MODEL, uncertainty=Uncertainty(dm=0.8, dfn=0.8, dfe=0.8)).step(o, 1e-3)
    np.testing.assert_array_equal(a, b)


def test_arc_adds_a_robust_term_opposing_the_sliding_variable():
    o = observation(r=(0.02, -0.01, 0.0), r_dot=(0.1, 0.0, -0.05))
    nominal = NominalControl(MODEL).step(o, 1e-3)
    arc = ARC(MODEL, ARCParameters(gamma=5.0, rho_hat0=0.5))
    tau = arc.step(o, 1e-3)
    s = (o.delta_dot - o.delta_d_dot) + 5.0 * (o.delta - o.delta_d)
    c3 = tau - nominal
    # C3 = -gamma Gamma^2 s: antiparallel to s, with Gamma = rho_hat0 g.
    np.testing.assert_allclose(np.cross(c3, s), 0.0, atol=1e-12)
    assert c3 @ s < 0
    np.testing.assert_allclose(
        np.linalg.norm(c3), 5.0 * arc.gamma_bound**2 * np.linalg.norm(s), rtol=1e-12
    )


def test_bound_factor_is_the_paper_gamma_form():
    o = observation(r=(0.02, -0.01, 0.0), r_dot=(0.1, 0.0, -0.05))
    arc = ARC(MODEL, ARCParameters(rho_hat0=0.3))
    arc.step(o, 1e-3)
    r = o.delta - o.delta_d
    r_dot = o.delta_dot - o.delta_d_dot
    g = np.linalg.norm(o.delta_d_ddot - 5 * r_dot) + np.linalg.norm(o.delta_d_dot - 5 * r) + 1.0
    assert arc.gamma_bound == pytest.approx(0.3 * g, rel=1e-12)


def test_adaptation_integrates_the_law_exactly_over_the_period():
    p = ARCParameters(rho_hat0=0.05)
    arc = ARC(MODEL, p)
    o = observation(r=(0.05, 0.0, 0.0))
    _, _, s, g = arc.parts(o)
    s_norm = math.sqrt(sum(x * x for x in s))
    assert s_norm * g > p.eps  # adapting
    drive, leak = p.v1 * s_norm * g, p.v2 * math.exp(-s_norm) + p.v3
    dt = 0.01
    arc.step(o, dt)
    expected = drive / leak + (0.05 - drive / leak) * math.exp(-leak * dt)
    assert arc.rho_hat_now == pytest.approx(expected, rel=1e-12)


def test_inside_the_dead_zone_rho_hat_only_leaks():
    p = ARCParameters(rho_hat0=0.5, eps=10.0)  # huge eps: always inside the dead zone
    arc = ARC(MODEL, p)
    o = observation(r=(0.01, 0.0, 0.0))
    _, _, s, _ = arc.parts(o)
    s_norm = math.sqrt(sum(x * x for x in s))
    arc.step(o, 0.1)
    leak = p.v2 * math.exp(-s_norm) + p.v3
    assert arc.rho_hat_now == pytest.approx(0.5 * math.exp(-leak * 0.1), rel=1e-12)


def test_leakage_exponent_sign_is_an_option():
    o = observation(r=(0.0, 0.0, 0.0))
    neg = ARC(MODEL, ARCParameters(rho_hat0=0.5, eps=10.0))
    pos = ARC(MODEL, ARCParameters(rho_hat0=0.5, eps=10.0, leakage_exponent="positive"))
    o = observation(r=(0.2, 0.0, 0.0))
    neg.step(o, 0.1)
    pos.step(o, 0.1)
    assert pos.rho_hat_now < neg.rho_hat_now  # exp(+|s|) leaks faster


def test_rho_hat_stays_positive_with_a_long_period():
    arc = ARC(MODEL, ARCParameters(rho_hat0=0.02, eps=10.0))
    for _ in range(50):
        arc.step(observation(), 1.0)
    assert arc.rho_hat_now > 0.0


def test_euler_integrator_is_an_option():
    o = observation(r=(0.05, 0.0, 0.0))
    exact = ARC(MODEL)
    euler = ARC(MODEL, ARCParameters(adaptation_integrator="euler"))
    exact.step(o, 1e-5)
    euler.step(o, 1e-5)
    assert euler.rho_hat_now == pytest.approx(exact.rho_hat_now, rel=1e-4)
    assert euler.rho_hat_now != exact.rho_hat_now


def test_reset_restores_the_initial_estimate():
    arc = ARC(MODEL)
    arc.step(observation(r=(0.1, 0.0, 0.0)), 0.01)
    assert arc.rho_hat_now != 0.02
    arc.reset()
    assert arc.rho_hat_now == 0.02


def test_the_torque_used_rho_hat_is_reported_and_the_estimate_advances():
    arc = ARC(MODEL, ARCParameters(rho_hat0=0.05))
    arc.step(observation(r=(0.05, 0.0, 0.0)), 0.01)
    assert arc.rho_hat == 0.05  # the estimate this torque used (what the log records)
    assert arc.rho_hat_now > 0.05  # adapted over the period


def test_a_non_positive_period_is_refused():
    with pytest.raises(ConfigError, match="dt=-1"):
        ARC(MODEL).step(observation(), -1)


def test_controllers_refuse_what_is_not_a_nominal_model():
    for cls in (ARC, NominalControl, PDGravity):
        with pytest.raises(ConfigError, match="NominalModel"):
            cls(None)


def test_a_negative_platform_mass_is_refused():
    with pytest.raises(ConfigError, match="platform_mass=-5"):
        LumpedNominal(platform_mass=-5)


def test_pd_with_gravity_compensation_holds_gravity_at_rest():
    o = Observation(0.0, HOME, np.zeros(3), HOME, np.zeros(3), np.zeros(3))
    tau = PDGravity(MODEL).step(o, 1e-3)
    np.testing.assert_allclose(tau, MODEL.gravity(HOME))
    o2 = o._replace(delta=HOME + 0.01)
    np.testing.assert_allclose(
        PDGravity(MODEL, kp=50.0).step(o2, 1e-3) - MODEL.gravity(HOME + 0.01), -0.5, rtol=1e-12
    )


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("gamma", 0.0),
        ("a", -1.0),
        ("v1", -0.1),
        ("rho_hat0", 0.0),
        ("dead_zone", "maybe"),
        ("leakage_exponent", "zero"),
    ],
)
def test_invalid_controller_parameter_is_named(field, value):
    with pytest.raises(ConfigError, match=f"controller.{field}="):
        ARCParameters(**{field: value})
