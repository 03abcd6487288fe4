import dataclasses
import json
import math

import numba
import numpy as np
import pytest

from delta_arc.control import Controller, KernelController
from delta_arc.errors import ConfigError
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc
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
    # Measured 1.7e-5 rad (1.9e-5 with the softer loops before issue 12).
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
    # Measured: 2.5e-4 rad at t = 7.5 ms, in the violent first transient (the initial error is
    # 0.44 rad, torques ~25 N m), and 3.8e-5 rad after 0.5 s (6.7e-4 and 1.8e-5 with the softer
    # loops before issue 12).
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


def test_the_removed_callback_loop_is_refused_with_the_valid_loops():
    with pytest.raises(ConfigError, match="run.loop='callback'.*auto"):
        paper(**{"run.loop": "callback"})


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_interrupted_run_keeps_what_was_logged(loop):
    def progress(phase, done, total):
        if phase == "simulate" and done >= runner.BLOCK_TICKS:
            raise KeyboardInterrupt  # Ctrl-C after the first block

    result = runner.run(paper(**{"run.duration": 1.0, "run.loop": loop}), progress=progress)
    assert result.summary["loop"] == loop
    n = runner.BLOCK_TICKS
    assert result.interrupted and result.log.size == n
    assert result.summary["final_time_s"] == pytest.approx(n * 0.00025)
    assert np.all(result.log["qpos"].any(axis=1))  # every kept row is filled in
    assert np.all(result.log["platform_mass"] > 0)


# --- the compiled loop ---------------------------------------------------------------------------

# The default physics step (uncertainty applied between the two steps) and the closed-form
# model, whose kernel both loops run: bit for bit. (Pinocchio's own calls in the Python loop
# equal the compiled twin to rounding only: see the test below.)
TWO_STEPS = {"run.physics_dt": 0.000125, "controller.nominal_model": "lumped"}


def both_loops(s):
    compiled = runner.run(s.with_overrides({"run.loop": "compiled"}))
    python = runner.run(s.with_overrides({"run.loop": "python"}))
    assert compiled.summary["loop"] == "compiled" and python.summary["loop"] == "python"
    return compiled, python


def assert_same_logs(a, b):
    assert a.size == b.size
    for name in a.arrays:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize(
    "overrides",
    [
        {"controller.kind": "arc"},
        {"controller.kind": "arc", "run.plant": "mujoco-lumped"},
        {"controller.kind": "arc", "actuation.torque_limit": 5.0},  # clips the first transient
        {"controller.kind": "arc", "controller.adaptation_integrator": "euler",
         "controller.dead_zone": "off", "controller.gamma_form": "quadratic",
         "controller.leakage_exponent": "positive", "uncertainty.phase_m": 0.3},
        {"controller.kind": "nominal"},
        {"controller.kind": "pd"},
    ],
)  # fmt: skip
def test_compiled_loop_gives_the_python_loops_log_bit_for_bit(overrides):
    s = paper(**{"run.duration": 0.05, **TWO_STEPS, **overrides})
    compiled, python = both_loops(s)
    assert compiled.log.size == 200
    assert_same_logs(compiled.log, python.log)
    if "actuation.torque_limit" in overrides:
        assert np.abs(compiled.log["tau"]).max() == 5.0
    wall_clock = {"wall_time_s", "realtime_factor", "timing", "loop", "provenance"}
    keys = sorted(set(compiled.summary) - wall_clock)
    same = [json.dumps(r.summary[k]) for k in keys for r in (compiled, python)]  # nan == nan
    assert same[0::2] == same[1::2]


@pytest.mark.parametrize(("n", "n_signals"), [(3, 2), (2, 0), (6, 1)])
def test_the_blocks_row_offsets_are_the_row_layouts(n, n_signals):
    from delta_arc.sim import compiled_loop as cl

    layout = cl.row_layout(n, n_signals)
    starts = [layout[name][0] for name, _ in cl.ROW_FIELDS] + [layout["qpos"][0]]
    assert cl.row_offsets(n, n_signals) == tuple(starts)


