import math

import pytest

from delta_arc.errors import ConfigError, UnknownNameError
from delta_arc.sim import scenario as sc


def test_shipped_paper_scenario_is_section_5_2():
    s = sc.load("paper")
    assert s.name == "paper"
    assert (s.run.duration, s.run.plant) == (10.0, "mujoco")
    c = s.controller
    assert (c.kind, c.a, c.b, c.d, c.eps, c.v1, c.v2, c.v3, c.rho_hat0) == (
        "arc",
        5,
        1,
        1,
        0.01,
        2,
        0.5,
        0.1,
        0.02,
    )
    assert c.gamma == "design" and c.beta == (1.0, 1.0, 1.0)
    u = s.uncertainty
    assert (u.dm, u.dfn, u.dfe, u.platform_mass, u.normal_force, u.disturbance) == (
        0.8,
        0.8,
        0.8,
        0.3,
        15.0,
        (2.0, 4.0, 6.0),
    )
    t = s.trajectory
    assert (t.kind, t.radius, t.omega, t.depth) == ("helix", 0.1, 1.0, 0.4)
    assert t.descent == pytest.approx(0.02 / math.pi)
    assert s.initial.delta == (0.3322, 0.3322, 0.3322) and s.initial.delta_dot == (0, 0, 0)


def test_overrides_parse_toml_values():
    s = sc.load("paper")
    overrides = dict(
        sc.parse_override(x)
        for x in (
            "controller.gamma=12.54",
            "uncertainty.dfe=0",
            "uncertainty.friction_on=false",
            "initial.delta=[0.3, 0.31, 0.32]",
        )
    )
    s2 = s.with_overrides(overrides)
    assert s2.controller.gamma == 12.54
    assert s2.uncertainty.dfe == 0.0 and isinstance(s2.uncertainty.dfe, float)
    assert s2.uncertainty.friction_on is False
    assert s2.initial.delta == (0.3, 0.31, 0.32)
    assert s.controller.gamma == "design"  # the original is untouched


def test_unknown_key_is_refused_with_the_valid_keys_of_its_section():
    with pytest.raises(UnknownNameError) as info:
        sc.load("paper").with_overrides({"controller.gama": 1.0})
    assert "controller.gamma" in info.value.valid
    assert "'controller.gama'" in str(info.value)


def test_unknown_section_is_refused_with_the_valid_sections():
    with pytest.raises(
        UnknownNameError, match="valid: run, controller, trajectory, uncertainty, initial"
    ):
        sc.load("paper").with_overrides({"plant.kind": "x"})


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("run.duration", "ten", "a number"),
        ("uncertainty.friction_on", 1, "true or false"),
        ("initial.delta", [0.3, 0.3], "a list of 3 numbers"),
        ("run.seed", 1.5, "an integer"),
        ("controller.gamma", "auto", '"design"'),
        ("run.plant", "gazebo", "one of"),
        ("uncertainty.dm", 1.2, "[0, 1)"),
    ],
)
def test_ill_typed_or_out_of_range_value_is_refused(key, value, expected):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")) as info:
        sc.load("paper").with_overrides({key: value})
    assert expected in str(info.value)


def test_override_without_equals_is_refused():
    with pytest.raises(ConfigError, match="section.key=value"):
        sc.parse_override("controller.gamma")


def test_control_rate_must_be_a_whole_number_of_physics_steps():
    assert sc.RunSettings(control_rate_hz=4000.0, physics_dt=0.000125).substeps() == 2
    with pytest.raises(ConfigError, match="whole number") as info:
        sc.RunSettings(control_rate_hz=3000.0, physics_dt=0.00025).substeps()
    assert "e.g." in str(info.value)


def test_user_file_loads_and_unknown_names_are_refused(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('[run]\nduration = 2.5\n[controller]\nkind = "pd"\n')
    s = sc.load(path)
    assert s.name == "mine" and s.run.duration == 2.5 and s.controller.kind == "pd"
    assert s.uncertainty.dm == 0.8  # defaults fill the rest
    with pytest.raises(UnknownNameError, match="valid: five_bar, paper, stewart"):
        sc.load("no_such_scenario")
    bad = tmp_path / "bad.toml"
    bad.write_text("[run\nduration = 1")
    with pytest.raises(ConfigError, match="valid TOML"):
        sc.load(bad)


def test_round_trip_through_dict():
    s = sc.load("paper").with_overrides({"controller.gamma": 3.5})
    assert sc.from_dict(s.to_dict(), name=s.name) == s


def test_a_new_controller_kind_keeps_the_parameters_it_shares_and_refuses_the_others():
    s = sc.load("paper").with_overrides({"controller.a": 3.0})
    nominal = s.with_overrides({"controller.kind": "nominal"})
    assert nominal.controller.params == {"a": 3.0, "b": 1.0, "d": 1.0}
    with pytest.raises(UnknownNameError, match="controller.gamma.*valid: controller.kind"):
        s.with_overrides({"controller.kind": "nominal", "controller.gamma": 12.54})


def test_a_controller_parameter_of_the_wrong_type_is_named():
    with pytest.raises(ConfigError, match="controller.kp='fast'"):
        sc.load("paper").with_overrides({"controller.kind": "pd", "controller.kp": "fast"})


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"controller.gamma": 12.54, "run.duration": 0.1 + 0.2, "initial.delta": [0.3, 0.31, 0.32]},
        {"controller.kind": "pd", "controller.kp": 80.0, "uncertainty.friction_on": False},
        {"sensing.velocity": "filtered", "sensing.delay_ticks": 2, "geometry.la": 0.21},
    ],
)
def test_to_toml_loads_back_equal(tmp_path, overrides):
    scenario = sc.load("paper").with_overrides(overrides)
    path = tmp_path / "s.toml"
    path.write_text(scenario.to_toml())
    assert sc.load(path) == scenario


def test_to_toml_refuses_a_value_toml_cannot_hold():
    with pytest.raises(ConfigError, match="x.y"):
        sc._toml_value("x.y", None)
