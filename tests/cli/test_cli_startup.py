"""What the command line loads before it runs anything: no compiler, no heavy library."""

import json
import subprocess
import sys

#: What parsing a command line and loading a scenario must not import (numba alone is ~0.5 s;
#: the viewer's window waits on all of it).
HEAVY = ("numba", "llvmlite", "scipy", "pinocchio", "matplotlib", "rerun", "mujoco")

PARSE_AND_LOAD = f"""
import json, sys
import delta_arc.cli
from delta_arc.sim import scenario
args = delta_arc.cli.get_argument_parser().parse_args(["simulate", "--viewer", "--out", "x"])
paper = scenario.load("paper")
paper.run.substeps()
paper.controller.parameters()
paper.robot()
paper.uncertainty.build()
paper.robot_settings.build()
paper.to_dict()
print(json.dumps(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r}))))
"""


def _heavy_modules_after(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_parsing_and_loading_the_paper_scenario_imports_no_heavy_library():
    assert _heavy_modules_after(PARSE_AND_LOAD) == []


def test_every_built_in_controller_is_checked_without_its_kernels():
    code = PARSE_AND_LOAD.replace(
        "paper.controller.parameters()",
        "[paper.with_overrides({'controller.kind': k}).controller.parameters()"
        " for k in ('arc', 'nominal', 'pd')]",
    )
    assert _heavy_modules_after(code) == []


def test_the_built_ins_parameters_are_those_of_their_classes():
    from delta_arc.control.parameters import BUILTIN_PARAMETERS
    from delta_arc.control.registry import BUILTIN_CONTROLLERS

    assert BUILTIN_PARAMETERS.keys() == BUILTIN_CONTROLLERS.keys()
    for kind, cls in BUILTIN_CONTROLLERS.items():
        assert BUILTIN_PARAMETERS[kind] is cls.Parameters
