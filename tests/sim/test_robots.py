"""Robots other than the Delta through the same loop: the five-bar scenario, its errors."""

import math

import numpy as np
import pytest

import delta_arc as da
from delta_arc.errors import ConfigError, ShapeError
from delta_arc.sim import runner

FIVE_BAR = "five_bar"


def five_bar(**overrides):
    return da.load_scenario(FIVE_BAR).with_overrides({"run.duration": 2.0, **overrides})


@pytest.mark.parametrize(
    ("overrides", "bound"),
    [
        ({}, 1e-3),  # computed torque (C1 + C2) on the Pinocchio-derived model
        ({"controller.kind": "pd", "controller.kp": 5.0, "controller.kd": 0.2}, 3e-2),
    ],
)
def test_five_bar_tracks_its_joint_path_in_the_compiled_loop(overrides, bound):
    result = da.run(five_bar(**overrides))
    s = result.summary
    assert s["loop"] == "compiled" and not s["diverged"], s["divergence_reason"]
    assert s["robot"] == "five_bar"
    assert s["max_joint_error_rad_after_1s"] < bound
    log = result.log
    assert log["delta"].shape == (2000, 2) and log["disturbance"].shape == (2000, 2)
    assert math.isnan(s["max_rho_hat"])  # neither controller reports ARC's signals
    # The end effector the plant logs is where the robot's forward kinematics puts it.
    k = 1500
    fk = da.Robot.from_mjcf("models/five_bar.xml", end_effector="end_effector").fk(log["delta"][k])
    assert np.linalg.norm(log["platform_pos"][k] - fk) < 1e-4
    assert s["max_loop_closure_error_m"] < 1e-6


@pytest.mark.parametrize(
    ("overrides", "bound"),
    [
        ({}, 1e-4),  # computed torque on the Pinocchio-derived model of the 6-UPS platform
        ({"controller.kind": "pd", "controller.kp": 3000.0, "controller.kd": 100.0}, 1e-3),
    ],
)
def test_stewart_platform_tracks_its_leg_path_in_the_compiled_loop(overrides, bound):
    scenario = da.load_scenario("stewart").with_overrides({"run.duration": 2.0, **overrides})
    s = da.run(scenario, keep_log=False).summary
    assert s["loop"] == "compiled" and not s["diverged"], s["divergence_reason"]
    assert s["robot"] == "stewart" and scenario.n_actuated == 6
    assert s["max_joint_error_rad_after_1s"] < bound  # metres: the legs are prismatic
    assert s["max_loop_closure_error_m"] < 1e-6


def test_five_bar_without_uncertainty_or_initial_starts_at_its_keyframe_at_rest():
    scenario = five_bar(**{"run.duration": 0.01})
    robot = scenario.mechanism()
    result = da.run(scenario)
    np.testing.assert_allclose(result.log["delta"][0], robot.home, atol=1e-12)
    np.testing.assert_array_equal(result.log["delta_dot"][0], 0.0)
    np.testing.assert_array_equal(result.log["disturbance"], 0.0)
    assert runner.build_uncertainty(scenario).n == 2


def test_arc_with_a_given_gamma_runs_on_the_five_bar_and_logs_its_signals():
    result = da.run(
        five_bar(
            **{
                "controller.kind": "arc",
                "controller.gamma": 1.0,
                "controller.a": 20.0,
                "controller.b": 2.0,
                "controller.d": 0.1,
            }
        )
    )
    s = result.summary
    assert not s["diverged"] and s["max_joint_error_rad_after_1s"] < 1e-3
    assert np.isfinite(result.log["rho_hat"]).all() and s["max_rho_hat"] > 0.0


def test_a_joint_csv_of_the_wrong_width_is_refused_with_the_row(tmp_path):
    path = tmp_path / "path.csv"
    path.write_text("0.0, 0.7, -0.7, 0.1\n1.0, 0.8, -0.8, 0.1\n")
    with pytest.raises(ConfigError, match=r"path.csv:1 has 4 columns.*rows of 3 numbers"):
        runner.build_trajectory(five_bar(**{"trajectory.file": str(path)}))


