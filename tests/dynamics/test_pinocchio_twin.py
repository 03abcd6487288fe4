"""The compiled twin of the Pinocchio reduction, and the kernels' parameter layouts."""

import math

import numpy as np
import pytest

from delta_arc.control import ARCParameters
from delta_arc.control.arc import ARC_FIELDS
from delta_arc.dynamics.plants.mujoco import closure_error
from delta_arc.dynamics.uncertainty import UNCERTAINTY_FIELDS, Uncertainty, uncertainty_params
from delta_arc.robot.geometry import DeltaGeometry
from delta_arc.robot.kinematics import GEOMETRY_FIELDS, geometry_params


def test_parameter_arrays_follow_their_documented_layouts():
    assert len(geometry_params(DeltaGeometry())) == len(GEOMETRY_FIELDS)
    assert len(uncertainty_params(Uncertainty())) == len(UNCERTAINTY_FIELDS)
    prm = ARCParameters(gamma=3.5).array(Uncertainty().nominal())
    assert len(prm) == len(ARC_FIELDS) + len(UNCERTAINTY_FIELDS)
    named = dict(zip(ARC_FIELDS, prm, strict=False))
    assert (named["gamma"], named["a"], named["integrator_exact"]) == (3.5, 5.0, 1.0)


def test_loop_closure_error_is_the_largest_gap_and_keeps_a_nan():
    rows = np.arange(6, dtype=np.int64)
    gaps = np.array([3.0, 4.0, 0.0, 0.0, 1.0, 0.0])
    assert closure_error(gaps, rows) == 5.0
    for first in (True, False):
        bad = gaps.copy()
        bad[0 if first else 4] = math.nan
        assert math.isnan(closure_error(bad, rows))


# --- the compiled twin of the Pinocchio reduction -------------------------------------------------


@pytest.fixture(scope="module", params=["lumped", "distributed"])
def pin_model(request):
    from delta_arc.dynamics.nominal import PinocchioNominal

    return PinocchioNominal(request.param)


def assert_twin_equals_pinocchio(model, delta, rate):
    twin, ref = model.terms_compiled(delta, rate), model.terms(delta, rate)
    for name, a, b in zip(("M", "C", "G"), twin, ref, strict=True):
        # Measured: 4e-15 relative (rounding of a different summation order).
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max(), err_msg=name)


def test_compiled_twin_equals_pinocchio_over_the_workspace(pin_model):
    rng = np.random.default_rng(1)
    for _ in range(20):
        delta = 0.3322 + rng.uniform(-0.4, 0.4, 3)
        assert_twin_equals_pinocchio(pin_model, delta, rng.uniform(-3.0, 3.0, 3))


def test_compiled_twin_follows_a_new_platform_mass(pin_model):
    delta, rate = np.array([0.2, 0.4, 0.3]), np.array([1.0, -0.5, 0.2])
    before = pin_model.terms_compiled(delta, rate).mass_matrix
    form = pin_model.compiled()
    assert pin_model.compiled() is form  # kept between calls
    pin_model.set_platform_mass(0.6)
    try:
        assert pin_model.compiled() is not form  # rebuilt on the new arrays
        assert_twin_equals_pinocchio(pin_model, delta, rate)
        assert not np.allclose(pin_model.terms_compiled(delta, rate).mass_matrix, before)
    finally:
        pin_model.set_platform_mass(0.3)


def test_compiled_twin_refuses_what_pinocchio_refuses(pin_model):
    from delta_arc.errors import ConfigurationOutsideWorkspace

    outside = np.array([1.7, 0.3, 0.3])  # above delta_max
    with pytest.raises(ConfigurationOutsideWorkspace) as twin:
        pin_model.terms_compiled(outside, np.zeros(3))
    with pytest.raises(ConfigurationOutsideWorkspace) as ref:
        pin_model.terms(outside, np.zeros(3))
    assert twin.value.reason == ref.value.reason


