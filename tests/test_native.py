"""Kernels called through their address (`delta_arc._native`): as a linked call, or refused."""

import numba
import numpy as np
import pytest
from numba.core.errors import TypingError

from delta_arc._native import NativeKernel, NativeKernelType, call

VEC = numba.types.float64[::1]


@numba.njit
def scaled_sum(x, k, out):
    total = 0.0
    for i in range(x.shape[0]):
        out[i] = k * x[i]
        total += out[i]
    return total


@numba.njit
def refuses_negative(x, k, out):
    if k < 0.0:
        raise ValueError("k must not be negative")
    out[0] = k


@numba.njit
def through(fn, x, k, out):
    return call(fn, x, k, out)


@numba.njit
def linked(x, k, out):
    return scaled_sum(x, k, out)


def test_a_call_through_the_address_returns_and_writes_what_a_linked_call_does():
    fn = NativeKernel(scaled_sum, (VEC, numba.float64, VEC))
    assert fn.return_type == numba.float64 and isinstance(fn.numba_type, NativeKernelType)
    x = np.linspace(-1.0, 2.0, 7)
    out_a, out_b = np.empty(7), np.empty(7)
    assert through(fn, x, 0.3, out_a) == linked(x, 0.3, out_b)
    np.testing.assert_array_equal(out_a, out_b)


def test_an_exception_in_the_callee_reaches_the_caller():
    fn = NativeKernel(refuses_negative, (VEC, numba.float64, VEC))
    out = np.zeros(1)
    through(fn, np.zeros(1), 2.0, out)
    assert out[0] == 2.0
    with pytest.raises(ValueError, match="must not be negative"):
        through(fn, np.zeros(1), -1.0, out)


def test_arguments_of_other_types_than_compiled_for_are_refused_when_the_caller_compiles():
    fn = NativeKernel(scaled_sum, (VEC, numba.float64, VEC))
    with pytest.raises(TypingError, match=r"NativeKernel\[float64"):
        through(fn, np.zeros(3, dtype=np.float32), 1.0, np.zeros(3))  # the machine code reads f8


def test_a_kernel_of_another_arity_is_refused_with_its_signature():
    with pytest.raises(TypingError, match=r"scaled_sum\(x, k, out\)"):
        NativeKernel(scaled_sum, (VEC, numba.float64))
