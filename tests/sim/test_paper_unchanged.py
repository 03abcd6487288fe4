"""The Delta's paper scenario gives the summary metrics it gave before the plant protocol.

The figures in ``data/paper_summary_before_plants.json`` were computed by the code before the
plant protocol and the generic loop (commit 8abf36f, this machine, MuJoCo 4.0.1). The redesign
changes no arithmetic: on the machine they were recorded on they agree bit for bit; the test
allows 1e-9 relative, what issue 19 promises, since another CPU rounds the last bits of a 10 s
closed-loop run differently (a nan stays a nan).

One figure gets an absolute floor as well: ``max_loop_closure_error_m`` is a residual of about
1e-7 m computed from positions of about 0.3 m, whose last bits are 5.6e-17 m; MuJoCo 4.1.0
moves it by 5e-16 m (6e-9 of itself) where every other metric stays within 6e-12 relative.
``LOOP_CLOSURE_ATOL`` (about 100 ulps of such a position) covers that and nothing larger.
"""

import json
import math
from pathlib import Path

import pytest

import delta_arc as da

DATA = json.loads((Path(__file__).parent / "data" / "paper_summary_before_plants.json").read_text())
RTOL = 1e-9
LOOP_CLOSURE_ATOL = 1e-14  # [m]


def _assert_same(summary, expected):
    for key, want in expected.items():
        got = summary[key]
        if isinstance(want, float) and math.isnan(want):
            assert math.isnan(got), key
        else:
            floor = LOOP_CLOSURE_ATOL if key == "max_loop_closure_error_m" else 0.0
            assert got == pytest.approx(want, rel=RTOL, abs=floor), key


def test_paper_scenario_summary_metrics_are_those_before_the_plant_protocol():
    _assert_same(da.run(da.load_scenario("paper"), keep_log=False).summary, DATA["paper"])


@pytest.mark.parametrize(
    ("case", "overrides"),
    [
        ("paper_python_loop_1s", {"run.loop": "python", "run.duration": 1.0}),
        ("paper_ode_0.3s", {"run.plant": "ode", "run.duration": 0.3}),
    ],
)
def test_python_loop_and_ode_plant_give_the_metrics_they_gave_before(case, overrides):
    scenario = da.load_scenario("paper").with_overrides(overrides)
    _assert_same(da.run(scenario, keep_log=False).summary, DATA[case])
