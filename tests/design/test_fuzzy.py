"""Membership functions, alpha cuts and the D-operation (delta_arc.design.fuzzy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from delta_arc.design.fuzzy import (
    METHODS,
    Crisp,
    FuzzySet,
    Trapezoidal,
    Triangular,
    TruncatedGaussian,
    d_operation,
    d_operation_product,
)
from delta_arc.errors import ConfigError, ShapeError

PAPER_RHO = Triangular(0.0, 0.6, 1.2)
PAPER_UNCERTAINTY = Triangular(0.0, 0.8, 1.6)

SETS: list[FuzzySet] = [
    PAPER_RHO,
    Triangular(-1.0, -1.0, 2.0),  # right-angled: peak at the left end
    Trapezoidal(0.0, 1.0, 2.0, 4.0),
    Trapezoidal(0.0, 0.0, 1.0, 1.0),  # a crisp interval
    TruncatedGaussian(0.3, 0.2, 0.0, 1.0),
]

finite = st.floats(-10.0, 10.0, allow_nan=False)


@st.composite
def triangles(draw: st.DrawFn) -> Triangular:
    low = draw(finite)
    width = draw(st.floats(1e-2, 10.0))
    frac = draw(st.floats(0.0, 1.0))
    return Triangular(low, low + frac * width, low + width)


# --- closed forms --------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_paper_rho_set_has_mean_0_6_and_second_moment_0_42(method: str) -> None:
    assert d_operation(lambda x: x, PAPER_RHO, method=method) == pytest.approx(0.6, abs=1e-12)
    assert d_operation(lambda x: x**2, PAPER_RHO, method=method) == pytest.approx(0.42, abs=1e-12)
    assert PAPER_UNCERTAINTY.mean() == pytest.approx(0.8)


@pytest.mark.parametrize("method", METHODS)
@given(tri=triangles())
@settings(max_examples=30, deadline=None)
def test_triangle_mean_and_second_moment_match_closed_forms(method: str, tri: Triangular) -> None:
    scale = 1.0 + tri.low**2 + tri.high**2
    assert d_operation(lambda x: x, tri, method=method) == pytest.approx(tri.mean(), abs=1e-10)
    assert d_operation(lambda x: x**2, tri, method=method) == pytest.approx(
        tri.second_moment(), abs=1e-10 * scale
    )


@given(tri=triangles(), k=st.integers(0, 6))
@settings(max_examples=60, deadline=None)
def test_triangle_moment_is_exact_for_polynomials(tri: Triangular, k: int) -> None:
    # Gauss-Legendre on each linear piece of mu is exact for x^k; so is the closed form.
    scale = max(1.0, abs(tri.low), abs(tri.high)) ** k
    assert d_operation(lambda x: x**k, tri, nodes=4) == pytest.approx(
        tri.moment(k), abs=1e-11 * scale
    )
    assert tri.moment(1) == pytest.approx(tri.mean(), abs=1e-11 * scale)
    assert tri.moment(2) == pytest.approx(tri.second_moment(), abs=1e-10 * (1 + scale))


@pytest.mark.parametrize("method", METHODS)
def test_trapezoid_mean_and_area_match_closed_forms(method: str) -> None:
    trap = Trapezoidal(0.0, 1.0, 2.0, 4.0)
    assert trap.area() == pytest.approx(2.5)
    assert trap.mean() == pytest.approx((16 + 8 + 4 - 1) / (3 * 5))
    assert d_operation(lambda x: x, trap, method=method) == pytest.approx(trap.mean(), abs=1e-12)


def test_truncated_gaussian_mean_and_area_match_closed_forms() -> None:
    bell = TruncatedGaussian(0.3, 0.2, 0.0, 1.0)
    assert FuzzySet.area(bell) == pytest.approx(bell.area(), rel=1e-12)  # quad vs erf
    assert d_operation(lambda x: x, bell) == pytest.approx(bell.mean(), abs=1e-14)
    assert d_operation(lambda x: x, bell, method="quad") == pytest.approx(bell.mean(), abs=1e-14)
    # The alpha cuts' ends have a sqrt singularity at alpha = 1: only algebraic convergence.
    assert d_operation(lambda x: x, bell, method="alpha_cuts") == pytest.approx(
        bell.mean(), abs=1e-6
    )


@pytest.mark.parametrize("fuzzy_set", SETS, ids=repr)
def test_methods_agree_on_a_smooth_function(fuzzy_set: FuzzySet) -> None:
    values = [d_operation(np.cos, fuzzy_set, method=m) for m in METHODS]
    assert values == pytest.approx([values[0]] * 3, abs=1e-6)


# --- membership and alpha cuts -------------------------------------------------------------------


@pytest.mark.parametrize("fuzzy_set", SETS, ids=repr)
def test_mu_is_vectorised_in_unit_interval_and_zero_outside_support(fuzzy_set: FuzzySet) -> None:
    low, high = fuzzy_set.support
    x = np.linspace(low - 1.0, high + 1.0, 401).reshape(1, 401)
    mu = fuzzy_set.mu(x)
    assert mu.shape == x.shape
    assert np.all((mu >= 0.0) & (mu <= 1.0))
    assert np.all(mu[(x < low) | (x > high)] == 0.0)
    assert mu.max() == pytest.approx(1.0, abs=1e-2)  # the grid passes close to the peak


@pytest.mark.parametrize("fuzzy_set", SETS, ids=repr)
def test_alpha_cuts_are_nested_and_their_ends_have_grade_alpha(fuzzy_set: FuzzySet) -> None:
    alphas = np.linspace(0.0, 1.0, 11)
    cuts = [fuzzy_set.alpha_cut(a) for a in alphas]
    assert cuts[0] == pytest.approx(fuzzy_set.support)
    for (lo0, hi0), (lo1, hi1) in zip(cuts[:-1], cuts[1:], strict=True):
        assert lo0 <= lo1 <= hi1 <= hi0
    for alpha, (lo, hi) in zip(alphas[1:], cuts[1:], strict=True):
        assert np.all(fuzzy_set.mu(np.array([lo, hi])) >= alpha - 1e-12)


@pytest.mark.parametrize("fuzzy_set", SETS, ids=repr)
def test_decomposition_theorem_area_is_integral_of_cut_lengths(fuzzy_set: FuzzySet) -> None:
    alphas = np.linspace(0.0, 1.0, 20001)
    lengths = np.array([np.subtract(*fuzzy_set.alpha_cut(a)[::-1]) for a in alphas])
    area_from_cuts = float(np.sum(0.5 * (lengths[1:] + lengths[:-1]) * np.diff(alphas)))
    assert area_from_cuts == pytest.approx(fuzzy_set.area(), rel=1e-4)


def test_triangle_alpha_cut_is_linear_in_alpha() -> None:
    assert PAPER_RHO.alpha_cut(0.5) == pytest.approx((0.3, 0.9))
    assert PAPER_RHO.alpha_cut(1.0) == pytest.approx((0.6, 0.6))


def test_quadrature_weights_are_a_probability_vector_and_read_only() -> None:
    x, w = PAPER_RHO.quadrature(8)
    assert x.shape == w.shape == (16,)
    assert np.all(w >= 0.0)
    assert w.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError):
        w[0] = 1.0


# --- D-operation properties ----------------------------------------------------------------------


@given(value=finite, a=finite, b=finite)
def test_d_of_a_crisp_set_is_the_value(value: float, a: float, b: float) -> None:
    crisp = Crisp(value)
    for method in METHODS:
        assert d_operation(lambda x: a * x + b * x**2, crisp, method=method) == pytest.approx(
            a * value + b * value**2
        )
    assert crisp.mean() == value
    assert crisp.alpha_cut(0.3) == (value, value)


@given(tri=triangles(), a=finite, b=finite)
@settings(max_examples=50, deadline=None)
def test_d_is_linear_in_f(tri: Triangular, a: float, b: float) -> None:
    f, g = np.sin, np.exp
    combined = d_operation(lambda x: a * f(x) + b * g(x), tri)
    separate = a * d_operation(f, tri) + b * d_operation(g, tri)
    assert combined == pytest.approx(separate, rel=1e-12, abs=1e-9)


@given(tri=triangles(), c=finite)
@settings(max_examples=30, deadline=None)
def test_d_of_a_constant_is_the_constant_and_mean_lies_in_support(
    tri: Triangular, c: float
) -> None:
    assert d_operation(lambda x: c, tri) == pytest.approx(c)
    assert tri.low - 1e-12 <= d_operation(lambda x: x, tri) <= tri.high + 1e-12


def test_product_d_of_a_function_of_one_variable_equals_its_d_operation() -> None:
    value = d_operation_product(lambda r, u: r**2 + 0 * u, [PAPER_RHO, PAPER_UNCERTAINTY])
    assert value == pytest.approx(0.42, abs=1e-12)


def test_product_d_factorises_for_a_separable_function() -> None:
    bell = TruncatedGaussian(0.3, 0.2, 0.0, 1.0)
    value = d_operation_product(
        lambda r, u, g: r * u * np.cos(g), [PAPER_RHO, PAPER_UNCERTAINTY, bell]
    )
    assert value == pytest.approx(0.6 * 0.8 * d_operation(np.cos, bell), rel=1e-12)


def test_product_d_with_a_crisp_variable_substitutes_it() -> None:
    value = d_operation_product(lambda r, c: r + c, [PAPER_RHO, Crisp(2.0)])
    assert value == pytest.approx(2.6)


def test_product_grid_too_large_raises_with_a_hint() -> None:
    with pytest.raises(ConfigError, match="fewer nodes"):
        d_operation_product(lambda *x: 0.0, [PAPER_RHO] * 6, nodes=16)


# --- errors --------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Triangular(1.0, 1.0, 1.0), "Triangular.high"),
        (lambda: Triangular(2.0, 1.5, 1.0), "Triangular.high"),
        (lambda: Triangular(0.0, 1.5, 1.0), "Triangular.peak"),
        (lambda: Triangular(0.0, math.nan, 1.0), "Triangular.peak"),
        (lambda: Trapezoidal(0.0, 2.0, 1.0, 3.0), "Trapezoidal"),
        (lambda: Trapezoidal(1.0, 1.0, 1.0, 1.0), "Trapezoidal.d"),
        (lambda: TruncatedGaussian(0.5, -0.1, 0.0, 1.0), "TruncatedGaussian.sigma"),
        (lambda: TruncatedGaussian(1.5, 0.1, 0.0, 1.0), "TruncatedGaussian.peak"),
        (lambda: TruncatedGaussian(0.5, 0.1, 1.0, 1.0), "TruncatedGaussian.high"),
        (lambda: Crisp(math.inf), "Crisp.value"),
    ],
)
def test_invalid_set_raises_config_error_naming_the_field(make, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        make()
    assert info.value.field == field
    assert field in str(info.value)


def test_empty_support_message_suggests_crisp() -> None:
    with pytest.raises(ConfigError, match=r"Crisp\(value\)"):
        Triangular(0.5, 0.5, 0.5)


def test_alpha_outside_unit_interval_raises() -> None:
    with pytest.raises(ConfigError, match="alpha"):
        PAPER_RHO.alpha_cut(1.5)


def test_unknown_method_lists_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match="'gauss', 'quad', 'alpha_cuts'"):
        d_operation(lambda x: x, PAPER_RHO, method="simpson")


def test_f_with_a_mismatched_output_shape_raises_shape_error() -> None:
    with pytest.raises(ShapeError):
        d_operation(lambda x: np.ones(3), PAPER_RHO)


def test_f_that_is_not_finite_on_the_support_raises() -> None:
    with pytest.raises(ConfigError, match="finite"):
        d_operation(lambda x: np.where(x > 0.5, np.nan, x), PAPER_RHO)