def test_a_second_thread_samples_the_next_reference_and_logs_the_last_block_the_same(
    monkeypatch,
):
    import threading

    from delta_arc.trajectory.base import Trajectory

    calls, logged = [], []
    sample, block_log = Trajectory.reference, runner._Run._block_log

    def recorded(self, t, geometry):
        calls.append((threading.current_thread().name, round(float(t[0]) / 0.00025), len(t)))
        return sample(self, t, geometry)

    def logged_block(self, rows, ref, n, into=None):
        logged.append((threading.current_thread().name, round(float(ref.t[0]) / 0.00025), n))
        return block_log(self, rows, ref, n, into)

    class Sink:
        def __init__(self, thread_safe):
            self.thread_safe, self.blocks = thread_safe, []

        def append(self, block):
            self.blocks.append((threading.current_thread().name, block["t"].copy()))

        def close(self, summary):
            pass

    monkeypatch.setattr(Trajectory, "reference", recorded)
    monkeypatch.setattr(runner._Run, "_block_log", logged_block)
    s = paper(**{"run.duration": 1.1, **TWO_STEPS, "run.loop": "compiled"})  # 4400 ticks
    sinks = [Sink(thread_safe=False), Sink(thread_safe=True)]
    ahead = runner.run(s, sinks=sinks)
    threaded, calls[:] = list(calls), []
    threaded_logs, logged[:] = list(logged), []
    monkeypatch.setattr(runner._CompiledEngine, "releases_gil", False)  # everything in turn
    in_turn = runner.run(s)
    blocks = [(0, 4400), (0, 2000), (2000, 2000), (4000, 400)]  # the path's check, the blocks
    assert [c[1:] for c in threaded] == [c[1:] for c in calls] == blocks
    assert [c[0] == "MainThread" for c in threaded] == [True, True, False, False]
    # The last block's log is made after the loop, on the loop's thread.
    assert [c[1:] for c in threaded_logs] == [c[1:] for c in logged] == blocks[1:]
    assert [c[0] == "MainThread" for c in threaded_logs] == [False, False, True]
    assert all(c[0] == "MainThread" for c in calls + logged)
    assert_same_logs(ahead.log, in_turn.log)
    # Every block in order; a thread-safe sink takes it where it is made, the other on the loop's.
    assert [name == "MainThread" for name, _ in sinks[0].blocks] == [True, True, True]
    assert [name == "MainThread" for name, _ in sinks[1].blocks] == [False, False, True]
    for sink in sinks:
        np.testing.assert_array_equal(np.concatenate([t for _, t in sink.blocks]), ahead.log["t"])
    timing = ahead.summary["timing"]  # what the loop waited for: disjoint parts of its time
    assert all(timing[k] >= 0.0 for k in runner.TIMING_PARTS)
    assert sum(timing[k] for k in runner.TIMING_PARTS) <= ahead.summary["wall_time_s"]

    def failing(self, t, geometry):  # the path's check passes; the third block's sample fails
        if t[0] > 0.9:
            raise RuntimeError("sampled on the thread")
        return sample(self, t, geometry)

    monkeypatch.setattr(runner._CompiledEngine, "releases_gil", True)
    monkeypatch.setattr(Trajectory, "reference", failing)
    with pytest.raises(RuntimeError, match="sampled on the thread"):  # raised at that block
        runner.run(s)
    monkeypatch.setattr(Trajectory, "reference", sample)

    def failing_log(self, rows, ref, n, into=None):
        if ref.t[0] > 0.0:
            raise RuntimeError("logged on the thread")
        return block_log(self, rows, ref, n, into)

    monkeypatch.setattr(runner._Run, "_block_log", failing_log)
    with pytest.raises(RuntimeError, match="logged on the thread"):
        runner.run(s)


def test_compiled_loop_reports_a_divergence_like_the_python_loop():
    s = paper(**{"run.duration": 1.0, "run.control_rate_hz": 1000.0, **TWO_STEPS})
    compiled, python = both_loops(s)
    assert compiled.summary["diverged"] and python.summary["diverged"]
    assert compiled.summary["diverged_at_s"] == python.summary["diverged_at_s"]
    assert compiled.summary["divergence_reason"] == python.summary["divergence_reason"]
    assert_same_logs(compiled.log, python.log)


def test_compiled_loop_reports_leaving_the_workspace_like_the_python_loop():
    # C1 + C2 alone loses the path (the paper's figure 9) and the arms leave the workspace.
    s = paper(**{"run.duration": 1.0, "controller.kind": "nominal", **TWO_STEPS})
    compiled, python = both_loops(s)
    reason = compiled.summary["divergence_reason"]
    assert reason is not None and reason.startswith("left the workspace")
    assert reason == python.summary["divergence_reason"]
    assert compiled.summary["diverged_at_s"] == python.summary["diverged_at_s"]
    assert_same_logs(compiled.log, python.log)


