"""Controllers by name: built-ins, module:Class, file.py:Class, entry points, and the refusals."""

import sys
import textwrap
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

import delta_arc as da
from delta_arc.control import registry
from delta_arc.errors import ConfigError, UnknownNameError
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc

ROOT = Path(__file__).resolve().parents[2]
SLIDING_MODE = f"{ROOT / 'examples' / 'sliding_mode.py'}:SlidingMode"


def test_built_in_names_give_the_built_in_classes():
    assert registry.controller_class("arc") is da.ARC
    assert registry.controller_class("nominal") is da.NominalControl
    assert registry.controller_class("pd") is da.PDGravity


def test_a_file_path_names_a_users_class_and_its_parameters_are_the_scenario_keys():
    cls = registry.controller_class(SLIDING_MODE)
    assert cls.__name__ == "SlidingMode" and issubclass(cls, da.KernelController)
    s = sc.load("paper").with_overrides({"controller.kind": SLIDING_MODE, "controller.k": 8.0})
    assert s.controller.params == {"lam": 5.0, "k": 8.0, "phi": 0.2}
    with pytest.raises(UnknownNameError, match="controller.lamda.*controller.lam"):
        s.with_overrides({"controller.lamda": 1.0})
    with pytest.raises(ConfigError, match="controller.k=-1"):
        s.with_overrides({"controller.k": -1.0})


def test_a_users_compiled_controller_from_a_scenario_runs_in_the_compiled_loop():
    s = sc.load("paper").with_overrides({"controller.kind": SLIDING_MODE, "run.duration": 0.1})
    result = runner.run(s)
    assert result.summary["loop"] == "compiled" and result.summary["controller"] == "sliding_mode"
    python = runner.run(s.with_overrides({"run.loop": "python"}))
    np.testing.assert_allclose(result.log["tau"], python.log["tau"], rtol=0, atol=1e-8)


def test_a_module_path_names_a_class_importable_from_sys_path(tmp_path, monkeypatch):
    (tmp_path / "my_ctrl.py").write_text(
        textwrap.dedent(
            """
            import delta_arc as da

            class Hold(da.Controller):
                name = "hold"

                def compute(self, observation, dt):
                    return self.model.gravity(observation.delta)
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    cls = registry.controller_class("my_ctrl:Hold")
    s = sc.load("paper").with_overrides({"controller.kind": "my_ctrl:Hold", "run.duration": 0.05})
    assert cls.__name__ == "Hold"
    summary = runner.run(s).summary
    assert summary["loop"] == "python" and summary["controller"] == "hold"
    sys.modules.pop("my_ctrl", None)


def test_an_installed_plugin_is_named_like_a_built_in(monkeypatch):
    entry = metadata.EntryPoint(
        "smc", SLIDING_MODE.replace(".py:", ":"), registry.ENTRY_POINT_GROUP
    )

    class Loaded:
        name = "smc"
        group = registry.ENTRY_POINT_GROUP

        def load(self):
            return registry.controller_class(SLIDING_MODE)

    def entry_points(group=None):
        return [Loaded()] if group == registry.ENTRY_POINT_GROUP else []

    assert entry.group == registry.ENTRY_POINT_GROUP
    monkeypatch.setattr(registry.metadata, "entry_points", entry_points)
    assert registry.controller_class("smc").__name__ == "SlidingMode"
    assert "smc" in registry.plugin_names()


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("nosuch", "unknown controller 'nosuch'; valid: arc, nominal, pd"),
        ("no_such_module_xyz:Foo", "an importable module (ModuleNotFoundError"),
        ("examples/none.py:Foo", "an existing Python file"),
        (f"{SLIDING_MODE[: -len(':SlidingMode')]}:Missing", "a class named 'Missing'"),
        (f"{SLIDING_MODE[: -len(':SlidingMode')]}:SlidingModeParameters", "a subclass of"),
        ("delta_arc.control.base:Controller", "a class that implements compute"),
    ],
)
def test_a_controller_that_cannot_be_loaded_is_refused_in_one_line(kind, message):
    with pytest.raises((ConfigError, UnknownNameError)) as info:
        sc.load("paper").with_overrides({"controller.kind": kind})
    text = str(info.value)
    assert message in text and "\n" not in text


def test_a_compiled_step_with_the_wrong_signature_is_refused_before_the_run(tmp_path):
    (tmp_path / "bad_step.py").write_text(
        textwrap.dedent(
            """
            import numba
            import delta_arc as da

            @numba.njit
            def step(obs, mass, cor, grav):  # four arguments, not the protocol's nine
                pass

            class Bad(da.KernelController):
                name = "bad"
                kernel = step
            """
        )
    )
    s = sc.load("paper").with_overrides(
        {"controller.kind": f"{tmp_path / 'bad_step.py'}:Bad", "run.duration": 0.05}
    )
    with pytest.raises(ConfigError, match="controller 'bad'.*a compiled step") as info:
        runner.run(s)
    assert "\n" not in str(info.value)


def test_a_python_step_that_returns_the_wrong_shape_stops_the_run_with_its_time():
    class TwoTorques(da.Controller):
        name = "two"

        def compute(self, observation, dt):
            return np.zeros(2) if observation.t >= 0.01 else np.zeros(3)

    s = sc.load("paper").with_overrides({"run.duration": 0.05})
    model = runner.build_nominal(s)
    result = runner.run(s, controller=TwoTorques(model))
    assert result.summary["diverged_at_s"] == pytest.approx(0.01)
    assert "TwoTorques.compute() result has shape (2,)" in result.summary["divergence_reason"]
    assert result.log.size == 40  # the ticks before are kept


def test_a_nominal_model_of_another_robot_than_the_plants_is_refused_naming_both():
    s = sc.load("paper").with_overrides({"run.duration": 0.05})
    other = da.LumpedNominal(da.DeltaGeometry(la=0.21))
    with pytest.raises(ConfigError, match="la=0.21.*la=0.2"):
        runner.run(s, controller=da.PDGravity(other))
