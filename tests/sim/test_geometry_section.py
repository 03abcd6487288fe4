"""A [geometry] section: another robot, one description for plant, Pinocchio and closed form."""

import numpy as np
import pytest

from delta_arc.errors import ConfigError
from delta_arc.robot import mjcf
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc

OTHER = {"geometry.la": 0.22, "geometry.lp": 0.42, "geometry.rf": 0.14, "geometry.mp": 0.25}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    return tmp_path


def test_another_robot_gets_its_mjcf_generated_once_and_cached_by_content(cache):
    s = sc.load("paper").with_overrides(OTHER)
    robot = s.robot()
    assert (robot.la, robot.lp, robot.rf, robot.mp) == (0.22, 0.42, 0.14, 0.25)
    path = mjcf.model_path("distributed", geometry=robot)
    assert cache in path.parents and path.is_file()
    assert mjcf.model_path("distributed", geometry=robot) == path  # the same directory again
    assert mjcf.model_path("distributed", geometry=sc.load("paper").robot()) == mjcf.model_path()


def test_plant_pinocchio_and_closed_form_describe_the_same_other_robot(cache):
    s = sc.load("paper").with_overrides(OTHER)
    robot = s.robot()
    lumped = runner.build_nominal(s.with_overrides({"controller.nominal_model": "lumped"}))
    pin = runner.build_nominal(s)  # pinocchio-lumped, on the generated MJCF
    assert pin.geometry == lumped.geometry == robot
    delta, rate = np.array([0.3, 0.4, 0.2]), np.array([0.5, -0.3, 0.2])
    for a, b in zip(pin.terms(delta, rate), lumped.terms(delta, rate), strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=2e-6 * np.abs(b).max())  # measured 4e-7
    plant = runner.build_plant(s, runner.build_uncertainty(s))
    plant.reset(delta=delta)
    np.testing.assert_allclose(plant.platform_pos, robot.forward_kinematics(delta), atol=1e-9)


def test_a_run_on_another_robot_tracks_and_records_its_model(cache):
    s = sc.load("paper").with_overrides({**OTHER, "run.duration": 0.3})
    ref = runner.build_trajectory(s).joints(np.zeros(1), s.robot())
    start = s.with_overrides({"initial.delta": ref.delta[0].tolist()})
    result = runner.run(start)
    assert not result.summary["diverged"] and result.summary["loop"] == "compiled"
    assert str(cache) in result.log.meta["model_path"]
    assert mjcf.run_scene(result.log.meta) == mjcf.model_path("distributed", geometry=s.robot())


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("geometry.lp", 0.25, "geometry.lp=0.25 is invalid: expected > la"),
        ("geometry.la", -0.2, "geometry.la=-0.2"),
        ("geometry.parallelogram_width", 0.2, "geometry.parallelogram_width=0.2"),
        ("geometry.height", 1.0, "unknown scenario key 'geometry.height'"),
    ],
)
def test_an_impossible_robot_is_refused_in_one_line_naming_the_field(key, value, message):
    with pytest.raises(Exception) as info:
        sc.load("paper").with_overrides({key: value})
    assert message in str(info.value) and "\n" not in str(info.value)
    assert isinstance(info.value, ConfigError | KeyError)