@pytest.mark.parametrize("nominal", ["pinocchio-lumped", "pinocchio-distributed"])
def test_compiled_loop_with_a_pinocchio_model_tracks_the_python_loop(nominal):
    # The compiled loop evaluates the compiled twin of the Pinocchio reduction, the Python loop
    # Pinocchio itself: equal to rounding, so the runs agree to rounding, not bit for bit. The
    # plant's stiff loops (regularisation at MuJoCo's cap, body_invweight0 x 0.1) amplify that
    # rounding: measured 4e-14 rad, 1.3e-10 rad/s, 7.7e-9 N m (3.6e-11 N m with softer loops).
    s = paper(**{"run.duration": 0.05, **TWO_STEPS, "controller.nominal_model": nominal})
    compiled, python = both_loops(s)
    assert compiled.log.size == python.log.size == 200
    for name, tol in (("delta", 1e-12), ("delta_dot", 1e-9), ("tau", 5e-8), ("rho_hat", 1e-12)):
        np.testing.assert_allclose(compiled.log[name], python.log[name], rtol=0, atol=tol)


def test_auto_loop_compiles_every_nominal_model_on_a_mujoco_plant():
    s = paper(**{"run.duration": 0.01})
    assert s.run.loop == "auto"
    for nominal in ("lumped", "pinocchio-lumped", "pinocchio-distributed"):
        summary = runner.run(s.with_overrides({"controller.nominal_model": nominal})).summary
        assert summary["loop"] == "compiled", nominal
    assert runner.run(s.with_overrides({"run.plant": "ode"})).summary["loop"] == "python"


class PythonPD(Controller):
    """A user's pure-Python controller: PD with gravity compensation."""

    name = "python_pd"

    def compute(self, observation, dt):
        o = observation
        return self.model.gravity(o.delta) - 50.0 * (o.delta - o.delta_d)


def test_a_python_controller_runs_in_the_python_loop_and_compiled_is_refused_with_why():
    s = paper()
    model = runner.build_nominal(s)
    plant = runner.build_plant(s, runner.build_uncertainty(s))
    assert runner.resolve_loop("auto", plant, PythonPD(model)) == "python"
    with pytest.raises(ConfigError, match="has no compiled form"):
        runner.resolve_loop("compiled", plant, PythonPD(model))
    result = runner.run(paper(**{"run.duration": 0.05}), controller=PythonPD(model))
    assert result.summary["loop"] == "python" and result.log.size == 200
    assert result.summary["controller"] == "python_pd"


@numba.njit(cache=True)
def nan_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    for k in range(3):
        tau[k] = grav[k]
    if obs[0] >= params[1]:
        tau[int(params[0])] = math.nan


class NanAfter10ms(KernelController):
    """Gravity compensation whose torque turns nan in one slot after 10 ms (or ``after`` s)."""

    kernel = nan_step

    def __init__(self, model, slot, after=0.01):
        super().__init__(model)
        self.slot, self.after = slot, after

    def kernel_params(self):
        return np.array([float(self.slot), self.after])


@pytest.mark.parametrize("slot", [0, 1, 2])
def test_a_nan_torque_in_any_slot_is_a_divergence_in_both_loops(slot):
    s = paper(**{"run.duration": 0.05, **TWO_STEPS})
    model = runner.build_nominal(s)
    results = [
        runner.run(s.with_overrides({"run.loop": loop}), controller=NanAfter10ms(model, slot))
        for loop in ("compiled", "python")
    ]
    for r in results:
        assert r.summary["diverged"] and r.summary["diverged_at_s"] == pytest.approx(0.01)
        assert r.summary["divergence_reason"].startswith("torque nan N m > run.max_torque")
    assert_same_logs(results[0].log, results[1].log)


@numba.njit(cache=True)
def nan_pd_step(obs, mass, cor, grav, params, state, dt, tau, signals):
    for k in range(3):  # PD on the reference plus gravity: tracks the paper's path
        r, r_dot = obs[1 + k] - obs[7 + k], obs[4 + k] - obs[10 + k]
        tau[k] = grav[k] - 200.0 * r - 20.0 * r_dot
    if obs[0] >= params[1]:
        tau[int(params[0])] = math.nan


class PDNanAfter(NanAfter10ms):
    """A tracking PD whose torque turns nan in one slot after ``after`` s."""

    kernel = nan_pd_step


def test_a_divergence_in_a_later_block_reaches_every_sink_and_the_log_as_in_the_python_loop():
    # 4 kHz: the torque turns nan in the third block, while the second thread has the second.
    s = paper(**{"run.duration": 1.5, **TWO_STEPS})
    model = runner.build_nominal(s)
    results, sinks = [], []
    for loop in ("compiled", "python"):
        both = [_Blocks(), _Blocks()]
        both[1].thread_safe = True
        results.append(
            runner.run(
                s.with_overrides({"run.loop": loop}), controller=PDNanAfter(model, 1, 1.1),
                sinks=both,
            )
        )  # fmt: skip
        sinks += both
    for r in results:
        assert r.summary["diverged_at_s"] == pytest.approx(1.1)
        assert r.summary["final_time_s"] == pytest.approx(1.1)
    assert results[0].log.size == 4401  # the row of the nan torque is written
    assert_same_logs(results[0].log, results[1].log)
    for sink in sinks:
        np.testing.assert_array_equal(
            np.concatenate([b["t"] for b in sink.blocks]), results[0].log["t"]
        )


