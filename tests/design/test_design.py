"""Lyapunov constants, omegas and the optimal robust gain (delta_arc.design)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial import Polynomial

from delta_arc import design as dz
from delta_arc.design.fuzzy import Crisp, Triangular
from delta_arc.errors import ConfigError, ShapeError
from delta_arc.robot.geometry import DeltaGeometry


@pytest.fixture(scope="module")
def constants() -> dz.LyapunovConstants:
    return dz.lyapunov_constants(dz.ControlParameters(), dz.PAPER_KAPPA0)


@pytest.fixture(scope="module")
def initial() -> dz.InitialCondition:
    return dz.paper_initial_condition()


# --- Lyapunov constants --------------------------------------------------------------------------


def test_lyapunov_constants_match_the_paper_for_kappa0_0_1(
    constants: dz.LyapunovConstants,
) -> None:
    assert constants.a_bar == pytest.approx(26.0)
    assert constants.psi_bar == pytest.approx(4.3, abs=1e-12)
    assert constants.phi == pytest.approx(0.145, abs=1e-12)
    assert constants.kappa == pytest.approx(29.655, abs=5e-4)
    assert round(constants.kappa, 2) == dz.PAPER_KAPPA  # printed as 29.66
    assert constants.theta(0.6) == pytest.approx(0.059)


def test_scalar_gains_broadcast_to_all_joints() -> None:
    assert dz.ControlParameters(a=5.0) == dz.ControlParameters(a=(5.0, 5.0, 5.0))


def test_strict_leakage_bound_uses_v3_in_phi_only() -> None:
    strict = dz.lyapunov_constants(leakage_bound="strict")
    assert strict.phi == pytest.approx(0.5 * 0.1 / 2.0 - 0.005)
    assert strict.theta_rho2 == pytest.approx(0.15)  # theta keeps the upper bound v2 + v3
    assert strict.kappa > dz.lyapunov_constants().kappa


def test_phi_not_positive_raises_naming_eps_and_the_smallest_term() -> None:
    with pytest.raises(ConfigError) as info:
        dz.lyapunov_constants(dz.ControlParameters(eps=0.4))
    message = str(info.value)
    assert info.value.field == "phi"
    assert "control.eps below 0.3" in message
    assert "leakage/(2 v1)" in message


def test_strict_bound_without_constant_leakage_raises_asking_for_v3() -> None:
    with pytest.raises(ConfigError, match="leakage/"):
        dz.lyapunov_constants(dz.ControlParameters(v3=0.0), leakage_bound="strict")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"a": (5.0, 0.0, 5.0)}, "control.a[1]"),
        ({"d": -1.0}, "control.d[0]"),
        ({"eps": 0.0}, "control.eps"),
        ({"v1": 0.0}, "control.v1"),
        ({"v2": -0.5}, "control.v2"),
    ],
)
def test_invalid_control_parameter_raises_naming_it(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        dz.ControlParameters(**kwargs)
    assert info.value.field == field


def test_non_positive_kappa0_raises() -> None:
    with pytest.raises(ConfigError, match="kappa0"):
        dz.lyapunov_constants(kappa0=0.0)


class _FakeModel:
    """M(delta) = diag(1 + |delta|) so that |M| = 1 + max |delta_i|."""

    def mass_matrix(self, delta: np.ndarray) -> np.ndarray:
        return np.diag(1.0 + np.abs(delta))


def test_kappa0_from_nominal_is_the_largest_spectral_norm() -> None:
    configurations = np.array([[0.1, 0.2, 0.3], [0.0, -0.9, 0.4], [0.5, 0.5, 0.5]])
    assert dz.kappa0_from_nominal(_FakeModel(), configurations) == pytest.approx(1.9)
    assert dz.kappa0_from_nominal(_FakeModel(), [0.2, 0.0, 0.0]) == pytest.approx(1.2)


def test_kappa0_from_nominal_rejects_a_bad_mass_matrix() -> None:
    class Bad:
        def mass_matrix(self, delta: np.ndarray) -> np.ndarray:
            return np.eye(2)

    with pytest.raises(ShapeError):
        dz.kappa0_from_nominal(Bad(), np.zeros((2, 3)))


# --- omegas --------------------------------------------------------------------------------------


def test_paper_mode_omegas_match_the_printed_ones_to_their_rounding(
    constants: dz.LyapunovConstants,
) -> None:
    omegas = dz.omegas_paper(constants, rho=dz.PAPER_RHO, d_v0=0.20629)
    for computed, printed in zip(omegas.as_tuple(), dz.PAPER_OMEGAS, strict=True):
        assert abs(computed - printed) <= 0.005 + 1e-12


def test_omega_integrands_are_the_expansion_of_j1_and_j2(constants) -> None:
    # J1 = D[kappa/2 (V0 - kappa theta - kappa/(4 gamma))^2],
    # J2 = D[(kappa theta + kappa/(4 gamma))^2]
    k, th, v0, g = constants.kappa, 0.07, 0.3, 2.5
    w1, w2, w3, w4, w5, w6 = (float(x) for x in dz.omega_integrands(k, th, v0))
    assert w1 + w2 / g + w3 / g**2 == pytest.approx(k / 2 * (v0 - k * th - k / (4 * g)) ** 2)
    assert w4 + w5 / g + w6 / g**2 == pytest.approx((k * th + k / (4 * g)) ** 2)


def test_full_mode_omegas_equal_closed_form_triangle_moments(constants, initial) -> None:
    params = dz.ControlParameters()
    v0_at_zero = float(dz.initial_lyapunov_value(params, initial, 0.0))
    rho_hat, v1 = initial.rho_hat, params.v1
    # V0(rho) and theta(rho) as polynomials in rho; D of a polynomial is a sum of moments.
    v0 = Polynomial([v0_at_zero, -rho_hat / v1, 0.5 / v1])
    theta = Polynomial([constants.theta_offset, 0.0, constants.theta_rho2])
    k = constants.kappa
    integrands = [
        k * v0**2 / 2 - k**2 * v0 * theta + k**3 * theta**2 / 2,
        k**3 * theta / 4 - k**2 * v0 / 4,
        Polynomial([k**3 / 32]),
        k**2 * theta**2,
        k**2 * theta / 2,
        Polynomial([k**2 / 16]),
    ]
    rho = dz.PAPER_RHO
    expected = [sum(c * rho.moment(j) for j, c in enumerate(p.coef)) for p in integrands]
    omegas = dz.omegas_full(constants, params, initial, rho=rho)
    assert omegas.as_tuple() == pytest.approx(expected, rel=1e-12)


def test_full_mode_with_a_crisp_rho_equals_paper_mode_with_that_v0(constants, initial) -> None:
    params = dz.ControlParameters()
    v0 = float(dz.initial_lyapunov_value(params, initial, 0.6))
    full = dz.omegas_full(constants, params, initial, rho=Crisp(0.6))
    paper = dz.omegas_paper(constants, rho=0.6, d_v0=v0)
    assert full.as_tuple() == pytest.approx(paper.as_tuple(), rel=1e-12)


def test_v0_from_the_paper_initial_state_is_about_0_9_not_the_paper_0_206(initial) -> None:
    params = dz.ControlParameters()
    v0 = float(dz.initial_lyapunov_value(params, initial, 0.6))
    assert v0 == pytest.approx(0.9071, abs=1e-3)  # paper-notes: "about 0.9"
    fuzzy_v0 = dz.design((1, 1, 1), mode="full").d_v0
    assert fuzzy_v0 == pytest.approx(0.9221, abs=1e-3)
    assert fuzzy_v0 > 4 * dz.PAPER_D_V0


def test_inertia_bound_kappa0_gives_an_upper_bound_of_v0(initial) -> None:
    params = dz.ControlParameters()
    bounded = dataclasses.replace(initial, inertia=None)
    exact = dz.initial_lyapunov_value(params, initial, 0.6)
    upper = dz.initial_lyapunov_value(params, bounded, 0.6, kappa0=dz.PAPER_KAPPA0)
    assert np.linalg.norm(initial.inertia, 2) <= dz.PAPER_KAPPA0  # Assumption 2 holds here
    assert upper > exact
    with pytest.raises(ConfigError, match="kappa0"):
        dz.initial_lyapunov_value(params, bounded, 0.6)


def test_paper_initial_condition_is_the_error_to_the_desired_path_at_t0(initial) -> None:
    geo = DeltaGeometry()
    delta_d = np.full(3, dz.PAPER_INITIAL_DELTA) - initial.r
    np.testing.assert_allclose(geo.forward_kinematics(delta_d), [0.1, 0.0, -0.4], atol=1e-12)
    # delta_d_dot(0) by a central difference of the IK along p_d(t).
    h = 1e-6

    def path(t: float) -> np.ndarray:
        return np.array([0.1 * math.cos(t), 0.1 * math.sin(t), -(0.4 + 0.02 * t / math.pi)])

    rate = (geo.inverse_kinematics(path(h)) - geo.inverse_kinematics(path(-h))) / (2 * h)
    np.testing.assert_allclose(-initial.r_dot, rate, atol=1e-8)
    m = initial.inertia
    np.testing.assert_allclose(m, m.T)
    assert np.linalg.eigvalsh(m)[0] > 0.0


def test_paper_initial_condition_takes_a_mass_model() -> None:
    initial = dz.paper_initial_condition(mass_model=_FakeModel())
    np.testing.assert_allclose(initial.inertia, np.diag(np.full(3, 1.3322)))


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"r": np.zeros(2)}, ShapeError),
        ({"rho_hat": 0.0}, ConfigError),
        ({"inertia": np.eye(2)}, ShapeError),
        ({"inertia": np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])}, ConfigError),
        ({"inertia": -np.eye(3)}, ConfigError),
    ],
)
def test_invalid_initial_condition_raises(kwargs: dict, error: type) -> None:
    base = {"r": np.zeros(3), "r_dot": np.zeros(3), "rho_hat": 0.02}
    with pytest.raises(error):
        dz.InitialCondition(**{**base, **kwargs})


# --- the optimal gain ----------------------------------------------------------------------------


@pytest.mark.parametrize(("beta", "paper_gamma", "paper_j"), dz.PAPER_TABLE2, ids=str)
def test_table2_rows_match_paper_within_tolerance(beta, paper_gamma, paper_j) -> None:
    result = dz.design(beta)
    assert abs(result.gamma_opt - paper_gamma) <= 0.005
    assert round(result.gamma_opt, 2) == paper_gamma  # the printed value is the rounded one
    assert abs(result.j_min - paper_j) <= 1e-3 * paper_j
    assert result.gamma_opt > result.bound


def test_compare_table2_returns_the_five_rows_in_order() -> None:
    rows = dz.compare_table2()
    assert [r.beta for r in rows] == [b for b, _, _ in dz.PAPER_TABLE2]
    assert max(abs(r.gamma_diff) for r in rows) <= 0.005
    assert max(abs(r.j_min_rel_diff) for r in rows) <= 1e-3


@pytest.mark.parametrize("beta", [b for b, _, _ in dz.PAPER_TABLE2], ids=str)
def test_brentq_and_numpy_roots_agree(beta, constants) -> None:
    omegas = dz.omegas_paper(constants)
    by_bracket = dz.optimal_gain(beta, omegas, method="brentq")
    by_roots = dz.optimal_gain(beta, omegas, method="roots")
    assert by_bracket == pytest.approx(by_roots, rel=1e-10)


def test_own_brentq_finds_scipys_root_bit_for_bit() -> None:
    from scipy import optimize

    from delta_arc.design.optimal import brentq

    rng = np.random.default_rng(7)
    eps4 = 4 * np.finfo(float).eps
    for i in range(2000):  # quartics like eq. 71's over six decades, tight and loose tolerances
        lead, linear, constant = 10 ** rng.uniform(-3, 3, 3)

        def f(g, lead=lead, linear=linear, constant=constant):
            return lead * g**4 - linear * g - constant

        low = 0.0 if i % 3 == 0 else math.cbrt(linear / (4 * lead)) * rng.uniform(0, 1)
        high = 1.0 + max(linear, constant) / lead
        xtol, rtol = ((1e-14, eps4), (2e-12, eps4), (1e-6, 1e-3))[i % 3]
        theirs = optimize.brentq(f, low, high, xtol=xtol, rtol=rtol)
        assert brentq(f, low, high, xtol=xtol, rtol=rtol) == theirs
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0, xtol=1e-12, rtol=eps4)


def test_design_result_parts_add_up_and_serialise_to_json() -> None:
    result = dz.design((1.0, 2.0, 3.0))
    b1, b2, b3 = result.weights.as_tuple()
    assert b1 * result.j1 + b2 * result.j2 + b3 * result.j3 == pytest.approx(result.j_min)
    assert result.j3 == pytest.approx(result.gamma_opt**2)
    data = json.loads(json.dumps(result.to_dict()))
    assert data["gamma_opt"] == pytest.approx(result.gamma_opt)
    assert set(data["omegas"]) == {"w1", "w2", "w3", "w4", "w5", "w6"}
    assert data["constants"]["Psi_bar"] == pytest.approx(4.3)
    full = json.loads(json.dumps(dz.design((1, 1, 1), mode="full").to_dict()))
    assert len(full["initial"]["inertia"]) == 3


def test_slope_matches_a_finite_difference_of_j(constants) -> None:
    omegas = dz.omegas_paper(constants)
    g, h = 4.0, 1e-5
    fd = (
        dz.performance_index(g + h, (1, 2, 3), omegas)
        - dz.performance_index(g - h, (1, 2, 3), omegas)
    ) / (2 * h)
    assert dz.performance_index_slope(g, (1, 2, 3), omegas) == pytest.approx(fd, rel=1e-7)


def test_non_positive_weight_raises_naming_it_and_theorem4() -> None:
    with pytest.raises(ConfigError) as info:
        dz.design((1.0, 0.0, 1.0))
    assert info.value.field == "weights.beta2"
    assert "Theorem 4" in str(info.value)
    with pytest.raises(ShapeError):
        dz.design((1.0, 1.0))


def test_omegas_w3_and_w6_must_be_positive() -> None:
    with pytest.raises(ConfigError, match="kappa > 0"):
        dz.Omegas(1.0, 1.0, 0.0, 1.0, 1.0, 1.0)
    with pytest.raises(ConfigError, match="omegas.w4"):
        dz.Omegas(1.0, 1.0, 1.0, -1.0, 1.0, 1.0)


def test_negative_w2_keeps_a_unique_minimum_and_a_vacuous_bound() -> None:
    omegas = dz.Omegas(10.0, -50.0, 5.0, 1.0, 1.0, 1.0)
    weights = (1.0, 1.0, 1.0)
    gamma = dz.optimal_gain(weights, omegas)
    assert dz.theorem4_bound(weights, omegas) == 0.0
    assert gamma == pytest.approx(dz.optimal_gain(weights, omegas, method="roots"), rel=1e-10)
    grid = np.geomspace(1e-2, 1e2, 2001)
    assert grid[np.argmin(dz.performance_index(grid, weights, omegas))] == pytest.approx(
        gamma, rel=1e-2
    )


def test_unknown_mode_lists_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match="'paper', 'full'"):
        dz.design((1, 1, 1), mode="exact")


def _sign_changes(coeffs: np.ndarray) -> int:
    signs = np.sign(coeffs[coeffs != 0.0])
    return int(np.sum(signs[1:] != signs[:-1]))


positive = st.floats(1e-3, 1e3)


@given(
    beta=st.tuples(positive, positive, positive),
    w=st.tuples(st.floats(0.0, 1e3), positive, positive, st.floats(0.0, 1e3), positive, positive),
)
@settings(max_examples=200, deadline=None)
def test_exactly_one_positive_stationary_point_and_it_is_the_minimum(beta, w) -> None:
    omegas = dz.Omegas(*w)
    coeffs = dz.stationary_quartic(beta, omegas)
    # Descartes: one sign change means exactly one positive root; numpy.roots agrees.
    assert _sign_changes(coeffs) == 1
    roots = np.roots(coeffs)
    real_positive = roots[(np.abs(roots.imag) <= 1e-9 * np.abs(roots)) & (roots.real > 0)]
    assert len(real_positive) == 1

    gamma = dz.optimal_gain(beta, omegas)
    assert gamma == pytest.approx(real_positive[0].real, rel=1e-8)
    assert gamma > dz.theorem4_bound(beta, omegas)
    # dJ/dgamma vanishes there, relative to the size of its terms.
    b1, b2, b3 = beta
    terms = [b1 * w[1] / gamma**2, 2 * b1 * w[2] / gamma**3, b2 * w[4] / gamma**2]
    terms += [2 * b2 * w[5] / gamma**3, 2 * b3 * gamma]
    assert abs(dz.performance_index_slope(gamma, beta, omegas)) <= 1e-9 * sum(terms)
    j_min = dz.performance_index(gamma, beta, omegas)
    for factor in (0.9, 1.1):
        assert dz.performance_index(gamma * factor, beta, omegas) > j_min


def test_plot_draws_j_and_its_three_parts() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    try:
        dz.plot_performance_index(dz.design((1, 1, 1)), ax)
        assert len(ax.get_lines()) >= 6  # J, three parts, gamma_opt line and marker
        assert ax.get_xscale() == "log"
    finally:
        plt.close(fig)


def test_paper_targets_are_constants_not_outputs() -> None:
    assert isinstance(dz.PAPER_RHO, Triangular)
    assert len(dz.PAPER_TABLE2) == 5
    assert dz.design((1, 1, 1)).omegas.as_tuple() != dz.PAPER_OMEGAS