def test_a_task_path_the_robot_cannot_reach_is_refused_with_its_time(tmp_path):
    path = tmp_path / "task.csv"
    path.write_text("t, x, y, z\n0.0, 0.0, 0.0, -0.17\n1.0, 0.0, 0.0, -0.6\n")
    scenario = five_bar(**{"trajectory.space": "task", "trajectory.file": str(path)})
    with pytest.raises(da.UnreachablePoint, match=r"t=0\.\d+ s"):
        runner.build_trajectory(scenario)


def test_a_task_path_goes_through_the_robots_inverse_kinematics(tmp_path):
    path = tmp_path / "task.csv"
    path.write_text("t, x, y, z\n0.0, 0.0, 0.0, -0.17\n1.0, 0.02, 0.0, -0.19\n")
    scenario = five_bar(**{"trajectory.space": "task", "trajectory.file": str(path)})
    trajectory = runner.build_trajectory(scenario)
    ref = trajectory.reference(np.array([0.0, 0.5, 1.0]), scenario.mechanism())
    np.testing.assert_allclose(ref.p[-1], [0.02, 0.0, -0.19], atol=1e-6)


def test_a_model_built_for_another_robot_is_refused_before_running():
    delta_model = da.LumpedNominal(da.DeltaGeometry())
    with pytest.raises(ConfigError, match="a nominal model of 2 actuated joints"):
        da.run(five_bar(), controller=da.PDGravity(delta_model))


def test_an_initial_state_of_another_size_is_refused_before_running():
    with pytest.raises(ConfigError, match=r"initial\.delta.*2 numbers"):
        da.run(five_bar(**{"initial.delta": [0.7, -0.7, 0.0], "initial.delta_dot": [0, 0, 0]}))


def test_delta_only_choices_are_refused_on_another_robot():
    with pytest.raises(ConfigError, match="trajectory.kind"):
        runner.build_trajectory(five_bar(**{"trajectory.kind": "helix"}))
    with pytest.raises(ConfigError, match="run.plant"):
        da.run(five_bar(**{"run.plant": "ode"}))
    with pytest.raises(ConfigError, match="controller.nominal_model"):
        runner.build_nominal(five_bar(**{"controller.nominal_model": "lumped"}))


def test_an_observation_of_the_wrong_size_is_refused_by_a_python_step():
    model = runner.build_nominal(five_bar())
    controller = da.PDGravity(model, kp=1.0, kd=0.1)
    obs = da.Observation(0.0, np.zeros(2), np.zeros(2), np.zeros(3), np.zeros(2), np.zeros(2))
    with pytest.raises(ShapeError):
        controller.step(obs, 0.001)


def test_the_examples_sliding_mode_runs_on_the_five_bar_in_the_compiled_loop():
    from pathlib import Path

    from delta_arc.control import controller_class

    path = Path(__file__).resolve().parents[2] / "examples" / "sliding_mode.py"
    sliding_mode = controller_class(f"{path}:SlidingMode")
    scenario = five_bar()
    controller = sliding_mode(runner.build_nominal(scenario), lam=20.0, k=0.02, phi=0.5)
    s = da.run(scenario, controller=controller).summary
    assert s["loop"] == "compiled" and not s["diverged"], s["divergence_reason"]
    assert s["max_joint_error_rad_after_1s"] < 1e-3


def test_the_python_loop_agrees_with_the_compiled_loop_on_the_five_bar():
    # The Python loop evaluates Pinocchio itself, the compiled one its twin (equal to rounding):
    # the same plant kernels, the same stages, so the logs agree to rounding.
    compiled = da.run(five_bar(**{"run.duration": 0.3})).log
    python = da.run(five_bar(**{"run.duration": 0.3, "run.loop": "python"})).log
    assert python.meta["loop"] == "python" and compiled.meta["loop"] == "compiled"
    for name in ("delta", "delta_dot", "tau", "platform_pos", "qpos"):
        np.testing.assert_allclose(python[name], compiled[name], rtol=1e-9, atol=1e-9)
