"""Waypoints through a smooth interpolation: a quintic spline with continuous acceleration.

The path passes through every waypoint (t_k, p_k) on a quintic B-spline with zero velocity and
acceleration at the first and the last waypoint, so p, p_dot and p_ddot are continuous
everywhere, including where the path holds the first point before t_0 and the last point after
t_N. Waypoints come from Python or from a CSV file with the columns ``t, x, y, z`` (seconds and
metres in the base frame; a header line is optional).
"""

from __future__ import annotations

import csv
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from delta_arc.errors import ConfigError
from delta_arc.trajectory.base import Trajectory

#: The largest waypoint CSV read [bytes] (a million rows is far less).
MAX_CSV_BYTES = 64 * 2**20
#: The largest waypoint time [s] (a year); the smallest step between waypoints [s].
MAX_WAYPOINT_TIME = 3.2e7
MIN_WAYPOINT_STEP = 1e-6
#: The farthest waypoint coordinate from the base [m].
MAX_WAYPOINT_DISTANCE = 100.0
#: A field of the CSV: a plain decimal number (what ``float`` accepts less nan, inf, _ and hex).
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _read_bounded(path: Path) -> str:
    """The text of a regular file of at most `MAX_CSV_BYTES`, checked before reading."""
    try:
        info = os.stat(path)  # does not open: a FIFO cannot block here
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(
                "trajectory.file", str(path), "a regular CSV file (not a FIFO, device or folder)"
            )
        with open(path, "rb") as f:
            data = f.read(MAX_CSV_BYTES + 1)
    except OSError as exc:
        raise ConfigError(
            "trajectory.file", str(path), f"a readable CSV file ({exc.strerror or exc})"
        ) from None
    if len(data) > MAX_CSV_BYTES:
        raise ConfigError(
            "trajectory.file", str(path), f"a CSV file of at most {MAX_CSV_BYTES // 2**20} MB"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError("trajectory.file", str(path), f"UTF-8 text ({exc.reason})") from None


def checked_waypoints(times, values, width: int | None, what: str):
    """``(t, x)`` as read-only float arrays, checked.

    N >= 2 strictly increasing finite times, (N, width) finite values (any width for None).

    Raises:
        ConfigError: Naming what is wrong.
    """
    t = np.asarray(times, dtype=float)
    x = np.asarray(values, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ConfigError("trajectory.waypoints", t.shape, "at least two waypoints")
    if x.ndim != 2 or x.shape[0] != len(t) or (width is not None and x.shape[1] != width):
        shape = f"({len(t)}, {width if width is not None else 'n'})"
        raise ConfigError("trajectory.waypoints", x.shape, f"{what} of shape {shape}")
    if not (np.isfinite(t).all() and np.isfinite(x).all()):
        raise ConfigError("trajectory.waypoints", "non-finite", f"finite times and {what}")
    if np.any(np.diff(t) <= 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise ConfigError(
            "trajectory.waypoints", f"t[{k + 1}]={t[k + 1]:g}", f"> t[{k}]={t[k]:g} s"
        )
    t.setflags(write=False)
    x.setflags(write=False)
    return t, x


def quintic(t: np.ndarray, x: np.ndarray) -> Quintic:
    """A quintic spline through (t, x) with zero first and second derivatives at both ends."""
    from scipy.interpolate import make_interp_spline

    n = x.shape[1]
    ends = [(1, np.zeros(n)), (2, np.zeros(n))]
    if len(t) < 3:  # two knots leave a quintic no room for four end conditions: add the midpoint
        t = np.array([t[0], 0.5 * (t[0] + t[1]), t[1]])
        x = np.array([x[0], 0.5 * (x[0] + x[1]), x[1]])
    return Quintic(make_interp_spline(t, x, k=5, bc_type=(ends, ends), axis=0))


class Quintic:
    """A quintic B-spline evaluated as piecewise polynomials, with its first two derivatives.

    The runner samples a reference block by block (2000 ticks at a time): Horner on each
    piece's polynomial takes about a fifth of the time of de Boor's algorithm on the B-spline,
    and agrees with it to rounding (a few 1e-16 relative).

    Args:
        spline: The B-spline (``scipy.interpolate.BSpline``, values along axis 0).
    """

    def __init__(self, spline) -> None:
        from scipy.interpolate import BSpline, PPoly

        columns = [
            PPoly.from_spline(BSpline(spline.t, spline.c[:, j], spline.k))
            for j in range(spline.c.shape[1])
        ]
        self._value = PPoly(np.stack([c.c for c in columns], axis=-1), columns[0].x)
        self._rate = self._value.derivative()
        self._acceleration = self._value.derivative(2)

    def __call__(self, t: np.ndarray, nu: int = 0) -> np.ndarray:
        """(T, n) values (``nu = 0``), rates (1) or accelerations (2) at times t."""
        return (self._value, self._rate, self._acceleration)[nu](t)


def read_csv_rows(path: str | Path, width: int, wanted: str, too_few: str) -> np.ndarray:
    """(N, width) numbers of a CSV file (a header line is skipped), N >= 2, read strictly.

    The file must be a regular file of at most `MAX_CSV_BYTES` (a FIFO or a device such as
    /dev/zero is refused before it is read); every field a plain decimal number (no ``nan``,
    ``inf``, ``1_000`` or hex); the times (first column) within `MAX_WAYPOINT_TIME` s and, where
    they increase, at least `MIN_WAYPOINT_STEP` s apart.

    Raises:
        ConfigError: For a missing, unreadable, special or oversized file, or a row that is not
            ``width`` such numbers (the message names the file, the row, its width and
            ``wanted``).
    """
    path = Path(path)
    text = _read_bounded(path)
    rows = []
    for n, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if not all(_NUMBER.fullmatch(c.strip()) for c in row):
            if n == 1 and not any(_NUMBER.fullmatch(c.strip()) for c in row):
                continue  # the header: no field a number
            raise ConfigError(
                "trajectory.file", f"{path}:{n}", f"{wanted} (plain decimals)",
                f"got {','.join(row)[:60]!r}",
            )  # fmt: skip
        if len(row) != width:
            raise ConfigError("trajectory.file", f"{path}:{n} has {len(row)} columns", wanted)
        rows.append([float(c) for c in row])
    if len(rows) < 2:
        raise ConfigError("trajectory.file", str(path), too_few)
    data = np.array(rows)
    t = data[:, 0]
    if np.abs(t).max() > MAX_WAYPOINT_TIME:
        k = int(np.argmax(np.abs(t)))
        where = f"{path} (t = {t[k]:g} s)"
        raise ConfigError("trajectory.file", where, f"times within {MAX_WAYPOINT_TIME:g} s")
    steps = np.diff(t)
    tiny = (steps > 0) & (steps < MIN_WAYPOINT_STEP)  # out of order: the class says so
    if np.any(tiny):
        k = int(np.argmax(tiny))
        raise ConfigError(
            "trajectory.file",
            f"{path} (t = {t[k]:.12g} then {t[k + 1]:.12g} s)",
            f"increasing times, at least {MIN_WAYPOINT_STEP:g} s apart",
        )
    return data


@dataclass(frozen=True)
class Waypoints(Trajectory):
    """A path through waypoints (see the module docstring).

    Attributes:
        times: (N,) strictly increasing times [s], N >= 2.
        points: (N, 3) platform positions in the base frame [m].
    """

    times: np.ndarray
    points: np.ndarray
    _spline: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t, p = checked_waypoints(self.times, self.points, 3, "points")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "_spline", quintic(t, p))

    @classmethod
    def from_csv(cls, path: str | Path) -> Waypoints:
        """Reads ``t, x, y, z`` rows (header optional), strictly.

        The file must be a regular file of at most `MAX_CSV_BYTES` (a FIFO or a device such as
        /dev/zero is refused before it is read); every field a plain decimal number (no
        ``nan``, ``inf``, ``1_000`` or hex); times within `MAX_WAYPOINT_TIME` s, increasing by
        at least `MIN_WAYPOINT_STEP` s; positions within `MAX_WAYPOINT_DISTANCE` m of the base.

        Raises:
            ConfigError: For a missing, unreadable, special or oversized file, or rows that are
                not four such numbers.
        """
        data = read_csv_rows(
            path, 4, "rows of four numbers t, x, y, z", "at least two waypoint rows t, x, y, z"
        )
        t, p = data[:, 0], data[:, 1:]
        if np.abs(p).max() > MAX_WAYPOINT_DISTANCE:
            raise ConfigError(
                "trajectory.file",
                f"{path} (a coordinate of {np.abs(p).max():g} m)",
                f"positions in metres, within {MAX_WAYPOINT_DISTANCE:g} m of the base",
            )
        return cls(t, p)

    def platform(self, t):
        """p, p_dot, p_ddot (held at the end waypoints outside [t_0, t_N])."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, self.times[0], self.times[-1])
        spline = self._spline
        p = spline(tc)
        p_dot = spline(tc, 1)
        p_ddot = spline(tc, 2)
        outside = (t < self.times[0]) | (t > self.times[-1])
        p_dot[outside] = 0.0
        p_ddot[outside] = 0.0
        return p, p_dot, p_ddot