def test_compiled_twin_counts_a_massless_body_with_rotational_inertia():
    import pinocchio as pin

    from delta_arc.dynamics.nominal import PinocchioNominal
    from delta_arc.robot import mjcf

    model = PinocchioNominal("lumped")
    arm = model.model.getJointId(mjcf.ACTIVE_JOINTS[0])
    model.model.inertias[arm] = pin.Inertia(0.0, np.zeros(3), np.diag([1e-3, 2e-3, 3e-3]))
    model.set_platform_mass(model.platform_mass)  # drops the exported arrays: re-exported
    assert_twin_equals_pinocchio(model, np.array([0.2, 0.4, 0.3]), np.array([1.0, -0.5, 0.2]))


def test_the_twins_views_are_its_scratch_in_c_order_and_the_scratch_is_checked():
    import numba

    from delta_arc._borrow import keep_alive
    from delta_arc.dynamics.nominal import pinocchio_twin as tw

    @numba.njit
    def carve(n):
        work = np.zeros(n)
        head, at = tw._take(work, 0, (1,))
        block, at = tw._take(work, at, (2, 3))
        tw._carved(work, at)
        head[0], block[1, 2] = 1.0, 5.0
        keep_alive(work)
        return work

    np.testing.assert_array_equal(carve(7), [1.0, 0, 0, 0, 0, 0, 5.0])  # row 1, column 2
    with pytest.raises(IndexError, match="scratch"):
        carve(6)


def _loop_block(rng, loops: int, shared: int) -> np.ndarray:
    """A loop-closure block's pattern: each loop's 3 rows on its 2 own columns and the shared."""
    n = 2 * loops + shared
    a = np.zeros((3 * loops, n))
    for loop in range(loops):
        rows = slice(3 * loop, 3 * loop + 3)
        a[rows, 2 * loop : 2 * loop + 2] = rng.normal(size=(3, 2))
        a[rows, 2 * loops :] = rng.normal(size=(3, shared)) * (rng.random((3, shared)) < 0.7)
    return a


def test_the_masked_lu_does_the_dense_elimination_operation_for_operation():
    """`_lu_factor` visits only entries that may be nonzero: the same LU and solutions, bit for bit.

    On loop-closure patterns (the Delta's: 6 loops, 6 shared joints) and dense systems, against
    the dense loops it replaces; a singular block is refused by both; a system larger than the
    bit masks takes the dense loops.
    """
    from delta_arc.dynamics.nominal import pinocchio_twin as tw

    rng = np.random.default_rng(3)
    cases = [_loop_block(rng, 6, 6) for _ in range(20)]
    cases += [rng.normal(size=(9, 9)) for _ in range(5)]
    cases.append(rng.normal(size=(tw._MASK_BITS + 2, tw._MASK_BITS + 2)))
    for a in cases:
        n = a.shape[0]
        b = rng.normal(size=(n, 3))
        lu, piv, x = a.copy(), np.zeros(4 * n, np.int64), b.copy()
        lu_d, piv_d, x_d = a.copy(), np.zeros(4 * n, np.int64), b.copy()
        assert tw._lu_factor(lu, piv) and tw._lu_factor_dense(lu_d, piv_d)
        tw._lu_solve(lu, piv, x)
        tw._lu_solve_dense(lu_d, piv_d, x_d)
        np.testing.assert_array_equal(lu, lu_d)
        np.testing.assert_array_equal(piv[:n], piv_d[:n])
        np.testing.assert_array_equal(x, x_d)
        np.testing.assert_allclose(a @ x, b, atol=1e-9)  # and it solves the system
    singular = _loop_block(rng, 6, 6)
    singular[:, 13] = 0.0  # a shared joint no loop constrains
    assert not tw._lu_factor(singular.copy(), np.zeros(4 * 18, np.int64))
    assert not tw._lu_factor_dense(singular.copy(), np.zeros(4 * 18, np.int64))
