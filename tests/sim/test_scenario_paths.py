"""Every path in a scenario file is relative to that file; on the command line, to the cwd."""

import argparse
import textwrap
from pathlib import Path

import pytest

from delta_arc.cli import get_argument_parser
from delta_arc.cli.options import scenario_from_args
from delta_arc.control import registry
from delta_arc.sim import scenario as sc
from delta_arc.studies import sweep

CSV = "t,x,y,z\n0.0,0.0,0.0,-0.37\n0.5,0.05,0.0,-0.40\n"
CONTROLLER = textwrap.dedent(
    """
    import delta_arc as da

    class Hold(da.Controller):
        name = "hold"

        def compute(self, observation, dt):
            return self.model.gravity(observation.delta)
    """
)


@pytest.fixture
def project(tmp_path, monkeypatch):
    """A scenario in ``project/cfg/`` naming its files relative to itself; the cwd elsewhere."""
    cfg = tmp_path / "project" / "cfg"
    (cfg / "laws").mkdir(parents=True)
    (cfg / "paths").mkdir()
    (cfg / "laws" / "hold_law.py").write_text(CONTROLLER)
    (cfg / "paths" / "w.csv").write_text(CSV)
    (cfg / "s.toml").write_text(
        '[run]\nduration = 0.05\n[controller]\nkind = "laws/hold_law.py:Hold"\n'
        '[trajectory]\nkind = "waypoints"\nfile = "paths/w.csv"\n'
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    return cfg


def test_a_controller_file_in_a_scenario_is_relative_to_the_scenario_file(project):
    s = sc.load(project / "s.toml")
    assert s.controller.kind == f"{project / 'laws' / 'hold_law.py'}:Hold"
    assert registry.controller_class(s.controller.kind).__name__ == "Hold"


def test_a_trajectory_file_in_a_scenario_is_relative_to_the_scenario_file(project):
    assert sc.load(project / "s.toml").trajectory.file == str(project / "paths" / "w.csv")


def test_a_scenario_named_by_a_relative_path_resolves_against_its_own_directory(project):
    s = sc.load(Path("..") / "project" / "cfg" / "s.toml")
    assert s.trajectory.file == str(project / "paths" / "w.csv")
    assert s.controller.kind.startswith(str(project / "laws"))


@pytest.mark.parametrize("key", sc.PATH_KEYS)
def test_every_path_key_is_relative_to_the_given_base_and_absolute_paths_stay(key, tmp_path):
    assert sc.resolve_path(key, "sub/f.x", tmp_path) == str(tmp_path / "sub" / "f.x")
    assert sc.resolve_path(key, "/abs/f.x", tmp_path) == "/abs/f.x"
    assert sc.resolve_path(key, "sub/f.x") == str(Path.cwd() / "sub" / "f.x")


def test_values_that_hold_no_path_are_left_alone(tmp_path):
    for key, value in [
        ("controller.kind", "arc"),
        ("controller.kind", "package.module:Class"),
        ("run.duration", 2.0),
        ("trajectory.file", ""),
    ]:
        assert sc.resolve_path(key, value, tmp_path) == value


def test_a_path_in_set_is_relative_to_the_working_directory(project):
    cwd = Path.cwd()
    (cwd / "mine.csv").write_text(CSV)
    (cwd / "my_law.py").write_text(CONTROLLER)
    argv = ["simulate", "--out", "o", "--scenario", str(project / "s.toml")]
    argv += ["--set", "trajectory.file=mine.csv", "--controller", "my_law.py:Hold"]
    s = scenario_from_args(get_argument_parser().parse_args(argv))
    assert s.trajectory.file == str(cwd / "mine.csv")
    assert s.controller.kind == f"{cwd / 'my_law.py'}:Hold"


def test_a_sweep_specs_paths_are_relative_to_the_spec_file(project):
    (project / "sweep.toml").write_text(
        'base = "s.toml"\n[set]\n"controller.kind" = "laws/hold_law.py:Hold"\n'
        '[grid]\n"trajectory.file" = ["paths/w.csv", "/abs/x.csv"]\n'
    )
    spec = sweep.load_spec(project / "sweep.toml")
    assert spec.base == str(project / "s.toml")
    assert spec.set["controller.kind"] == f"{project / 'laws' / 'hold_law.py'}:Hold"
    assert spec.grid["trajectory.file"] == (str(project / "paths" / "w.csv"), "/abs/x.csv")


def test_sweep_grid_paths_on_the_command_line_are_relative_to_the_working_directory(project):
    spec = sweep.SweepSpec(base=str(project / "s.toml")).extended(
        grid={"trajectory.file": ["a.csv", "b.csv"]}
    )
    resolved = spec.with_paths_resolved()
    assert resolved.grid["trajectory.file"] == tuple(
        str(Path.cwd() / n) for n in ("a.csv", "b.csv")
    )


def test_the_shortcut_options_set_their_scenario_keys():
    args = argparse.Namespace(
        set=[], controller="pd", plant="ode", duration=0.5, control_rate=2000.0, scenario="paper"
    )
    s = scenario_from_args(args)
    assert (s.controller.kind, s.run.plant, s.run.duration, s.run.control_rate_hz) == (
        "pd",
        "ode",
        0.5,
        2000.0,
    )
