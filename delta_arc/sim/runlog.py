"""The log of one closed-loop run: arrays at the control rate, saved as ``log.npz``.

Every channel has one row per control tick. Shapes (T ticks, nq MuJoCo position coordinates):

=====================  ========  ====================================================
channel                shape     meaning [unit]
=====================  ========  ====================================================
t                      (T,)      tick time [s]
delta                  (T, 3)    active joint angles [rad]
delta_dot              (T, 3)    active joint rates [rad/s]
delta_d                (T, 3)    desired angles [rad]
delta_d_dot            (T, 3)    desired rates [rad/s]
delta_d_ddot           (T, 3)    desired accelerations [rad/s^2]
tau                    (T, 3)    motor torques held over the next period [N m]
rho_hat                (T,)      adaptive estimate rho_hat [-]
gamma_bound            (T,)      uncertainty bound Gamma(rho_hat, ...) [N m]
platform_pos           (T, 3)    platform centre [m]
platform_pos_d         (T, 3)    desired platform centre [m]
loop_closure_error     (T,)      largest rod-end / anchor distance [m] (0 for ``ode``)
platform_mass          (T,)      payload mo(t) in the plant [kg]
normal_force           (T,)      friction normal force Fn(t) [N]
disturbance            (T, 3)    disturbance Fe(t) [N m]
qpos                   (T, nq)   MuJoCo qpos of the robot (closed-form for ``ode``)
=====================  ========  ====================================================

``meta`` holds the run's parameters (JSON-serialisable) and is saved alongside.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc.errors import DeltaArcError

#: channel -> trailing shape (``"nq"`` for the MuJoCo qpos width).
CHANNELS: dict[str, tuple] = {
    "t": (),
    "delta": (3,),
    "delta_dot": (3,),
    "delta_d": (3,),
    "delta_d_dot": (3,),
    "delta_d_ddot": (3,),
    "tau": (3,),
    "rho_hat": (),
    "gamma_bound": (),
    "platform_pos": (3,),
    "platform_pos_d": (3,),
    "loop_closure_error": (),
    "platform_mass": (),
    "normal_force": (),
    "disturbance": (3,),
    "qpos": ("nq",),
}


@dataclass
class RunLog:
    """Preallocated per-tick arrays of one run, filled row by row.

    Attributes:
        arrays: channel -> array with ``capacity`` rows; only the first ``size`` are valid.
        size: Number of ticks written.
        meta: Run parameters and results (JSON-serialisable).
    """

    arrays: dict[str, np.ndarray]
    size: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def allocate(cls, capacity: int, nq: int, meta: dict[str, Any] | None = None) -> RunLog:
        """An empty log for up to ``capacity`` ticks."""
        arrays = {}
        for name, shape in CHANNELS.items():
            trailing = tuple(nq if s == "nq" else s for s in shape)
            arrays[name] = np.full((capacity, *trailing), np.nan)
        return cls(arrays=arrays, meta=dict(meta or {}))

    @classmethod
    def concatenate(
        cls, blocks: list[RunLog], nq: int, meta: dict[str, Any] | None = None
    ) -> RunLog:
        """One log of consecutive blocks (an empty one for no blocks)."""
        if not blocks:
            return cls.allocate(0, nq, meta)
        arrays = {name: np.concatenate([b[name] for b in blocks]) for name in CHANNELS}
        return cls(arrays=arrays, size=len(arrays["t"]), meta=dict(meta or {}))

    def every(self, n: int, offset: int = 0) -> RunLog:
        """Every n-th row from ``offset`` (the stored rate of `delta_arc.sim.runner.run`)."""
        if n == 1 and offset == 0:
            return self
        arrays = {name: self[name][offset::n] for name in self.arrays}
        return RunLog(arrays=arrays, size=len(arrays["t"]), meta=self.meta)

    def __getitem__(self, name: str) -> np.ndarray:
        """The valid rows of a channel (a view)."""
        return self.arrays[name][: self.size]

    def __len__(self) -> int:
        return self.size

    @property
    def r(self) -> np.ndarray:
        """(T, 3) tracking error delta - delta_d [rad]."""
        return self["delta"] - self["delta_d"]

    @property
    def r_dot(self) -> np.ndarray:
        """(T, 3) rate error delta_dot - delta_d_dot [rad/s]."""
        return self["delta_dot"] - self["delta_d_dot"]

    def save(self, path: str | Path) -> Path:
        """Writes the valid rows and ``meta`` to an ``.npz`` file; returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data: dict[str, Any] = {name: self[name] for name in self.arrays}
        data["meta_json"] = np.array(json.dumps(self.meta, default=_jsonable))
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, **data)
        tmp.replace(path)  # never leave a half-written log behind
        return path

    @classmethod
    def load(cls, path: str | Path) -> RunLog:
        """Reads a log written by `save`.

        Raises:
            DeltaArcError: If the file is missing or is not a delta_arc log.
        """
        path = Path(path)
        if not path.is_file():
            raise DeltaArcError(f"{path}: no such log file (expected a run's log.npz)")
        try:
            with np.load(path, allow_pickle=False) as npz:
                missing = [c for c in CHANNELS if c not in npz.files]
                if missing or "meta_json" not in npz.files:
                    raise DeltaArcError(
                        f"{path}: not a delta_arc run log (missing {', '.join(missing) or 'meta'})"
                    )
                arrays = {name: npz[name] for name in CHANNELS}
                meta = json.loads(str(npz["meta_json"]))
        except (OSError, ValueError) as exc:
            raise DeltaArcError(f"{path}: cannot read it as a .npz run log ({exc})") from None
        return cls(arrays=arrays, size=len(arrays["t"]), meta=meta)


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")
