"""``delta-arc design``: Table 2, one weight set, JSON output, the plot, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from delta_arc import design as dz
from delta_arc.cli import main


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["design", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_table2_json_lists_five_rows_with_the_documented_keys(capsys) -> None:
    code, out, _ = _run(capsys, "--table2", "--json")
    rows = json.loads(out)
    assert code == 0
    assert len(rows) == 5
    keys = {"beta", "gamma_opt", "J_min", "paper_gamma_opt", "paper_J_min"}
    for row, (beta, paper_gamma, paper_j) in zip(rows, dz.PAPER_TABLE2, strict=True):
        assert set(row) == keys
        assert tuple(row["beta"]) == beta
        assert (row["paper_gamma_opt"], row["paper_J_min"]) == (paper_gamma, paper_j)
        assert abs(row["gamma_opt"] - paper_gamma) <= 0.005
        assert abs(row["J_min"] - paper_j) <= 1e-3 * paper_j


def test_table2_plain_shows_every_row_beside_the_paper(capsys) -> None:
    code, out, _ = _run(capsys, "--table2")
    assert code == 0
    for beta, paper_gamma, paper_j in dz.PAPER_TABLE2:
        label = "(" + ", ".join(f"{b:g}" for b in beta) + ")"
        line = next(x for x in out.splitlines() if x.startswith(label + " "))
        assert f"{paper_gamma:.2f}" in line
        assert f"{paper_j:.2f}" in line
        assert "%" in line


def test_beta_json_matches_the_library_design(capsys) -> None:
    code, out, _ = _run(capsys, "--beta", "1", "1", "1", "--json")
    data = json.loads(out)
    expected = dz.design((1.0, 1.0, 1.0))
    assert code == 0
    assert data["mode"] == "paper"
    assert data["gamma_opt"] == pytest.approx(expected.gamma_opt)
    assert data["J_min"] == pytest.approx(expected.j_min)
    assert data["theorem4_bound"] == pytest.approx(expected.bound)
    assert data["constants"]["kappa"] == pytest.approx(29.655, abs=5e-4)


def test_beta_plain_prints_constants_omegas_gain_and_bound(capsys) -> None:
    code, out, _ = _run(capsys, "--beta", "1", "1", "1")
    assert code == 0
    for word in ("Psi_bar", "phi", "kappa", "D[V0]", "w1", "w6", "gamma_opt", "J_min", "Theorem 4"):
        assert word in out
    assert "6.77539" in out  # gamma_opt, printed as 6.78 in Table 2


def test_full_mode_reports_d_v0_from_the_initial_state(capsys) -> None:
    code, out, _ = _run(capsys, "--beta", "1", "1", "1", "--mode", "full", "--json")
    data = json.loads(out)
    assert code == 0
    assert data["mode"] == "full"
    assert data["D_V0"] == pytest.approx(dz.design((1, 1, 1), mode="full").d_v0)
    assert data["D_V0"] > 0.9


def test_beta_with_two_numbers_is_an_argparse_error(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["design", "--beta", "1", "1"])
    assert info.value.code == 2
    assert "--beta" in capsys.readouterr().err


def test_beta_and_table2_together_are_an_argparse_error(capsys) -> None:
    with pytest.raises(SystemExit) as info:
        main(["design", "--beta", "1", "1", "1", "--table2"])
    assert info.value.code == 2
    capsys.readouterr()


def test_non_positive_weight_exits_2_with_a_one_line_message(capsys) -> None:
    code, out, err = _run(capsys, "--beta", "1", "-1", "1")
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert "weights.beta2" in err


def test_plot_writes_a_non_trivial_png(capsys, tmp_path: Path) -> None:
    import matplotlib.image

    path = tmp_path / "j.png"
    code, _, err = _run(capsys, "--beta", "1", "1", "1", "--plot", str(path))
    assert code == 0
    assert str(path) in err
    assert path.stat().st_size > 10_000
    pixels = matplotlib.image.imread(path)
    assert pixels.ndim == 3
    assert float(np.std(pixels[..., :3])) > 0.05  # not a blank canvas


def test_plot_with_table2_is_an_error(capsys, tmp_path: Path) -> None:
    code, _, err = _run(capsys, "--table2", "--plot", str(tmp_path / "x.png"))
    assert code == 2
    assert "--beta" in err
    assert not (tmp_path / "x.png").exists()


def test_plot_to_an_unwritable_path_exits_2(capsys, tmp_path: Path) -> None:
    code, _, err = _run(capsys, "--plot", str(tmp_path / "missing" / "j.png"))
    assert code == 2
    assert "--plot" in err
