"""Borrowed arrays (`delta_arc._borrow`): the same data, without numba's reference count."""

import numba
import numpy as np

from delta_arc._borrow import borrowed, borrowed_view, keep_alive


@numba.njit
def _through_borrowed(a, pair):
    a, pair = borrowed(a), borrowed(pair)
    first, second = pair
    a[1] = first[0] + second[0, 1]  # writes reach the caller's array
    second[0, 0] = a[0]
    return a[:2].sum() + first.shape[0] * 10.0 + second.shape[1] * 100.0


def test_a_borrowed_array_or_tuple_is_the_callers_data():
    a = np.array([1.0, 2.0, 3.0])
    pair = (np.array([4.0, 5.0]), np.array([[6.0, 7.0, 8.0]]))
    assert _through_borrowed(a, pair) == (1.0 + 11.0) + 20.0 + 300.0
    np.testing.assert_array_equal(a, [1.0, 11.0, 3.0])  # 4 + 7
    np.testing.assert_array_equal(pair[1], [[1.0, 7.0, 8.0]])


@numba.njit
def _carved(n):
    work = np.arange(float(n))
    block = borrowed_view(work, 2, (2, 3))  # work[2:8] as (2, 3), C order
    total = block[1, 0] * 100.0 + block[0, 2]
    keep_alive(work)
    return total


def test_a_borrowed_view_is_the_slice_in_c_order():
    assert _carved(8) == 5.0 * 100.0 + 4.0


@numba.njit
def _nested(outer):
    (a, (b, c)) = borrowed(outer)
    c[0] = a[0] + b[1]
    return c[0]


def test_a_tuple_of_arrays_and_tuples_is_borrowed_whole():
    outer = (np.array([1.0]), (np.array([0.0, 2.0]), np.zeros(1)))  # as the plant's arrays come
    assert _nested(outer) == 3.0
    assert outer[1][1][0] == 3.0
