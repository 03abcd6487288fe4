import json
import math

import numpy as np
import pytest

from delta_arc import design
from delta_arc.cli import main
from delta_arc.sim import runner
from delta_arc.sim import scenario as sc
from delta_arc.studies import analysis
from delta_arc.studies import reproduce as reproduce_module
from delta_arc.studies.reproduce import FIGURE_GRIDS, monte_carlo_points

FIGURES = [
    "fig03_errors",
    "fig04_rho_hat",
    "fig05_torques",
    "fig06_rho_hat_max",
    "fig07_rho_hat_max",
    "fig08_rho_hat_max",
    "fig09_paths",
    "fig10_r",
    "fig11_r_dot",
    "fig12_torques",
]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    # Serial: which executor runs the points is not what these tests check (test_sweep does),
    # and a process pool would start two more interpreters beside the test workers. Four Monte
    # Carlo draws instead of the quick run's 16 (each 1.5 s, 40 % of its simulated time): the
    # draws feed only the Monte Carlo figure and statistics, which four draws write alike.
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reproduce_module, "MONTE_CARLO_DRAWS_QUICK", 4)
        argv = ["reproduce", "--quick", "--out", str(out), "--quiet", "--executor", "serial"]
        code = main(argv)
    return code, out


def test_quick_reproduction_writes_table2_all_ten_figures_and_the_report(quick):
    code, out = quick
    assert code == 0
    rows = (out / "table2.csv").read_text().strip().splitlines()
    assert len(rows) == 6 and rows[0].startswith("beta1,beta2,beta3,gamma_opt")
    for name in FIGURES:
        assert (out / f"{name}.png").stat().st_size > 10_000, name
        assert (out / f"{name}.pdf").read_bytes().startswith(b"%PDF"), name  # vector beside
    assert (out / "monte_carlo.png").exists() and (out / "theorem1_bound.png").exists()


def test_report_names_every_claim_with_a_verdict(quick):
    _, out = quick
    report = (out / "report.md").read_text()
    claims = json.loads((out / "claims.json").read_text())
    sources = {c["source"] for c in claims}
    for fig in (3, 4, 9, 12, *FIGURE_GRIDS):
        assert any(f"Fig. {fig}" in s or f"Figs. {fig}" in s for s in sources), fig
    assert sum(c["source"] == "Table 2" for c in claims) == 5
    for c in claims:
        assert isinstance(c["holds"], bool)
        assert c["claim"].replace("|", "\\|") in report  # pipes escaped in the table
    assert "does not hold" in report or all(c["holds"] for c in claims)
    assert "main/run.rrd" in report  # link to the main run's recording
    # Table 2 is exact even in quick mode.
    assert all(c["holds"] for c in claims if c["source"] == "Table 2")


def test_quick_report_says_its_verdicts_are_indicative_and_why_they_can_differ(quick) -> None:
    _, out = quick
    report = (out / "report.md").read_text()
    claims = json.loads((out / "claims.json").read_text())
    held = sum(c["holds"] for c in claims)
    assert f"indicative: {held} of {len(claims)} claims hold in the quick run" in report
    rows = [line for line in report.splitlines() if line.startswith("| ") and "Sec." in line]
    assert rows and all(line.rstrip(" |").endswith("(indicative)") for line in rows)
    assert "## Why quick and full can disagree" in report
    assert "cannot show behaviour after 4 s" in report
    for c in claims:  # every run-length-dependent claim says why
        if c["source"] not in ("Table 2", "Sec. 5.1"):
            assert c["quick_caveat"], c["claim"]


def test_report_cites_only_the_repository_and_carries_provenance(quick) -> None:
    from delta_arc.outputs import provenance

    _, out = quick
    report = (out / "report.md").read_text()
    assert "shared/" not in report and "paper-notes" not in report
    assert "docs/paper.md" in report
    section = report.split("## Provenance", 1)[1]
    assert f"delta_arc {provenance.package_version()}" in section
    assert "scenario sha256" in section and "mujoco" in section and "command line" in section


def test_monte_carlo_draws_are_seeded_and_inside_the_fuzzy_supports():
    a, b = (
        monte_carlo_points(20, seed=3, duration=1.0),
        monte_carlo_points(20, seed=3, duration=1.0),
    )
    assert a == b
    values = np.array(
        [[p["uncertainty.dm"], p["uncertainty.dfn"], p["uncertainty.dfe"]] for p in a.values()]
    )
    assert values.min() >= 0 and values[:, 0].max() <= 0.95 and values.max() <= 1.6
    assert monte_carlo_points(5, seed=4, duration=1.0) != monte_carlo_points(
        5, seed=3, duration=1.0
    )
    for p in a.values():  # every draw is a valid scenario
        sc.load("paper").with_overrides(p)


def test_lyapunov_function_at_t0_equals_the_designs_initial_value():
    s = sc.load("paper").with_overrides({"run.duration": 0.001, "run.control_rate_hz": 4000.0})
    log = runner.run(s, record_qpos=False).log
    v0 = analysis.lyapunov_along(log, design.ControlParameters(), rho=0.6)[0]
    initial = design.paper_initial_condition()
    expected = design.initial_lyapunov_value(design.ControlParameters(), initial, 0.6)
    assert v0 == pytest.approx(expected, rel=1e-9)
    assert v0 == pytest.approx(0.907, abs=1e-3)  # the notes' "about 0.9", not the paper's 0.2063


def test_ultimate_bound_matches_theorem_1_by_hand():
    p = design.ControlParameters()
    bound = analysis.ultimate_bound(p, gamma=6.78, rho=0.6, sigma=0.02, kappa0=0.1)
    varpi1 = min(1.0, 5.0, 0.5 * 0.6 / 2.0)
    varpi3 = 0.5 * 0.6 / 2.0 * 0.36 + 1 / (4 * 6.78)
    y = (0.01 + math.sqrt(0.01**2 + 4 * varpi1 * varpi3)) / (2 * varpi1)
    theta = np.array([[0.02 * 25 + 1 + 5, 0.02 * 5, 0], [0.02 * 5, 0.02, 0], [0, 0, 0.5]])
    psi_under = 0.5 * np.linalg.eigvalsh(theta)[0]
    assert bound.y == pytest.approx(y)
    assert bound.psi_under == pytest.approx(psi_under)
    assert bound.radius == pytest.approx(math.sqrt(4.3 / psi_under) * y)