def test_a_run_shorter_than_one_tick_is_refused_before_it_runs():
    with pytest.raises(ConfigError, match="run.duration.*one control period"):
        paper(**{"run.duration": 0.0001})


def test_changing_the_arc_parameters_changes_the_torque():
    s = paper()
    model = runner.build_nominal(s)
    arc = runner.build_controller(s, model, runner.build_uncertainty(s))
    ref = runner.build_trajectory(s).joints(np.array([0.0]))
    obs = runner.Observation(0.0, np.full(3, 0.3322), np.zeros(3), ref.delta[0],
                             ref.delta_dot[0], ref.delta_ddot[0])  # fmt: skip
    before = arc.step(obs, 2.5e-4)
    arc.params = dataclasses.replace(arc.params, gamma=27.14)
    arc.reset()  # a KernelController takes new parameters at reset
    after = arc.step(obs, 2.5e-4)
    assert not np.allclose(before, after)


class _Collect:
    """A sink that keeps copies of every block it is given."""

    def __init__(self):
        self.blocks = []

    def append(self, block):
        self.blocks.append({k: np.array(block[k]) for k in block.arrays})

    def close(self, summary):
        pass


@pytest.mark.parametrize("log_rate", [0.0, 1000.0])
def test_keep_rows_keeps_every_kth_stored_row_and_the_sinks_get_them_all(log_rate):
    # 1.2 s at 4 kHz: 2.4 blocks of 2000 ticks, so the decimation crosses block boundaries.
    s = paper(**{"run.duration": 1.2, "run.log_rate_hz": log_rate})
    stored = s.run.logged_rows()
    sink = _Collect()
    result = runner.run(s, sinks=[sink], keep_rows=stored // 7)
    every = result.log.meta["kept_every"]
    assert every == runner.kept_every(s, stored // 7) == -(-stored // (stored // 7))
    streamed = np.concatenate([b["t"] for b in sink.blocks])
    assert len(streamed) == stored
    np.testing.assert_array_equal(result.log["t"], streamed[::every])
    assert len(result.log) <= stored // 7
    whole = runner.run(s).log
    assert "kept_every" not in whole.meta
    for name in ("delta", "tau", "qpos"):
        np.testing.assert_array_equal(result.log[name], whole[name][::every], err_msg=name)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_keep_rows_must_be_a_whole_number(bad):
    with pytest.raises(ConfigError, match="keep_rows"):
        runner.run(paper(**{"run.duration": 0.01}), keep_rows=bad)


# --- the log ------------------------------------------------------------------------------------


class _Blocks:
    """A sink keeping a copy of every block it is given."""

    def __init__(self):
        self.blocks = []

    def append(self, block):
        self.blocks.append({name: block[name].copy() for name in block.arrays})

    def close(self, summary):
        pass


@pytest.mark.parametrize("record_qpos", [True, False])
def test_the_kept_log_is_what_the_sinks_were_given_and_unfilled_channels_stay_nan(record_qpos):
    # Every row kept, the blocks are written straight into the kept log's rows: the log must
    # still equal the blocks the sinks saw, and a channel the run does not fill (ARC's signals
    # under PD; the configuration when not recorded) must read nan, as in a new log.
    s = paper(**{"run.duration": 1.2, "controller.kind": "pd"})  # three blocks of 2000 ticks
    sink = _Blocks()
    log = runner.run(s, sinks=[sink], record_qpos=record_qpos).log
    assert len(sink.blocks) == 3 and log.size == 4800
    for name in log.arrays:
        joined = np.concatenate([b[name] for b in sink.blocks])
        np.testing.assert_array_equal(log[name], joined, err_msg=name)
    assert np.isnan(log["rho_hat"]).all() and np.isnan(log["gamma_bound"]).all()
    assert np.isnan(log["qpos"]).all() != record_qpos
    kept_every = runner.run(s, keep_rows=2400, record_qpos=record_qpos).log  # the copying path
    assert kept_every.meta["kept_every"] == 2
    for name in log.arrays:
        np.testing.assert_array_equal(kept_every[name], log[name][::2], err_msg=name)
