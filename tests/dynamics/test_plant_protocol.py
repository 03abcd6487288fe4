"""The plant protocol: the built-in engines implement it, and a user's plant runs through it."""

import math

import numba
import numpy as np
import pytest

import delta_arc as da
from delta_arc.dynamics.plants import base
from delta_arc.errors import ConfigError

LIMITS = base.limits_array(100.0, 1e-3)


class Joints(da.Plant):
    """Three decoupled rigid joints (inertia J, viscous b), Euler-integrated: a toy engine."""

    def __init__(self, inertia=0.05, damping=0.1, dt=2.5e-4):
        self.uncertainty = da.Uncertainty.none(3)
        self.inertia, self.damping, self._dt = inertia, damping, dt
        self.geometry = da.DeltaGeometry()
        self.reset()

    n_actuated = 3
    nq = 3
    time = property(lambda self: self._t)
    physics_dt = property(lambda self: self._dt)
    q = property(lambda self: self._q.copy())
    q_dot = property(lambda self: self._v.copy())

    def reset(self, q=None, q_dot=None, time=0.0):
        self._q = np.full(3, 0.3322) if q is None else np.array(q, dtype=float)
        self._v = np.zeros(3) if q_dot is None else np.array(q_dot, dtype=float)
        self._t, self._tau = float(time), np.zeros(3)

    def set_control(self, tau):
        self._tau = np.array(tau, dtype=float)

    def step(self, n_steps=1):
        for _ in range(n_steps):
            self._v += self._dt * (self._tau - self.damping * self._v) / self.inertia
            self._q += self._dt * self._v
            self._t += self._dt

    def check_divergence(self, limits):
        if not base.is_finite(self._q, self._v):
            return base.STATUS_NONFINITE, math.nan
        speed = float(np.max(np.abs(self._v)))
        return (base.STATUS_SPEED, speed) if speed > limits[base.LIMIT_SPEED] else (0, 0.0)

    def record(self, t, part):
        part[base.LOG_END_EFFECTOR : base.LOG_END_EFFECTOR + 3] = self.geometry.forward_kinematics(
            self._q
        )
        part[base.LOG_CLOSURE] = 0.0
        part[base.LOG_PAYLOAD], part[base.LOG_NORMAL_FORCE] = 0.0, 0.0
        part[base.LOG_DISTURBANCE :] = 0.0

    def qpos(self):
        return self._q.copy()


@numba.njit(cache=True)
def pd_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    n = tau.shape[0]
    _, q, q_dot, q_d, q_d_dot, _ = da.observation(obs, n)
    for k in range(n):
        tau[k] = -params[0] * (q[k] - q_d[k]) - params[1] * (q_dot[k] - q_d_dot[k])


class PD(da.KernelController):
    name = "plain_pd"
    kernel = pd_step

    def kernel_params(self):
        return np.array([40.0, 2.0])


def test_a_users_plant_is_driven_through_the_protocol_alone():
    scenario = da.load_scenario("paper").with_overrides({"run.duration": 0.5})
    plant = Joints()
    result = da.run(scenario, controller=PD(None), plant=plant)
    s = result.summary
    assert s["loop"] == "python" and not s["diverged"], s["divergence_reason"]
    log = result.log
    np.testing.assert_array_equal(log["delta"][-1], log["qpos"][-1])  # the plant's own state
    assert np.max(np.abs(log.r[-100:])) < 0.05  # the PD follows the helix's joint path
    np.testing.assert_allclose(
        log["platform_pos"][-1], da.DeltaGeometry().forward_kinematics(log["delta"][-1])
    )
    assert plant.time == pytest.approx(0.5, abs=1e-9)


def test_a_plant_without_a_compiled_form_is_refused_by_the_compiled_loop_with_why():
    scenario = da.load_scenario("paper").with_overrides(
        {"run.duration": 0.01, "run.loop": "compiled"}
    )
    with pytest.raises(ConfigError, match="the Joints plant has no compiled form"):
        da.run(scenario, controller=PD(None), plant=Joints())


@pytest.mark.parametrize("plant", ["mujoco", "ode"])
def test_the_built_in_plants_implement_the_protocol(plant):
    scenario = da.load_scenario("paper").with_overrides({"run.plant": plant})
    p = da.build_plant(scenario, da.Uncertainty.off())
    assert isinstance(p, da.Plant) and p.n_actuated == 3
    p.reset(q=np.full(3, 0.4))
    np.testing.assert_allclose(p.q, 0.4, atol=1e-12)
    p.set_control(np.full(3, -0.9))
    steps = p.steps_per_period(scenario.run.control_dt)
    p.step(steps)
    assert p.time == pytest.approx(scenario.run.control_dt, rel=1e-12)
    assert p.check_divergence(LIMITS) == (0, 0.0)
    part = np.full(base.log_width(3), np.nan)
    p.record(p.time, part)
    assert np.isfinite(part).all() and p.qpos().shape == (p.nq,)
    assert (p.compiled() is None) == (plant == "ode")


def test_the_mujoco_plant_reports_a_speed_past_its_limit():
    p = da.DeltaPlant(uncertainty=da.Uncertainty.off())
    p.reset(delta=np.full(3, 0.4), delta_dot=np.array([5.0, 0.0, 0.0]))
    code, value = p.check_divergence(base.limits_array(1.0, 1e-3))
    assert code == base.STATUS_SPEED and value == pytest.approx(5.0)
    assert "joint speed 5 rad/s > run.max_joint_speed=1" in base.divergence_reason(
        code, value, base.limits_array(1.0, 1e-3)
    )
