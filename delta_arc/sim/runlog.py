"""The log of one closed-loop run: arrays at the control rate, saved as ``log.npz``.

Every channel has one row per control tick. Shapes (T ticks, n actuated joints, nq MuJoCo
position coordinates; the Delta's n is 3):

=====================  ========  ====================================================
channel                shape     meaning [unit]
=====================  ========  ====================================================
t                      (T,)      tick time [s]
delta                  (T, n)    active joint angles [rad] (the true ones)
delta_dot              (T, n)    active joint rates [rad/s] (the true ones)
delta_meas             (T, n)    angles the controller saw (``[sensing]``) [rad]
delta_dot_meas         (T, n)    rates the controller saw [rad/s]
delta_d                (T, n)    desired angles [rad]
delta_d_dot            (T, n)    desired rates [rad/s]
delta_d_ddot           (T, n)    desired accelerations [rad/s^2]
tau                    (T, n)    commanded torques (after ``actuation.torque_limit``) [N m]
tau_applied            (T, n)    torques the motors held over the next period [N m]
rho_hat                (T,)      ARC's adaptive estimate rho_hat [-] (nan for other controllers)
gamma_bound            (T,)      ARC's uncertainty bound Gamma(rho_hat, ...) [N m] (nan likewise)
platform_pos           (T, 3)    end effector (the Delta's platform centre) [m]
platform_pos_d         (T, 3)    desired end effector [m]
loop_closure_error     (T,)      largest rod-end / anchor distance [m] (0 for ``ode``)
platform_mass          (T,)      payload mo(t) in the plant [kg]
normal_force           (T,)      friction normal force Fn(t) [N]
disturbance            (T, n)    disturbance Fe(t) [N m]
qpos                   (T, nq)   MuJoCo qpos of the robot (closed-form for ``ode``)
=====================  ========  ====================================================

A controller's other signals (`delta_arc.Controller.signals`) add one (T,) channel each, under
their names.

``meta`` holds the run's parameters (JSON-serialisable) and is saved alongside.

A run streams its log to disk as it goes with `LogWriter`: one raw little-endian float64 file
per channel in ``log.stream/`` beside the final ``log.npz``, appended block by block, packed into
``log.npz`` (zip streaming, one channel at a time) when the writer is closed. Memory stays flat in
the duration, and a run killed at any time (even ``kill -9``) keeps every appended block:
`RunLog.load` reads a partial stream (give it the run directory, the ``log.stream`` directory or
the missing ``log.npz`` beside it) and reports the rows found in ``meta["stream"]``.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import shutil
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc.errors import DeltaArcError, DependencyError, InputFileError, OutputError

#: channel -> trailing shape (``"n"`` for the actuated joints, ``"nq"`` for the qpos width).
CHANNELS: dict[str, tuple] = {
    "t": (),
    "delta": ("n",),
    "delta_dot": ("n",),
    "delta_d": ("n",),
    "delta_d_dot": ("n",),
    "delta_d_ddot": ("n",),
    "tau": ("n",),
    "rho_hat": (),
    "gamma_bound": (),
    "platform_pos": (3,),
    "platform_pos_d": (3,),
    "loop_closure_error": (),
    "platform_mass": (),
    "normal_force": (),
    "disturbance": ("n",),
    "qpos": ("nq",),
    "delta_meas": ("n",),
    "delta_dot_meas": ("n",),
    "tau_applied": ("n",),
}


def channel_shapes(nq: int, n: int = 3, signals: tuple[str, ...] = ()) -> dict[str, tuple]:
    """Channel -> trailing shape of a log: `CHANNELS` sized, plus a channel per extra signal."""
    sizes = {"nq": nq, "n": n}
    shapes = {name: tuple(sizes.get(s, s) for s in shape) for name, shape in CHANNELS.items()}
    shapes.update({name: () for name in signals if name not in shapes})
    return shapes


#: channel -> unit, for the exported tables' column names (``tau_1 [N m]``).
UNITS: dict[str, str] = {
    "t": "s",
    "delta": "rad",
    "delta_dot": "rad/s",
    "delta_d": "rad",
    "delta_d_dot": "rad/s",
    "delta_d_ddot": "rad/s^2",
    "tau": "N m",
    "rho_hat": "-",
    "gamma_bound": "N m",
    "platform_pos": "m",
    "platform_pos_d": "m",
    "loop_closure_error": "m",
    "platform_mass": "kg",
    "normal_force": "N",
    "disturbance": "N m",
    "delta_meas": "rad",
    "delta_dot_meas": "rad/s",
    "tau_applied": "N m",
}
#: Channels whose columns are Cartesian axes (x, y, z) rather than joints (1, 2, ...).
CARTESIAN_CHANNELS = ("platform_pos", "platform_pos_d")
#: The signals of a log written before controllers named theirs (ARC's; nan for the others).
LEGACY_SIGNALS = ("rho_hat", "gamma_bound")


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
    def allocate(
        cls, capacity: int, nq: int, meta: dict[str, Any] | None = None, n: int = 3,
        signals: tuple[str, ...] = (),
    ) -> RunLog:  # fmt: skip
        """An empty log for up to ``capacity`` ticks (`channel_shapes`)."""
        arrays = {
            name: np.full((capacity, *trailing), np.nan)
            for name, trailing in channel_shapes(nq, n, signals).items()
        }
        return cls(arrays=arrays, meta=dict(meta or {}))

    @classmethod
    def concatenate(
        cls, blocks: list[RunLog], nq: int, meta: dict[str, Any] | None = None
    ) -> RunLog:
        """One log of consecutive blocks (an empty one for no blocks)."""
        if not blocks:
            return cls.allocate(0, nq, meta)
        arrays = {name: np.concatenate([b[name] for b in blocks]) for name in blocks[0].arrays}
        return cls(arrays=arrays, size=len(arrays["t"]), meta=dict(meta or {}))

    def every(self, n: int, offset: int = 0) -> RunLog:
        """Every n-th row from ``offset`` (the stored rate of `delta_arc.sim.runner.run`)."""
        if n == 1 and offset == 0:
            return self
        # Copies: a view would keep the whole block's arrays alive in a kept log.
        arrays = {name: self[name][offset::n].copy() for name in self.arrays}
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

    def controller_signals(self) -> list[str]:
        """The controller's own signals this log holds values of (``rho_hat`` for ARC, ...).

        The names the controller declares (``meta["signals"]``; ARC's two for a log written
        before controllers named theirs), less any that stayed nan throughout: figures and
        tables show only what was logged (PD: nothing).
        """
        names = self.meta.get("signals", LEGACY_SIGNALS)
        return [
            name for name in names if name in self.arrays and bool(np.isfinite(self[name]).any())
        ]

    def columns(self, qpos: bool = False) -> dict[str, np.ndarray]:
        """The log as flat columns: one per scalar channel and one per joint of a vector one.

        Names carry the unit (``t [s]``, ``delta_1 [rad]``, ``platform_pos_x [m]``); the widths
        come from the log's own arrays, so any number of joints works. Controller signals the
        controller did not write (all nan) are left out, and ``qpos`` (MuJoCo's coordinates, of
        mixed units) only comes with ``qpos=True`` (as ``qpos_1``, ...).

        Returns:
            ``{column name: (T,) float array}`` in channel order, ``t [s]`` first.
        """
        units = {**UNITS, **(self.meta.get("units") or {})}
        declared = {*LEGACY_SIGNALS, *self.meta.get("signals", ())}
        skipped = declared - set(self.controller_signals())
        out: dict[str, np.ndarray] = {}
        for name in self.arrays:
            if name in skipped or (name == "qpos" and not qpos):
                continue
            values = self[name].reshape(self.size, -1) if self[name].ndim > 1 else self[name]
            unit = f" [{units[name]}]" if name in units and name != "qpos" else ""
            if values.ndim == 1:
                out[f"{name}{unit}"] = values
                continue
            width = values.shape[1]
            axes = "xyz" if name in CARTESIAN_CHANNELS and width == 3 else None
            for i in range(width):
                part = axes[i] if axes else str(i + 1)
                out[f"{name}_{part}{unit}"] = values[:, i]
        return out

    def to_pandas(self, qpos: bool = False) -> Any:
        """A pandas DataFrame of `columns` (one row per logged tick); ``attrs["meta"]`` = meta.

        Raises:
            DependencyError: Without pandas (``pip install pandas``).
        """
        try:
            import pandas as pd
        except ImportError:
            raise DependencyError(
                "RunLog.to_pandas needs pandas: pip install pandas (or delta_arc[data])"
            ) from None
        frame = pd.DataFrame(self.columns(qpos))
        frame.attrs["meta"] = self.meta
        return frame

    def to_arrow(self, qpos: bool = False) -> Any:
        """A pyarrow Table of `columns`; the schema's metadata ``delta_arc_meta`` is the meta JSON.

        Raises:
            DependencyError: Without pyarrow (``pip install pyarrow``).
        """
        try:
            import pyarrow as pa
        except ImportError:
            raise DependencyError(
                "RunLog.to_arrow needs pyarrow: pip install pyarrow (or delta_arc[data])"
            ) from None
        columns = self.columns(qpos)
        meta = {"delta_arc_meta": json.dumps(self.meta, default=_jsonable)}
        return pa.table({k: pa.array(v) for k, v in columns.items()}, metadata=meta)

    def save(self, path: str | Path) -> Path:
        """Writes the valid rows and ``meta`` to an ``.npz`` file; returns the path."""
        path = Path(path)
        data: dict[str, Any] = {name: self[name] for name in self.arrays}
        data["meta_json"] = np.array(json.dumps(self.meta, default=_jsonable))
        tmp = _unique_tmp(path)  # per process: concurrent writers never share a temp file
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savez_compressed(tmp, **data)
            tmp.replace(path)  # never leave a half-written log behind
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise OutputError(path, f"cannot write the log ({_os_reason(exc)})") from None
        return path

    def rows(self, start: int, stop: int) -> RunLog:
        """A log of the valid rows ``start:stop`` (views, no copy), e.g. a block for `LogWriter`."""
        start, stop = max(0, start), min(stop, self.size)
        arrays = {name: a[start:stop] for name, a in self.arrays.items()}
        return RunLog(arrays=arrays, size=max(0, stop - start), meta=self.meta)

    @classmethod
    def load(cls, path: str | Path) -> RunLog:
        """Reads a log written by `save` or `LogWriter`, finished or partial.

        Args:
            path: A ``log.npz``; a run directory (its ``log.npz``, else its partial
                ``log.stream/``); a ``log.stream`` directory; or a missing ``log.npz`` whose
                ``log.stream/`` is beside it (a run that was killed).

        Returns:
            The log. One read from a partial stream has ``meta["stream"]`` =
            ``{"partial": True, "rows": rows found, "path": the stream directory}``.

        Raises:
            InputFileError: If there is no log there, or it is not a readable delta_arc log.
        """
        path = Path(path)
        if path.is_dir():
            if (path / "log.npz").is_file():
                path = path / "log.npz"
            elif (path / "log.stream").is_dir():
                return _load_stream(path / "log.stream")
            elif (path / _STREAM_META).is_file():
                return _load_stream(path)
            else:
                raise InputFileError(
                    path,
                    "holds no log.npz (nor the log.stream/ of an unfinished run)",
                    "give a run directory written by delta-arc simulate",
                )
        if not path.is_file():
            stream = stream_path(path)
            if stream.is_dir():
                return _load_stream(stream)
            raise InputFileError(path, "no such log file", "expected a run's log.npz")
        try:
            with np.load(path, allow_pickle=False) as npz:
                missing = [c for c in CHANNELS if c not in npz.files]
                if missing or "meta_json" not in npz.files:
                    raise InputFileError(
                        path,
                        f"not a delta_arc run log (missing {', '.join(missing) or 'meta'})",
                        "give a log.npz written by delta-arc simulate",
                    )
                arrays = {name: npz[name] for name in npz.files if name != "meta_json"}
                meta = json.loads(str(npz["meta_json"]))
        except DeltaArcError:
            raise
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
            raise InputFileError(
                path,
                f"cannot read it as a .npz run log ({type(exc).__name__}: {exc})",
                "the file is truncated or not a log; rerun delta-arc simulate to write it again",
            ) from None
        _check_lengths(path, arrays)
        return cls(arrays=arrays, size=len(arrays["t"]), meta=meta)


def _check_lengths(path: Path, arrays: dict[str, np.ndarray]) -> None:
    lengths = {name: (a.shape[0] if a.ndim else -1) for name, a in arrays.items()}
    if len(set(lengths.values())) != 1 or arrays["t"].ndim != 1:
        raise InputFileError(path, f"channels of different lengths {lengths}", "not a run log")


class LogBuffer:
    """A log filled block by block into arrays reserved up front: no copy when it is done.

    The arrays are reserved with ``np.empty``, so the operating system gives memory to a row only
    when it is written: a run that stops early holds only what it logged (and the rest of a huge
    page, 2 MiB, a channel). Unlike a list of blocks joined at the end, the finished log needs
    no second copy.

    The channels are consecutive parts of one reservation (each channel contiguous), not one
    reservation each: numpy asks Linux for huge pages for a reservation of 4 MiB or more, so
    writing a block's rows for the first time takes a page fault per 2 MiB instead of one per
    4 KiB in every channel (about 3 us each on this project's 2-core machine). A 12 s paper run
    in a fresh process: the log took 0.56-0.72 us a tick with a reservation a channel, 0.32-0.46
    with one for all (``summary.json`` ``timing.log_s``, three runs each).

    Args:
        capacity: The most rows it will take.
        nq: Width of ``qpos``.
        meta: The log's ``meta``.
        n: Number of actuated joints.
        signals: The controller's signals (a channel for each not in `CHANNELS`).
    """

    def __init__(
        self, capacity: int, nq: int, meta: dict[str, Any] | None = None, n: int = 3,
        signals: tuple[str, ...] = (),
    ) -> None:  # fmt: skip
        self.capacity = int(capacity)
        self.size = 0
        self.meta = dict(meta or {})
        shapes = channel_shapes(nq, n, signals)
        sizes = {name: self.capacity * math.prod(shape) for name, shape in shapes.items()}
        whole = np.empty(sum(sizes.values()))
        self._arrays: dict[str, np.ndarray] = {}
        at = 0
        for name, shape in shapes.items():
            self._arrays[name] = whole[at : at + sizes[name]].reshape((self.capacity, *shape))
            at += sizes[name]

    def append(self, block: RunLog) -> None:
        """Copies the ``block.size`` valid rows of every channel after those already taken.

        Raises:
            DeltaArcError: If the block would overflow the capacity.
        """
        n = int(block.size)
        rows = self.next_rows(n)
        for name, values in rows.arrays.items():
            values[:] = block[name]
        self.commit(n)

    def next_rows(self, n: int) -> RunLog:
        """The buffer's next ``n`` rows as an empty log of views, to fill in place.

        Filling them and then calling `commit` takes a block without the copy of `append`;
        the views stay valid (the buffer never reuses a row).

        Raises:
            DeltaArcError: If the rows would overflow the capacity.
        """
        if self.size + n > self.capacity:
            raise DeltaArcError(
                f"LogBuffer: {self.size} + {n} rows exceed its capacity of {self.capacity}"
            )
        end = self.size + n
        arrays = {name: values[self.size : end] for name, values in self._arrays.items()}
        return RunLog(arrays=arrays, meta=self.meta)

    def commit(self, n: int) -> None:
        """Takes the ``n`` rows of `next_rows`, filled."""
        self.size += n

    def log(self) -> RunLog:
        """The rows taken so far, as a log (views of the buffer)."""
        arrays = {name: values[: self.size] for name, values in self._arrays.items()}
        return RunLog(arrays=arrays, size=self.size, meta=dict(self.meta))


# --- streaming to disk ---------------------------------------------------------------------------

_STREAM_META = "meta.json"  # written when the writer opens
_STREAM_HEADER = "channels.json"  # written at the first block: dtype and trailing shapes
_DTYPE = np.dtype("<f8")
_COPY_CHUNK = 1 << 20  # bytes per read while packing the npz


def stream_path(log_path: str | Path) -> Path:
    """The stream directory of a log file: ``DIR/log.npz`` -> ``DIR/log.stream``."""
    log_path = Path(log_path)
    return log_path.with_name(log_path.name.removesuffix(".npz") + ".stream")


def bytes_per_tick(nq: int, n: int = 3) -> int:
    """Bytes one logged tick takes in the stream (and uncompressed in the npz)."""
    width = sum(math.prod(shape) for shape in channel_shapes(nq, n).values())
    return width * _DTYPE.itemsize


class LogWriter:
    """Streams a run's log to disk block by block; `close` packs it into ``log.npz``.

    Each block's channels are appended to raw files in ``log.stream/`` (unbuffered, so a block
    is on disk, for the operating system, once `append` returns): a process killed at any time
    keeps every appended block, readable by `RunLog.load`. `close` packs the channels into the
    ``.npz`` one at a time through zip streaming (memory flat in the length of the run), then
    removes the stream. The result reads exactly like a log written by `RunLog.save`.

    Args:
        path: The final ``log.npz``; its stream goes to ``stream_path(path)``.
        meta: Run parameters (JSON-serialisable), written at once and again at the first block
            (update ``writer.meta`` in between to add what is known only then); ``close`` adds
            ``meta["summary"]``.

    Raises:
        OutputError: If the stream cannot be created (or already exists).
    """

    #: The runner may append from its second thread (`delta_arc.sim.runner.Sink`).
    thread_safe = True

    def __init__(self, path: str | Path, meta: dict[str, Any] | None = None) -> None:
        self.path = Path(path)
        self.stream = stream_path(self.path)
        self.meta = dict(meta or {})
        self.rows = 0
        self._files: dict[str, Any] = {}
        self._trailing: dict[str, tuple[int, ...]] = {}
        self._closed = False
        try:
            self.stream.mkdir(parents=True)
            _write_json(self.stream / _STREAM_META, self.meta)
        except FileExistsError:
            raise OutputError(
                self.stream,
                "a log stream is already there",
                "write each run into a fresh directory",
            ) from None
        except OSError as exc:
            raise OutputError(self.stream, f"cannot write the log ({_os_reason(exc)})") from None

    def append(self, block: RunLog) -> None:
        """Appends the ``block.size`` valid rows of every channel.

        Raises:
            DeltaArcError: After `close`, or for a block whose channels differ from the first's.
            OutputError: If the disk refuses the write (full, removed).
        """
        if self._closed:
            raise DeltaArcError(f"{self.path}: LogWriter.append after close")
        n = int(block.size)
        if n <= 0:
            return
        if not self._files:
            self._open(block)
        try:
            for name, f in self._files.items():
                rows = np.ascontiguousarray(block.arrays[name][:n], dtype=_DTYPE)
                if rows.shape[1:] != self._trailing[name]:
                    raise DeltaArcError(
                        f"{self.path}: block channel {name} has rows of shape {rows.shape[1:]}, "
                        f"the stream's are {self._trailing[name]}"
                    )
                view = memoryview(rows).cast("B")  # type: ignore[arg-type]
                while view:  # unbuffered raw writes may be partial
                    view = view[f.write(view) :]
        except OSError as exc:
            raise OutputError(self.stream, f"cannot write the log ({_os_reason(exc)})") from None
        self.rows += n

    def _open(self, block: RunLog) -> None:
        missing = [c for c in CHANNELS if c not in block.arrays]
        if missing:
            raise DeltaArcError(f"{self.path}: block lacks channels {', '.join(missing)}")
        self._trailing = {name: tuple(a.shape[1:]) for name, a in block.arrays.items()}
        header = {"dtype": _DTYPE.str, "channels": {k: list(v) for k, v in self._trailing.items()}}
        self.meta.update({k: v for k, v in block.meta.items() if k != "summary"})  # the run's
        try:
            _write_json(self.stream / _STREAM_META, self.meta)  # as it stands at the first block
            _write_json(self.stream / _STREAM_HEADER, header)
            self._files = {
                name: open(self.stream / f"{name}.f8", "ab", buffering=0)  # noqa: SIM115
                for name in self._trailing
            }
        except OSError as exc:
            raise OutputError(self.stream, f"cannot write the log ({_os_reason(exc)})") from None

    def close(self, summary: dict[str, Any] | None = None) -> Path:
        """Packs the stream into ``log.npz`` (with ``meta["summary"]``) and removes the stream.

        Call it exactly once, also after a divergence or Ctrl-C.

        Returns:
            The path of ``log.npz``.

        Raises:
            DeltaArcError: If called twice.
            OutputError: If the npz cannot be written (the stream is then kept).
        """
        if self._closed:
            raise DeltaArcError(f"{self.path}: LogWriter.close called twice")
        self._closed = True
        for f in self._files.values():
            f.close()
        if summary is not None:
            self.meta["summary"] = summary
        trailing = self._trailing or channel_shapes(0)
        tmp = _unique_tmp(self.path)
        try:
            with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
                for name, shape in trailing.items():
                    header = {
                        "descr": _DTYPE.str,
                        "fortran_order": False,
                        "shape": (self.rows, *shape),
                    }
                    nbytes = self.rows * math.prod(shape) * _DTYPE.itemsize
                    with zf.open(f"{name}.npy", "w", force_zip64=True) as out:
                        np.lib.format.write_array_header_1_0(out, header)
                        if nbytes:
                            with open(self.stream / f"{name}.f8", "rb") as src:
                                _copy_exactly(src, out, nbytes)
                meta_text = np.array(json.dumps(self.meta, default=_jsonable))
                with zf.open("meta_json.npy", "w", force_zip64=True) as out:
                    np.lib.format.write_array(out, meta_text, allow_pickle=False)
            tmp.replace(self.path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise OutputError(
                self.path,
                f"cannot write the log ({_os_reason(exc)})",
                f"the streamed rows are kept in {self.stream}",
            ) from None
        shutil.rmtree(self.stream, ignore_errors=True)
        return self.path


def _copy_exactly(src, dst, nbytes: int) -> None:
    while nbytes > 0:
        chunk = src.read(min(_COPY_CHUNK, nbytes))
        if not chunk:
            raise OSError(f"stream file {src.name} ended early")
        dst.write(chunk)
        nbytes -= len(chunk)


def _load_stream(stream: Path) -> RunLog:
    """The rows a `LogWriter` appended to ``stream`` (complete rows of every channel)."""
    try:
        meta = json.loads((stream / _STREAM_META).read_text())
        header_path = stream / _STREAM_HEADER
        if header_path.is_file():
            header = json.loads(header_path.read_text())
            trailing = {name: tuple(shape) for name, shape in header["channels"].items()}
            dtype = np.dtype(header["dtype"])
        else:  # killed before the first block
            trailing = channel_shapes(0)
            dtype = _DTYPE
        widths = {name: math.prod(shape) for name, shape in trailing.items()}
        files = {name: stream / f"{name}.f8" for name in trailing}
        rows = (
            min(
                (files[n].stat().st_size // (w * dtype.itemsize) if files[n].is_file() else 0)
                for n, w in widths.items()
                if w
            )
            if header_path.is_file()
            else 0
        )
        arrays = {}
        for name, shape in trailing.items():
            count = rows * widths[name]
            data = (
                np.fromfile(files[name], dtype=dtype, count=count) if count else np.empty(0, dtype)
            )
            arrays[name] = data.reshape(rows, *shape).astype(float, copy=False)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputFileError(
            stream,
            f"cannot read it as a delta_arc log stream ({type(exc).__name__}: {exc})",
            "give the log.stream/ directory of a run",
        ) from None
    meta = dict(meta)
    meta["stream"] = {"partial": True, "rows": rows, "path": str(stream)}
    return RunLog(arrays=arrays, size=rows, meta=meta)


def _write_json(path: Path, data: Any) -> None:
    tmp = _unique_tmp(path)
    tmp.write_text(json.dumps(data, default=_jsonable))
    tmp.replace(path)


def _unique_tmp(path: Path) -> Path:
    """A temporary name beside ``path``, unique per process and call."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}{path.suffix}")


def _os_reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")
