"""What the docs state as facts about the code, checked against the code."""

import dataclasses
import re
from pathlib import Path

import pytest

import delta_arc as da
from delta_arc.cli import get_argument_parser
from delta_arc.control.registry import controller_class
from delta_arc.errors import ConfigError
from delta_arc.sim import scenario as sc

ROOT = Path(__file__).resolve().parent.parent
GETTING_STARTED = (ROOT / "docs" / "getting-started.md").read_text()
NUMBERS = {"five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9, "ten": 10}


def test_the_scenario_section_list_is_the_scenarios():
    match = re.search(r"TOML file with up to (\w+) sections: (.*?)\. ", GETTING_STARTED, re.S)
    assert match, "the sentence listing the sections moved"
    listed = re.findall(r"`\[(\w+)\]`", match.group(2))
    assert listed == list(sc.SECTIONS) and NUMBERS[match.group(1)] == len(sc.SECTIONS)


def test_the_section_table_names_every_key_of_each_section():
    rows = dict(re.findall(r"^\| `(\w+)` \| (.*) \|$", GETTING_STARTED, re.M))
    for section, cls in sc.SECTIONS.items():
        assert section in rows, f"no row for [{section}]"
        if cls is sc.ControllerSettings:
            continue  # its keys depend on the kind (the row names the built-ins')
        named = set(re.findall(r"`(\w+)`", rows[section]))
        missing = {f.name for f in dataclasses.fields(cls)} - named
        assert not missing, f"[{section}] row lacks {sorted(missing)}"


def test_the_docs_help_listing_has_every_command():
    block = GETTING_STARTED.split("$ delta-arc --help\n", 1)[1].split("```", 1)[0]
    listed = re.findall(r"^    (\w[\w-]*)", block.split("options:")[0], re.M)
    sub = next(a for a in get_argument_parser()._actions if a.dest == "command")
    assert listed == list(sub.choices)


class NoParametersOfItsOwn(da.Controller):
    def compute(self, observation, dt):
        return observation.delta * 0.0


class ParametersNotADataclass(NoParametersOfItsOwn):
    Parameters = dict


def test_a_class_without_parameters_takes_none_and_a_non_dataclass_is_refused():
    cls = controller_class(f"{__name__}:{NoParametersOfItsOwn.__name__}")
    assert cls.Parameters is da.Controller.Parameters
    assert dataclasses.fields(NoParametersOfItsOwn.Parameters) == ()
    with pytest.raises(ConfigError, match="Parameters is a dataclass"):
        controller_class(f"{__name__}:{ParametersNotADataclass.__name__}")
    controllers = (ROOT / "docs" / "controllers.md").read_text()
    assert "without its own `Parameters` takes none" in controllers
    assert "has no `Parameters`" not in (ROOT / "README.md").read_text() + controllers


def test_the_api_reference_documents_every_public_name():
    api = (ROOT / "docs" / "api.md").read_text()
    targets = set(re.findall(r"^::: ([\w.]+)$", api, re.M))
    missing = []
    for name in da.__all__:
        if name.startswith("__"):
            continue
        obj = getattr(da, name)
        module, own = getattr(obj, "__module__", ""), getattr(obj, "__name__", name)
        if f"{module}.{own}" not in targets and module not in targets:
            missing.append(f"{name} ({module})")
    assert not missing, f"docs/api.md lacks {missing}"


def test_the_readme_controller_table_is_the_one_compare_wrote():
    # benchmarks/compare_controllers.md is runs/compare/table.md of the command the README names.
    readme = (ROOT / "README.md").read_text()
    table = (ROOT / "benchmarks" / "compare_controllers.md").read_text()
    assert table in readme
    assert "delta-arc compare --controllers arc,nominal,pd,examples/sliding_mode.py" in readme
    header = table.splitlines()[0]
    from delta_arc.studies.compare import markdown_table

    assert markdown_table([], []).splitlines()[0].replace(" max rho_hat |", "") in (
        header.replace(" max rho_hat |", "")
    )
