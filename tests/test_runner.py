import numpy as np
import pytest

from delta_arc import runner
from delta_arc import scenario as sc
from delta_arc.errors import ConfigError
from delta_arc.plant import DeltaPlant
from delta_arc.trajectory import UnreachablePath

FAST = {"run.control_rate_hz": 4000.0, "run.physics_dt": 0.00025}


def paper(**overrides):
    return sc.load("paper").with_overrides({**FAST, **overrides})


def on_the_path(s):
    ref = runner.build_trajectory(s).joints(np.array([0.0]))
    return {"initial.delta": ref.delta[0].tolist(), "initial.delta_dot": ref.delta_dot[0].tolist()}


NO_VARIATION = {"uncertainty.dm": 0.0, "uncertainty.dfn": 0.0, "uncertainty.dfe": 0.0}


def test_runner_owns_the_clock_with_whole_physics_steps_per_tick():
    s = paper(**{"run.duration": 0.01, "run.physics_dt": 0.000125})
    result = runner.run(s, record_qpos=False)
    log = result.log
    assert log.meta["n_substeps"] == 2
    np.testing.assert_array_equal(log["t"], np.arange(40) * 0.00025)
    assert result.summary["final_time_s"] == pytest.approx(0.01)


def test_control_period_that_is_not_a_whole_number_of_physics_steps_is_refused():
    with pytest.raises(ConfigError, match="run.control_rate_hz=3000"):
        runner.run(paper(**{"run.control_rate_hz": 3000.0, "run.duration": 0.01}))


def test_path_leaving_the_workspace_is_refused_before_the_run():
    with pytest.raises(UnreachablePath, match=r"t=\d"):
        runner.run(paper(**{"trajectory.descent": 0.2, "run.duration": 2.0}))


def test_same_scenario_gives_bit_identical_logs():
    s = paper(**{"run.duration": 0.1})
    a, b = runner.run(s).log, runner.run(s).log
    for name in a.arrays:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_nominal_controller_with_matched_model_and_no_variation_tracks_closely():
    s = paper(
        **{
            "run.duration": 0.5,
            "run.plant": "mujoco-lumped",
            "controller.kind": "nominal",
            **NO_VARIATION,
        }
    )
    result = runner.run(s.with_overrides(on_the_path(s)), record_qpos=False)
    # Measured 1.9e-5 rad: only the loops' softness separates plant and nominal model.
    assert result.summary["max_joint_error_rad"] < 1e-4
    assert not result.summary["diverged"]


def test_nominal_controller_on_the_true_plant_sees_the_unknown_inertia():
    s = paper(**{"run.duration": 0.5, "controller.kind": "nominal", **NO_VARIATION})
    error = runner.run(s.with_overrides(on_the_path(s)), record_qpos=False).summary[
        "max_joint_error_rad"
    ]
    # The distributed rods' inertia is not in the lumped nominal model: measured 5.6e-4 rad.
    assert 1e-4 < error < 5e-3


def test_ode_and_mujoco_lumped_plants_agree_over_the_first_second():
    s = paper(**{"run.duration": 1.0})
    ode = runner.run(s.with_overrides({"run.plant": "ode"}), record_qpos=False).log
    mj = runner.run(s.with_overrides({"run.plant": "mujoco-lumped"}), record_qpos=False).log
    gap = np.abs(ode["delta"] - mj["delta"]).max(axis=1)
    # Measured: 6.7e-4 rad at t = 6.5 ms, in the violent first transient (the initial error is
    # 0.44 rad, torques ~25 N m), and 1.8e-5 rad after 0.5 s.
    assert gap.max() < 1.5e-3
    assert gap[ode["t"] > 0.5].max() < 1e-4
    np.testing.assert_allclose(mj["rho_hat"], ode["rho_hat"], rtol=0.02)


def test_too_low_a_control_rate_diverges_and_reports_time_and_reason():
    s = paper(**{"run.duration": 1.0, "run.control_rate_hz": 1000.0})
    result = runner.run(s)
    assert result.summary["diverged"] is True
    assert 0.0 < result.summary["diverged_at_s"] < 0.5
    reason = result.summary["divergence_reason"]
    assert "run.max_" in reason or "workspace" in reason  # names the limit it crossed
    assert result.divergence is not None and f"t={result.divergence.time:.4f}" in str(
        result.divergence
    )
    log = result.log
    assert 0 < log.size < 1000
    for name in ("delta", "tau", "rho_hat", "qpos"):
        assert np.all(np.isfinite(log[name])), name  # everything kept is a number


def test_callback_loop_matches_the_python_loop():
    s = paper(**{"run.duration": 0.1})
    a = runner.run(s, record_qpos=False).log
    b = runner.run(s.with_overrides({"run.loop": "callback"}), record_qpos=False).log
    assert a.size == b.size == 400
    # The callback sees a mass update one physics step later (MuJoCo has already built M
    # when mjcb_control fires): measured 4e-7 rad apart.
    np.testing.assert_allclose(a["delta"], b["delta"], atol=1e-5)


def test_interrupted_run_keeps_what_was_logged(monkeypatch):
    calls = {"n": 0}
    original = DeltaPlant.step

    def step(self, nstep=1):
        calls["n"] += 1
        if calls["n"] == 50:
            raise KeyboardInterrupt
        original(self, nstep)

    monkeypatch.setattr(DeltaPlant, "step", step)
    result = runner.run(paper(**{"run.duration": 0.1}))
    assert result.interrupted and result.log.size == 50
    assert result.summary["final_time_s"] == pytest.approx(50 * 0.00025)


def test_summary_has_every_documented_key():
    result = runner.run(paper(**{"run.duration": 0.05}), record_qpos=False)
    keys = set(runner.SUMMARY_KEYS)
    assert keys <= set(result.summary)
    assert result.summary["gamma"] == pytest.approx(6.7754, abs=1e-4)  # design for beta = (1, 1, 1)
