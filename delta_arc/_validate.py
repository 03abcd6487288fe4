"""Small checks shared by the frozen configuration values and the array entry points."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from delta_arc.errors import ConfigError, ShapeError


def finite(field: str, value: float) -> float:
    """Returns ``value`` as float if it is finite, else raises ConfigError."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, value, "a real number") from None
    if not math.isfinite(x):
        raise ConfigError(field, value, "a finite number")
    return x


def positive(field: str, value: float) -> float:
    """Returns ``value`` as float if it is finite and > 0, else raises ConfigError."""
    x = finite(field, value)
    if x <= 0.0:
        raise ConfigError(field, value, "> 0")
    return x


def non_negative(field: str, value: float) -> float:
    """Returns ``value`` as float if it is finite and >= 0, else raises ConfigError."""
    x = finite(field, value)
    if x < 0.0:
        raise ConfigError(field, value, ">= 0")
    return x


def in_range(field: str, value: float, low: float, high: float) -> float:
    """Returns ``value`` as float if ``low <= value <= high``, else raises ConfigError."""
    x = finite(field, value)
    if not low <= x <= high:
        raise ConfigError(field, value, f"in [{low:g}, {high:g}]")
    return x


def one_of(field: str, value: Any, allowed: tuple[str, ...]) -> str:
    """Returns ``value`` if it is one of ``allowed``, else raises ConfigError listing them."""
    if value not in allowed:
        raise ConfigError(field, value, "one of " + ", ".join(repr(a) for a in allowed))
    return str(value)


def vector(name: str, value: Any, size: int = 3) -> np.ndarray:
    """Returns ``value`` as a finite float array of shape (size,), else raises ShapeError."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise ShapeError(name, arr.shape, (size,))
    if not np.all(np.isfinite(arr)):
        raise ConfigError(name, arr.tolist(), "finite values")
    return arr


def batch_of_vectors(name: str, value: Any, size: int = 3) -> np.ndarray:
    """Returns ``value`` as a float array of shape (..., size), else raises ShapeError."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ShapeError(name, arr.shape, f"(..., {size})")
    return arr


def writable(arr: np.ndarray) -> np.ndarray:
    """``arr``, or a writable C-contiguous copy of it: the kind of array the compiled loop passes.

    numba compiles a kernel once per argument type, and a read-only array (an observation's
    views are) is a type of its own: a kernel handed one from Python would compile a second
    time, for a second or more, instead of running the machine code the loop already has.
    """
    return arr if arr.flags.writeable and arr.flags.c_contiguous else np.array(arr, order="C")


def read_only(arr: np.ndarray) -> np.ndarray:
    """Marks ``arr`` read-only and returns it (derived arrays handed out are immutable)."""
    arr.setflags(write=False)
    return arr
