"""Rerun recordings of a run: the robot in 3-D, its paths and time series, as ``.rrd`` or live.

Layout of a recording (timeline ``sim_time``, a duration in seconds of simulated time):

==============================  ===================================================  =========
entity                          content                                              rows
==============================  ===================================================  =========
``robot``                       view coordinates (z up)                              static
``robot/<body>``                `rr.Transform3D` world pose of a MuJoCo body          pose rate
``robot/<body>/<shape>``        the body's geoms (capsules, cylinders, boxes, ...)   static
``robot/path/desired``          desired platform path, `rr.LineStrips3D`             static
``robot/path/actual``           actual path so far, a growing trail (one strip per   pose rate
                                pose frame, older part thinned to 400 points)
``robot/target``                desired platform position now, `rr.Points3D`         pose rate
``plots/...``                   `rr.Scalars`, see `TIME_SERIES`                      every tick
``run/parameters``              `rr.TextDocument` (markdown) + `rr.AnyValues`        static
``run/summary``                 summary metrics, the same two ways                   static
``run/provenance``              versions, commit, scenario hash, command line (also  static
                                the recording property ``provenance``)
==============================  ===================================================  =========

`RecordingWriter` writes a run block by block as the runner produces it (`write_recording` is
a thin wrapper that hands it the whole log as one block). Poses are sampled at about
``pose_rate_hz`` of simulated time (the tick at or before each frame
time, and always the first and the last tick); time series keep every control tick. Everything
is sent in columns (`rr.RecordingStream.send_columns`), one call per entity and batch of rows.
Blocks are gathered into batches of at least `DEFAULT_BATCH_ROWS` rows before they are sent
(with a viewer attached, also whenever a batch has waited `VIEWER_MAX_WAIT_S`): Rerun keeps an
index entry per chunk in memory until the file is finished, so small sends would make a long
run's memory grow with its duration.

Crash safety: files are written to ``FILE.rrd.tmp`` and renamed to ``FILE.rrd`` when the
recording is closed, so ``FILE.rrd`` is always complete (with its footer) or absent. `RunRecorder`
closes in ``__exit__``, also when the run raises, so a run that stops early still gets a readable
``FILE.rrd``. After a hard crash (killed process) only ``FILE.rrd.tmp`` remains: it holds every
row up to the last batch sent (each `RunRecorder.append` and `RecordingWriter.flush` sends and
flushes; a run loses at most the batch it was gathering) and `read_recording` /
``delta-arc inspect`` read it, but it has no footer (``rerun rrd verify`` rejects it until
``rerun rrd optimize`` adds one).

Viewers (``spawn`` / ``connect``) get the same recording on a second stream with the same
recording id; appends never wait for them, and closing waits at most `VIEWER_TIMEOUT_S` (plus
Rerun's own 5 s shutdown grace) before it raises `RecordingError`, after the file is complete.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc.errors import ConfigError, RecordingError, first_line
from delta_arc.robot import loading, mjcf
from delta_arc.robot.geometry import HOME_DELTA, DeltaGeometry
from delta_arc.sim.runlog import RunLog

TIMELINE = "sim_time"
ROBOT = "robot"
PLOTS = "plots"
RUN = "run"
DESIRED_PATH = f"{ROBOT}/path/desired"
ACTUAL_PATH = f"{ROBOT}/path/actual"
TARGET = f"{ROBOT}/target"
PARAMETERS = f"{RUN}/parameters"
SUMMARY = f"{RUN}/summary"
PROVENANCE = f"{RUN}/provenance"
PROVENANCE_PROPERTY = "provenance"  # recording property (shown in the viewer's recording info)
DEFAULT_POSE_RATE_HZ = 60.0
MAX_PATH_POINTS = 4000  # per static path strip; plenty for a smooth curve in a 3-D view
MAX_TRAIL_POINTS = 400  # per row of the actual path's growing trail
ACTUAL_PATH_COLOR = (230, 90, 50)
ACTUAL_PATH_RADIUS = 0.002
APPLICATION_ID = "delta_arc"
VIEWER_TIMEOUT_S = 5.0  # how long closing waits for a viewer to take the data [s]
#: The longest a flush of the .rrd file waits for the disk [s]; Rerun's file writer stops at
#: its first write error, after which an unbounded flush would never return.
FILE_FLUSH_TIMEOUT_S = 60.0
#: Room a recording file keeps free for Rerun's own framing and the closing records [bytes].
FILE_MARGIN_BYTES = 1 << 20
#: Rows sent to Rerun at once. Each send makes one chunk per entity, and Rerun's file sink keeps
#: a per-chunk index in memory until the file is finished: fewer, larger sends keep a long
#: recording's memory flat (at a 100 Hz log, 0.5 s blocks sent one by one grew ~0.06 MB each).
DEFAULT_BATCH_ROWS = 2000
#: With a viewer attached, a batch waits at most this long [s of wall time] before it is sent.
VIEWER_MAX_WAIT_S = 0.5

_ARM_COLORS = ((228, 87, 46), (46, 160, 90), (52, 110, 220))
_DESIRED_COLORS = ((245, 170, 140), (140, 215, 165), (150, 180, 245))


@dataclass(frozen=True)
class TimeSeries:
    """One time-series entity: a (T, k) array of the log with a name per column.

    Attributes:
        entity: Entity path.
        names: Series names, one per column.
        colors: RGB per column.
        values: log -> (T, k) values (for k = 1 also (T,)).
    """

    entity: str
    names: tuple[str, ...]
    colors: tuple[tuple[int, int, int], ...]
    values: Callable[[RunLog], np.ndarray] = field(repr=False)


def _arm_angles(k: int) -> Callable[[RunLog], np.ndarray]:
    def values(log: RunLog) -> np.ndarray:
        if k >= log["delta"].shape[1]:  # a robot with fewer actuated joints than the Delta
            return np.full((len(log["t"]), 2), np.nan)
        return np.stack([log["delta"][:, k], log["delta_d"][:, k]], axis=1)

    return values


def _channel(name: str) -> Callable[[RunLog], np.ndarray]:
    return lambda log: log[name]


_ARMS = tuple(f"_{i}" for i in mjcf.ARMS)

#: Every time series logged at the control rate, in blueprint order.
TIME_SERIES: tuple[TimeSeries, ...] = (
    *(
        TimeSeries(
            f"{PLOTS}/joint_angle/arm_{i}",
            (f"delta_{i}", f"delta_d_{i}"),
            (_ARM_COLORS[k], _DESIRED_COLORS[k]),
            _arm_angles(k),
        )
        for k, i in enumerate(mjcf.ARMS)
    ),
    TimeSeries(f"{PLOTS}/error/r", tuple("r" + a for a in _ARMS), _ARM_COLORS, lambda log: log.r),
    TimeSeries(
        f"{PLOTS}/error/r_dot",
        tuple("r_dot" + a for a in _ARMS),
        _ARM_COLORS,
        lambda log: log.r_dot,
    ),
    TimeSeries(
        f"{PLOTS}/torque/tau", tuple("tau" + a for a in _ARMS), _ARM_COLORS, _channel("tau")
    ),
    TimeSeries(
        f"{PLOTS}/torque/tau_applied",
        tuple("tau_applied" + a for a in _ARMS),
        _DESIRED_COLORS,
        _channel("tau_applied"),
    ),
    TimeSeries(
        f"{PLOTS}/sensing/delta_meas",
        tuple("delta_meas" + a for a in _ARMS),
        _ARM_COLORS,
        _channel("delta_meas"),
    ),
    TimeSeries(
        f"{PLOTS}/sensing/angle_error",
        tuple("delta_meas - delta" + a for a in _ARMS),
        _ARM_COLORS,
        lambda log: log["delta_meas"] - log["delta"],
    ),
    TimeSeries(
        f"{PLOTS}/sensing/rate_error",
        tuple("delta_dot_meas - delta_dot" + a for a in _ARMS),
        _ARM_COLORS,
        lambda log: log["delta_dot_meas"] - log["delta_dot"],
    ),
    TimeSeries(f"{PLOTS}/adaptive/rho_hat", ("rho_hat",), ((150, 80, 200),), _channel("rho_hat")),
    TimeSeries(
        f"{PLOTS}/adaptive/gamma_bound", ("Gamma",), ((220, 150, 30),), _channel("gamma_bound")
    ),
    TimeSeries(
        f"{PLOTS}/loop_closure_error",
        ("loop closure",),
        ((200, 60, 60),),
        _channel("loop_closure_error"),
    ),
    TimeSeries(
        f"{PLOTS}/uncertainty/platform_mass",
        ("mo(t)",),
        ((60, 140, 200),),
        _channel("platform_mass"),
    ),
    TimeSeries(
        f"{PLOTS}/uncertainty/normal_force",
        ("Fn(t)",),
        ((120, 120, 120),),
        _channel("normal_force"),
    ),
    TimeSeries(
        f"{PLOTS}/uncertainty/disturbance",
        tuple("Fe" + a for a in _ARMS),
        _ARM_COLORS,
        _channel("disturbance"),
    ),
)


def _import_rerun():
    try:
        import rerun as rr
        import rerun.blueprint as rrb
    except ImportError:  # a declared dependency; keep the hint for trimmed installs
        from delta_arc.errors import DependencyError

        raise DependencyError(
            "recordings need the Rerun SDK: pip install 'rerun-sdk>=0.41'"
        ) from None
    return rr, rrb


# --- the robot's shapes --------------------------------------------------------------------------


@dataclass(frozen=True)
class _BodyShapes:
    """Static geometry of one MuJoCo body, in the body frame, grouped by Rerun archetype."""

    body_id: int
    entity: str
    archetypes: dict[str, Any]  # child name -> rerun archetype


def _quat_xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) -> Rerun (x, y, z, w), along the last axis."""
    return np.concatenate([wxyz[..., 1:], wxyz[..., :1]], axis=-1)


def _body_shapes(model, rr) -> list[_BodyShapes]:
    """One entry per body that has drawable geoms (capsule, cylinder, box, sphere, ellipsoid)."""
    import mujoco

    g = mujoco.mjtGeom
    per_body: dict[int, dict[str, list[dict[str, Any]]]] = {}
    for gid in range(model.ngeom):
        body = int(model.geom_bodyid[gid])
        if body == 0:  # the world's floor and decorations: not the robot
            continue
        kind = int(model.geom_type[gid])
        size = model.geom_size[gid]
        pos = model.geom_pos[gid]
        quat = model.geom_quat[gid]
        rgba = np.clip(np.round(model.geom_rgba[gid] * 255), 0, 255).astype(np.uint8)
        item: dict[str, Any] = {"quat": _quat_xyzw(quat), "rgba": rgba}
        if kind == g.mjGEOM_CAPSULE:
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, quat)
            # Rerun's capsule runs from its origin along +z; MuJoCo's is centred on pos.
            item.update(
                shape="capsules",
                length=2 * size[1],
                radius=size[0],
                origin=pos - rot.reshape(3, 3)[:, 2] * size[1],
            )
        elif kind == g.mjGEOM_CYLINDER:
            item.update(shape="cylinders", length=2 * size[1], radius=size[0], origin=pos)
        elif kind == g.mjGEOM_BOX:
            item.update(shape="boxes", half_size=size.copy(), origin=pos)
        elif kind == g.mjGEOM_SPHERE:
            item.update(shape="ellipsoids", half_size=np.full(3, size[0]), origin=pos)
        elif kind == g.mjGEOM_ELLIPSOID:
            item.update(shape="ellipsoids", half_size=size.copy(), origin=pos)
        else:  # planes, meshes, height fields: nothing the robot uses
            continue
        per_body.setdefault(body, {}).setdefault(item["shape"], []).append(item)
    out = []
    for body, shapes in sorted(per_body.items()):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body_{body}"
        archetypes = {}
        for shape, items in shapes.items():
            quats = np.array([i["quat"] for i in items])
            colors = np.array([i["rgba"] for i in items])
            origins = np.array([i["origin"] for i in items])
            solid = rr.components.FillMode.Solid
            if shape == "capsules":
                archetypes[shape] = rr.Capsules3D(
                    lengths=[i["length"] for i in items],
                    radii=[i["radius"] for i in items],
                    translations=origins,
                    quaternions=quats,
                    colors=colors,
                )
            elif shape == "cylinders":
                archetypes[shape] = rr.Cylinders3D(
                    lengths=[i["length"] for i in items],
                    radii=[i["radius"] for i in items],
                    centers=origins,
                    quaternions=quats,
                    colors=colors,
                    fill_mode=solid,
                )
            elif shape == "boxes":
                archetypes[shape] = rr.Boxes3D(
                    half_sizes=[i["half_size"] for i in items],
                    centers=origins,
                    quaternions=quats,
                    colors=colors,
                    fill_mode=solid,
                )
            else:
                archetypes[shape] = rr.Ellipsoids3D(
                    half_sizes=[i["half_size"] for i in items],
                    centers=origins,
                    quaternions=quats,
                    colors=colors,
                    fill_mode=solid,
                )
        out.append(_BodyShapes(body, f"{ROBOT}/{name}", archetypes))
    return out


def pose_ticks(t: np.ndarray, rate_hz: float, previous_time: float | None = None) -> np.ndarray:
    """Indices of the ticks that start a new pose frame at ``rate_hz`` of simulated time.

    A tick starts a frame when ``floor(t * rate_hz)`` moves on from the tick before it (the tick
    ``previous_time``, or none for the first tick, which always starts one).

    Args:
        t: (T,) tick times [s], increasing.
        rate_hz: Pose frame rate [Hz] of simulated time.
        previous_time: Time of the tick before ``t[0]`` [s], if any.

    Returns:
        (F,) increasing indices into ``t``.
    """
    frame = np.floor(np.asarray(t, dtype=float) * rate_hz + 1e-9)
    before = -np.inf if previous_time is None else math.floor(previous_time * rate_hz + 1e-9)
    return np.flatnonzero(np.diff(frame, prepend=before) > 0)


class _EvenSample:
    """Every ``stride``-th row of a stream of points, at most ``limit`` of them (and the last).

    The stride doubles whenever the sample would exceed ``limit``, so memory stays bounded
    whatever the length of the stream, and the sample stays evenly spread.
    """

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.stride = 1
        self.seen = 0
        self._rows = np.empty((0, 3))
        self._last: np.ndarray | None = None

    def add(self, points: np.ndarray) -> None:
        n = len(points)
        if n == 0:
            return
        local = np.arange((-self.seen) % self.stride, n, self.stride)
        self._rows = np.concatenate([self._rows, points[local]])
        self.seen += n
        self._last = np.array(points[-1])
        while len(self._rows) > self.limit:
            self._rows = self._rows[::2].copy()
            self.stride *= 2

    def points(self) -> np.ndarray:
        """The sample, ending with the last point seen."""
        if self._last is None or (self.seen - 1) % self.stride == 0:
            return self._rows
        return np.concatenate([self._rows, self._last[None]])


def _decimated(points: np.ndarray, max_points: int) -> np.ndarray:
    """At most ``max_points`` rows of ``points``, evenly spread, keeping the first and the last."""
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) <= max_points:
        return points
    index = np.unique(np.linspace(0, len(points) - 1, max_points).round().astype(int))
    return points[index]


# --- markdown and values for the run's text ------------------------------------------------------


def _json_text(value: Any) -> str:
    """A meta value as JSON text.

    Stored as text, not as native Arrow types: Rerun fixes an AnyValues component's type per
    name for the whole process, so 10 in one run and 0.1 in the next would drop the second.
    """
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        value = value.tolist()
    return json.dumps(value, default=str)


def _markdown_table(title: str, items: Mapping[str, Any]) -> str:
    lines = [f"## {title}", "", "| name | value |", "|---|---|"]
    for key, value in items.items():
        if isinstance(value, float | np.floating):
            text = f"{float(value):.6g}"
        else:
            text = json.dumps(value, default=str) if not isinstance(value, str) else value
        cell = text.replace("|", "\\|")
        lines.append(f"| `{key}` | {cell} |")
    if not items:
        lines.append("| (none) | |")
    return "\n".join(lines) + "\n"


# --- the recorder --------------------------------------------------------------------------------


def default_blueprint():
    """The 3-D robot beside the time-series panels (angles, errors, torques, adaptation, ...)."""
    _, rrb = _import_rerun()
    # The legend in the top right: the curves' transients, at the start (left), stay visible.
    legend = rrb.PlotLegend(corner=rrb.components.Corner2D.RightTop)

    def ts(**kwargs):
        return rrb.TimeSeriesView(plot_legend=legend, **kwargs)

    plots = rrb.Vertical(
        ts(origin=f"{PLOTS}/joint_angle", name="delta vs delta_d [rad]"),
        rrb.Horizontal(
            ts(origin=f"{PLOTS}/error/r", name="r = delta - delta_d [rad]"),
            ts(origin=f"{PLOTS}/error/r_dot", name="r_dot [rad/s]"),
        ),
        rrb.Tabs(
            ts(origin=f"{PLOTS}/torque", name="tau commanded / applied [N m]"),
            ts(origin=f"{PLOTS}/sensing/delta_meas", name="delta the controller saw [rad]"),
            ts(origin=f"{PLOTS}/sensing/angle_error", name="measured - true angle [rad]"),
            ts(origin=f"{PLOTS}/sensing/rate_error", name="measured - true rate [rad/s]"),
        ),
        rrb.Horizontal(
            ts(origin=f"{PLOTS}/adaptive/rho_hat", name="rho_hat [-]"),
            ts(origin=f"{PLOTS}/adaptive/gamma_bound", name="Gamma [N m]"),
        ),
        rrb.Tabs(
            ts(origin=f"{PLOTS}/loop_closure_error", name="loop closure [m]"),
            ts(origin=f"{PLOTS}/uncertainty/platform_mass", name="payload mo [kg]"),
            ts(origin=f"{PLOTS}/uncertainty/normal_force", name="friction Fn [N]"),
            ts(origin=f"{PLOTS}/uncertainty/disturbance", name="disturbance Fe [N m]"),
        ),
    )
    left = rrb.Vertical(
        rrb.Spatial3DView(origin=ROBOT, name="Delta robot"),
        rrb.Tabs(
            rrb.TextDocumentView(origin=SUMMARY, name="summary"),
            rrb.TextDocumentView(origin=PARAMETERS, name="parameters"),
            rrb.TextDocumentView(origin=PROVENANCE, name="provenance"),
        ),
        row_shares=[3, 1],
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, plots, column_shares=[2, 3]),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=True,
    )


def viewer_url(address: str) -> str:
    """A gRPC URL for `rr.GrpcSink` from ``HOST:PORT`` or a full ``rerun+http://`` URL.

    Raises:
        ConfigError: If the address is neither.
    """
    address = address.strip()
    if address.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        return address
    host, sep, port = address.rpartition(":")
    if sep and host and port.isdigit():
        return f"rerun+http://{host}:{port}/proxy"
    raise ConfigError(
        "connect",
        address,
        "HOST:PORT or a rerun+http://HOST:PORT/proxy URL",
        "a viewer started with `rerun` listens on rerun+http://127.0.0.1:9876/proxy",
    )


class RecordingWriter:
    """Writes a run's Rerun recording block by block, as the runner produces it.

    Each `append` takes a block of consecutive ticks (a `RunLog` holding only the new rows) into
    the batch being gathered; each batch sent carries its time series, its body poses and the
    actual path's trail up to each pose frame, and flushes the file. `close` sends what is left,
    logs the desired path and the summary and finishes the file. This is
    the sink interface the live viewer (`delta_arc.outputs.viewer.LiveViewer`) shares. Use it as a
    context manager so the recording is finished, and the file renamed into place, even when
    the run raises.

    Args:
        path: The ``.rrd`` file to write, or None to only stream to a viewer.
        meta: The run's parameters (`RunLog.meta`); the first block's when omitted.
        model_path: MJCF file for the robot's shapes; the committed scene of
            ``meta["variant"]`` (default ``"distributed"``) when omitted.
        spawn: Start a Rerun viewer and stream to it as well.
        connect: Stream to a running viewer at ``HOST:PORT`` or a ``rerun+http://.../proxy`` URL.
        pose_rate_hz: Rate of the 3-D poses and trail points [Hz] of simulated time.
        recording_name: Name shown in the viewer (default: controller and plant from meta).
        spawn_port: Port of a spawned viewer.
        provenance: What produced the run (`delta_arc.outputs.provenance.provenance`); computed here
            (with the hash of ``meta["scenario"]``) when omitted. Logged as recording
            properties and as the ``run/provenance`` text document.
        batch_rows: Rows gathered before they are sent (`DEFAULT_BATCH_ROWS`); 1 sends every
            block as it comes.

    Raises:
        ConfigError: If there is nowhere to send the recording or a setting is invalid.
    """

    #: The runner may append from its second thread (`delta_arc.sim.runner.Sink`): Rerun's
    #: recording streams take data from any thread.
    thread_safe = True

    def __init__(
        self,
        path: str | Path | None = None,
        meta: Mapping[str, Any] | None = None,
        *,
        model_path: str | Path | None = None,
        spawn: bool = False,
        connect: str | None = None,
        pose_rate_hz: float = DEFAULT_POSE_RATE_HZ,
        recording_name: str | None = None,
        spawn_port: int = 9876,
        provenance: Mapping[str, Any] | None = None,
        batch_rows: int = DEFAULT_BATCH_ROWS,
    ) -> None:
        if path is None and not spawn and connect is None:
            raise ConfigError("path", None, "a .rrd path, spawn=True or connect=ADDRESS")
        if not (math.isfinite(pose_rate_hz) and pose_rate_hz > 0):
            raise ConfigError("pose_rate_hz", pose_rate_hz, "a finite rate > 0 Hz")
        if isinstance(batch_rows, bool) or not isinstance(batch_rows, int) or batch_rows < 1:
            raise ConfigError("batch_rows", batch_rows, "a whole number of rows >= 1")
        self.path = Path(path) if path is not None else None
        self._tmp = self.path.with_name(self.path.name + ".tmp") if self.path else None
        self._meta = dict(meta) if meta is not None else None
        self._model_path = Path(model_path) if model_path is not None else None
        self._spawn = spawn
        self._spawn_port = spawn_port
        self._connect = viewer_url(connect) if connect is not None else None
        self.pose_rate_hz = float(pose_rate_hz)
        self._recording_name = recording_name
        self._provenance = dict(provenance) if provenance is not None else None
        self._rr, _ = _import_rerun()
        self._rec: _Streams | None = None
        self.batch_rows = batch_rows
        self._pending: list[RunLog] = []  # blocks appended, not yet sent
        self._pending_rows = 0
        self._pending_since = 0.0  # wall time of the first pending block
        self._appended = 0  # ticks appended so far
        self._sent = 0  # ticks sent so far
        self._last_time: float | None = None  # of the last tick appended
        self._last_sent_time: float | None = None  # of the last tick sent
        self._trail_buffer = np.empty((1024, 3), np.float32)  # actual platform positions,
        self._trail_size = 0  # one per pose frame
        self._desired = _EvenSample(2 * MAX_PATH_POINTS)  # desired platform positions
        self._closed = False
        self._file_error: RecordingError | None = None  # the .rrd could not be written

    # --- lifecycle -------------------------------------------------------------------------------

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.close()
        except RecordingError:
            if exc_type is None:  # never hide the run's own exception behind a viewer problem
                raise

    @property
    def rows_sent(self) -> int:
        """Ticks sent to Rerun so far (the batch being gathered is not)."""
        return self._sent

    @property
    def rows_appended(self) -> int:
        """Ticks appended so far, sent or gathered in the current batch."""
        return self._appended

    def _start(self, block: RunLog) -> None:
        import mujoco

        rr = self._rr
        if self._meta is None:
            self._meta = dict(block.meta)
        meta = self._meta
        self._model, model_path = mjcf.run_model(meta, self._model_path)
        self._data = mujoco.MjData(self._model)
        nq = block.arrays["qpos"].shape[1]
        if nq != self._model.nq:
            raise ConfigError(
                "log qpos width", nq, f"nq = {self._model.nq} of {model_path}", "pass model_path="
            )
        # Streams only once the model is known to fit: a refused log leaves no file behind.
        if self._tmp is not None:
            self._tmp.parent.mkdir(parents=True, exist_ok=True)
        spawn_port = self._spawn_port if self._spawn else None
        rec = _Streams(rr, self._tmp, self._connect, spawn_port, default_blueprint())
        self._rec = rec
        name = self._recording_name or " / ".join(
            str(meta[k]) for k in ("controller", "plant", "variant") if k in meta
        )
        if name:
            rec.send_recording_name(name)
        self._log_provenance(rec, meta)
        self._bodies = _body_shapes(self._model, rr)
        rec.log(ROBOT, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for body in self._bodies:
            for child, archetype in body.archetypes.items():
                rec.log(f"{body.entity}/{child}", archetype, static=True)
        for series in TIME_SERIES:
            rec.log(
                series.entity,
                rr.SeriesLines(names=list(series.names), colors=list(series.colors)),
                static=True,
            )
        # Style only: static positions (strips) would shadow the moving ones.
        rec.log(TARGET, rr.Points3D.from_fields(radii=0.008, colors=[(40, 200, 80)]), static=True)
        rec.log(
            ACTUAL_PATH,
            rr.LineStrips3D.from_fields(radii=ACTUAL_PATH_RADIUS, colors=[ACTUAL_PATH_COLOR]),
            static=True,
        )
        mujoco.mj_kinematics(self._model, self._data)
        for body in self._bodies:
            if self._model.body_weldid[body.body_id] == 0:  # welded to the world: never moves
                rec.log(
                    body.entity,
                    rr.Transform3D(
                        translation=self._data.xpos[body.body_id],
                        quaternion=_quat_xyzw(self._data.xquat[body.body_id]),
                    ),
                    static=True,
                )
        self._moving = [b for b in self._bodies if self._model.body_weldid[b.body_id] != 0]
        self._log_meta(rec, meta)

    def _log_provenance(self, rec, meta: Mapping[str, Any]) -> None:
        from delta_arc.outputs import provenance as prov

        info = self._provenance
        if info is None:
            info = prov.provenance()
            scenario = meta.get("scenario")
            if isinstance(scenario, Mapping):
                info["scenario_sha256"] = prov.scenario_hash(scenario)
        values = {str(k): _json_text(v) for k, v in info.items()}
        rec.send_property(PROVENANCE_PROPERTY, self._rr.AnyValues(**values))
        text = "## Provenance\n\n" + prov.markdown(info) + "\n"
        rec.log(PROVENANCE, self._rr.TextDocument(text, media_type="text/markdown"), static=True)
        rec.log(PROVENANCE, self._rr.AnyValues(**values), static=True)

    def _log_meta(self, rec, meta: Mapping[str, Any], summary: Mapping | None = None) -> None:
        rr = self._rr
        parameters = {k: v for k, v in meta.items() if k != "summary"}
        summary = summary if summary is not None else (meta.get("summary") or {})
        for entity, title, items in (
            (PARAMETERS, "Run parameters", parameters),
            (SUMMARY, "Summary", summary),
        ):
            text = _markdown_table(title, items)
            rec.log(entity, rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)
            if items:
                values = {str(k): _json_text(v) for k, v in items.items()}
                rec.log(entity, rr.AnyValues(**values), static=True)

    def append(self, block: RunLog) -> int:
        """Takes a block of consecutive ticks (the rows after those already appended).

        The block joins the batch being gathered, which is sent (and the file flushed) once it
        holds ``batch_rows`` rows or, with a viewer attached, has waited `VIEWER_MAX_WAIT_S`;
        `flush` and `close` send it at once. The block is copied: the caller may reuse it.

        Args:
            block: A log holding only the new ticks (`log_block`); may be empty.

        Returns:
            The number of ticks taken.

        Raises:
            RecordingError: If the writer is closed or the block starts before the last tick.
        """
        if self._closed:
            raise RecordingError(self.path or "viewer", "the recorder is closed")
        if len(block) == 0:
            return 0
        t = block["t"]
        if self._last_time is not None and t[0] <= self._last_time:
            raise RecordingError(
                self.path or "viewer",
                f"a block starting at t = {t[0]:.6g} s after one ending at {self._last_time:.6g} s",
            )
        if self._rec is None:
            self._start(block)  # a log that does not fit the model is refused at once
        if not self._pending:
            self._pending_since = time.monotonic()
        arrays = {name: np.array(block[name]) for name in block.arrays}
        self._pending.append(RunLog(arrays=arrays, size=len(block), meta=block.meta))
        self._pending_rows += len(block)
        self._appended += len(block)
        self._last_time = float(t[-1])
        viewer_waited = (
            self._streams().viewer is not None
            and time.monotonic() - self._pending_since >= VIEWER_MAX_WAIT_S
        )
        if self._pending_rows >= self.batch_rows or viewer_waited:
            self.flush()
        return len(block)

    def flush(self) -> int:
        """Sends the batch being gathered and flushes the file; returns the ticks sent."""
        if not self._pending:
            return 0
        blocks, self._pending, self._pending_rows = self._pending, [], 0
        if len(blocks) == 1:
            batch = blocks[0]
        else:
            nq = blocks[0].arrays["qpos"].shape[1]
            batch = RunLog.concatenate(blocks, nq, blocks[0].meta)
        streams = self._streams()
        try:  # a file that cannot take the batch fails here, before Rerun's writer stalls
            streams.check_room(sum(a.nbytes for a in batch.arrays.values()))
        except RecordingError as exc:
            self._file_error = self._file_error or exc
        if not streams.streams:  # the file failed and there is no viewer: nothing to send to
            return 0
        self._send_rows(batch)
        self._sent += len(batch)
        self._last_sent_time = float(batch["t"][-1])
        try:
            streams.flush(wait_for_viewers=False)
        except RecordingError as exc:  # the run goes on; close reports it
            self._file_error = exc
        return len(batch)

    def _send_rows(self, block: RunLog) -> None:
        import mujoco

        rr, rec = self._rr, self._streams()
        t = block["t"]
        index = [rr.TimeColumn(TIMELINE, duration=t)]
        for series in TIME_SERIES:
            values = np.asarray(series.values(block), dtype=float)
            rec.send_columns(
                series.entity,
                indexes=index,
                columns=rr.Scalars.columns(scalars=values.reshape(len(t), -1)),
            )
        self._desired.add(block["platform_pos_d"])
        frames = pose_ticks(t, self.pose_rate_hz, self._last_sent_time)
        is_last = len(block) - 1
        if frames[-1:].tolist() != [is_last]:  # show the latest pose a partial log reached
            frames = np.append(frames, is_last)
        self._send_trail(t, block["platform_pos"], frames)
        qpos = block["qpos"][frames]
        finite = np.all(np.isfinite(qpos), axis=1)  # no qpos logged (record_qpos=False), or NaN
        frames, qpos = frames[finite], qpos[finite]
        if len(frames) == 0:
            return
        m, d = self._model, self._data
        ids = np.array([b.body_id for b in self._moving], dtype=int)
        pos = np.empty((len(frames), len(ids), 3))
        quat = np.empty((len(frames), len(ids), 4))
        for k, q in enumerate(qpos):
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            pos[k] = d.xpos[ids]
            quat[k] = d.xquat[ids]
        quat = _quat_xyzw(quat)
        frame_index = [rr.TimeColumn(TIMELINE, duration=t[frames])]
        for k, body in enumerate(self._moving):
            rec.send_columns(
                body.entity,
                indexes=frame_index,
                columns=rr.Transform3D.columns(translation=pos[:, k], quaternion=quat[:, k]),
            )
        rec.send_columns(
            TARGET,
            indexes=frame_index,
            columns=rr.Points3D.columns(positions=block["platform_pos_d"][frames]),
        )

    def _send_trail(self, t: np.ndarray, platform_pos: np.ndarray, frames: np.ndarray) -> None:
        """The actual path up to each pose frame, one strip per frame (at most `MAX_TRAIL_POINTS`).

        Older parts of a long trail are thinned evenly, so each row stays small and the whole
        recording grows linearly with the run, not with its square.
        """
        rr = self._rr
        points = np.asarray(platform_pos[frames], dtype=np.float32)
        finite = np.all(np.isfinite(points), axis=1)
        points, times = points[finite], t[frames][finite]
        if len(points) == 0:
            return
        start = self._trail_size
        self._trail_size += len(points)
        if self._trail_size > len(self._trail_buffer):
            grown = np.empty((max(2 * len(self._trail_buffer), self._trail_size), 3), np.float32)
            grown[:start] = self._trail_buffer[:start]
            self._trail_buffer = grown
        trail = self._trail_buffer
        trail[start : self._trail_size] = points
        strips = []
        for n in range(start + 1, self._trail_size + 1):
            if n <= MAX_TRAIL_POINTS:
                strips.append(trail[:n])
            else:
                index = np.linspace(0, n - 1, MAX_TRAIL_POINTS).round().astype(np.intp)
                strips.append(trail[index])
        self._streams().send_columns(
            ACTUAL_PATH,
            indexes=[rr.TimeColumn(TIMELINE, duration=times)],
            columns=rr.LineStrips3D.columns(strips=strips),
        )

    def close(
        self, summary: Mapping[str, Any] | None = None, *, meta: Mapping[str, Any] | None = None
    ) -> Path | None:
        """Logs the desired path and the summary, and finishes the recording.

        Args:
            summary: The run's summary metrics (default: ``meta["summary"]``, if any).
            meta: The run's final parameters, if they changed since the start (re-logged).

        Returns:
            The ``.rrd`` path, or None when only streaming to a viewer (or nothing was sent).

        Raises:
            RecordingError: If a viewer could not be reached (the file is complete anyway).
        """
        if self._closed:
            return self.path if self.path is not None and self.path.is_file() else None
        viewer_error = None
        try:
            if self._rec is not None:
                if meta is not None:
                    self._meta = dict(meta)
                self.flush()
                self._log_desired_path()
                self._log_meta(self._rec, self._meta or {}, summary)
        finally:
            self._closed = True
            if self._rec is not None:
                try:
                    viewer_error = self._rec.close()
                except RecordingError as exc:
                    self._file_error = self._file_error or exc
            if self._tmp is not None and self.path is not None and self._tmp.is_file():
                if self._file_error is None:
                    self._tmp.replace(self.path)
                else:  # what reached the disk, readable up to where it stopped
                    self._tmp.replace(self.path.with_name(self.path.name + ".partial"))
        if self._file_error is not None:
            name = self.path.name if self.path is not None else "recording"
            raise RecordingError(
                name, f"{self._file_error.problem}; the part written is in {name}.partial"
            )
        if viewer_error:
            written = f"; {self.path} is complete" if self.path is not None else ""
            raise RecordingError(
                viewer_error[0], f"no Rerun viewer reached ({viewer_error[1]}){written}"
            )
        return self.path if self.path is not None and self.path.is_file() else None

    def _streams(self) -> _Streams:
        if self._rec is None:
            raise ConfigError("recording", "not started", "a block appended first (append)")
        return self._rec

    def _log_desired_path(self) -> None:
        rr = self._rr
        strip = _decimated(self._desired.points(), MAX_PATH_POINTS)
        if len(strip) >= 2:
            self._streams().log(
                DESIRED_PATH,
                rr.LineStrips3D([strip], radii=0.0015, colors=[(40, 200, 80)]),
                static=True,
            )


def log_block(log: RunLog, start: int, stop: int | None = None) -> RunLog:
    """Ticks ``start:stop`` of ``log`` as a log of their own (views, no copy), same meta."""
    stop = len(log) if stop is None else min(stop, len(log))
    start = min(max(0, start), stop)
    arrays = {name: values[start:stop] for name, values in log.arrays.items()}
    return RunLog(arrays=arrays, size=stop - start, meta=log.meta)


class RunRecorder:
    """Feeds a growing `RunLog` to a `RecordingWriter`: each `append` sends the new rows.

    For callers that fill one log in place during a run; `RecordingWriter` takes blocks.
    Arguments are those of `RecordingWriter` (less ``meta``, taken from the log).
    """

    def __init__(self, path: str | Path | None = None, **kwargs: Any) -> None:
        self._writer = RecordingWriter(path, **kwargs)
        self.path = self._writer.path

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._writer.__exit__(exc_type, exc, tb)

    @property
    def rows_sent(self) -> int:
        """Ticks of the log sent so far."""
        return self._writer.rows_sent

    def append(self, log: RunLog) -> int:
        """Sends the rows of ``log`` added since the last call and flushes; returns their number.

        Raises:
            RecordingError: If the recorder is closed or the log shrank.
        """
        sent = self._writer.rows_appended
        if self._writer._closed:
            raise RecordingError(self.path or "viewer", "the recorder is closed")
        if len(log) < sent:
            raise RecordingError(
                self.path or "viewer", f"the log shrank from {sent} to {len(log)} rows"
            )
        taken = self._writer.append(log_block(log, sent))
        self._writer.flush()
        return taken

    def close(self, log: RunLog | None = None) -> Path | None:
        """Sends what is left of ``log``, its desired path and summary, and finishes the file.

        Args:
            log: The finished (or stopped) log; None to finish with what was appended.

        Returns:
            The ``.rrd`` path, or None when only streaming to a viewer (or nothing was sent).

        Raises:
            ConfigError: If no row was ever given (an empty recording is not written).
            RecordingError: If a viewer could not be reached (the file is complete anyway).
        """
        if log is None or self._writer._closed:
            return self._writer.close()
        try:
            if len(log) == 0 and self._writer.rows_appended == 0:
                raise ConfigError("log", "0 rows", "at least one tick to record")
            self.append(log)
        except BaseException:
            self._writer.close()
            raise
        return self._writer.close(log.meta.get("summary"), meta=log.meta)


class _Streams:
    """One recording sent to a file and/or viewers, as two streams with one recording id.

    The file stream flushes blockingly (its data must reach the disk); the viewer stream never
    waits longer than `VIEWER_TIMEOUT_S`, so an absent viewer cannot stall a run.
    """

    def __init__(
        self, rr, file: Path | None, url: str | None, spawn_port: int | None, blueprint
    ) -> None:
        import uuid

        recording_id = str(uuid.uuid4())
        self.file = self.viewer = None
        self.path = file
        self.urls = [url] if url is not None else []
        if url is not None or spawn_port is not None:
            self.viewer = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
            if spawn_port is not None:
                _spawn_viewer(rr, spawn_port, self.viewer)
                self.urls.append(f"rerun+http://127.0.0.1:{spawn_port}/proxy")
            sinks = [rr.GrpcSink(u) for u in dict.fromkeys(self.urls)]
            self.viewer.set_sinks(*sinks, default_blueprint=blueprint)
        if file is not None:
            self.file = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
            self.file.set_sinks(rr.FileSink(str(file)), default_blueprint=blueprint)
        self.streams = [s for s in (self.file, self.viewer) if s is not None]

    def log(self, *args, **kwargs) -> None:
        for stream in self.streams:
            stream.log(*args, **kwargs)

    def send_columns(self, *args, **kwargs) -> None:
        for stream in self.streams:
            stream.send_columns(*args, **kwargs)

    def send_recording_name(self, name: str) -> None:
        for stream in self.streams:
            stream.send_recording_name(name)

    def send_property(self, name: str, values) -> None:
        for stream in self.streams:
            stream.send_property(name, values)

    def flush(self, wait_for_viewers: bool) -> None:
        if self.file is not None:
            self._flush_file()
        if self.viewer is not None and not wait_for_viewers:
            self.viewer.flush(timeout_sec=0.0)

    def check_room(self, nbytes: int) -> None:
        """Fails fast when the file cannot take about ``nbytes`` more (disk, ``ulimit -f``).

        Rerun's file writer stops at its first write error, and the bytes cut off are lost:
        the room is checked before the data is sent. The file stream is closed on failure.

        Raises:
            RecordingError: Naming the limit.
        """
        if self.file is None or self.path is None:
            return
        problem = _no_room(self.path, 2 * nbytes + FILE_MARGIN_BYTES)
        if problem is not None:
            self._fail_file(problem)

    def _fail_file(self, problem: str) -> None:
        assert self.file is not None
        self.file.disconnect()
        self.file = None
        self.streams = [s for s in (self.file, self.viewer) if s is not None]
        raise RecordingError(
            self.path,
            f"cannot be written ({problem}); free space, or leave it out with `Outputs(rrd=False)`",
        )

    def _flush_file(self) -> None:
        """Flushes the file stream within `FILE_FLUSH_TIMEOUT_S`, never for ever.

        A write error (a full disk, ``ulimit -f``) stops Rerun's file writer, after which an
        unbounded flush blocks for good.

        Raises:
            RecordingError: If the file could not be written.
        """
        assert self.file is not None and self.path is not None
        try:
            self.file.flush(timeout_sec=FILE_FLUSH_TIMEOUT_S)
        except RuntimeError as exc:
            self._fail_file(f"{first_line(exc)}: a full disk or a file-size limit, ulimit -f?")

    def close(self) -> tuple[str, str] | None:
        """Finishes every stream; returns (url, problem) if the viewers were not reached.

        Raises:
            RecordingError: If the file could not be written (the viewers are closed first).
        """
        error = None
        file_error = None
        if self.file is not None:
            try:
                self.check_room(0)
                self._flush_file()
            except RecordingError as exc:
                file_error = exc
            else:
                self.file.disconnect()
                problem = _no_room(self.path, 0) if self.path is not None else None
                if problem is not None:  # the last bytes were cut off at the limit
                    file_error = RecordingError(self.path, f"is cut short ({problem})")
        if self.viewer is not None:
            try:
                self.viewer.flush(timeout_sec=VIEWER_TIMEOUT_S)
            except RuntimeError as exc:
                error = (", ".join(self.urls), first_line(exc))
            self.viewer.disconnect()
        if file_error is not None:
            raise file_error
        return error


def _no_room(path: Path, nbytes: int) -> str | None:
    """Why ``path`` cannot grow by ``nbytes`` (a file-size limit, a full disk), or None."""
    import resource
    import shutil

    try:
        size = path.stat().st_size if path.exists() else 0
        free = shutil.disk_usage(path.parent).free
    except OSError as exc:
        return exc.strerror or str(exc)
    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    if soft != resource.RLIM_INFINITY and size + nbytes >= soft:
        return f"the file-size limit (ulimit -f) of {soft} bytes is reached"
    if free <= nbytes:
        return f"the disk is full ({free} bytes free)"
    return None


def _spawn_viewer(rr, port: int, stream) -> None:
    """Starts the Rerun viewer (the ``rerun`` beside this Python first, else the one on PATH)."""
    import shutil
    import sys

    beside = Path(sys.executable).with_name("rerun")
    executable = str(beside) if beside.is_file() else shutil.which("rerun")
    if executable is None:
        from delta_arc.errors import DependencyError

        raise DependencyError(
            "spawn needs the Rerun viewer: pip install 'rerun-sdk>=0.41' provides `rerun`; "
            "or start a viewer elsewhere and pass connect=HOST:PORT"
        )
    rr.spawn(port=port, connect=False, executable_path=executable, recording=stream)


def write_recording(
    log: RunLog,
    path: str | Path | None = None,
    *,
    model_path: str | Path | None = None,
    spawn: bool = False,
    connect: str | None = None,
    pose_rate_hz: float = DEFAULT_POSE_RATE_HZ,
    recording_name: str | None = None,
) -> Path | None:
    """Records a finished (or partial, at least one tick) run to ``path`` and/or a viewer.

    Args:
        log: The run's log.
        path: The ``.rrd`` file, or None to stream only (``spawn`` or ``connect``).
        model_path: MJCF file of the robot (default: the scene of ``log.meta["variant"]``).
        spawn: Start a Rerun viewer and stream to it.
        connect: Stream to a running viewer (``HOST:PORT`` or ``rerun+http://HOST:PORT/proxy``).
        pose_rate_hz: Rate of the 3-D poses [Hz] of simulated time.
        recording_name: Name shown in the viewer.

    Returns:
        The written ``.rrd`` path, or None when streaming only.

    Raises:
        ConfigError: If the log is empty, or there is nowhere to send the recording.
        RecordingError: If a viewer could not be reached (the file is complete anyway).
    """
    if len(log) == 0:
        raise ConfigError("log", "0 rows", "at least one tick to record")
    with RecordingWriter(
        path,
        log.meta,
        model_path=model_path,
        spawn=spawn,
        connect=connect,
        pose_rate_hz=pose_rate_hz,
        recording_name=recording_name,
    ) as writer:
        writer.append(log)
        return writer.close(log.meta.get("summary"))


# --- reading back --------------------------------------------------------------------------------


@dataclass(frozen=True)
class EntityInfo:
    """What a recording holds under one entity path.

    Attributes:
        path: Entity path (``/robot/platform``).
        rows: Rows on ``sim_time`` (0 for static-only entities).
        static_rows: Static rows.
        components: Component names.
    """

    path: str
    rows: int
    static_rows: int
    components: tuple[str, ...]


@dataclass(frozen=True)
class RecordingInfo:
    """A recording read back (see `read_recording`).

    Attributes:
        path: The file.
        application_id: Rerun application id.
        recording_id: Rerun recording id.
        entities: Per entity path, sorted.
        time_range: (first, last) ``sim_time`` [s], or None without temporal data.
        parameters: Run parameters logged under ``run/parameters``.
        summary: Summary metrics logged under ``run/summary``.
        has_footer: False for a file whose writer never finished (a crash).
        blueprint: Whether a default blueprint is stored.
    """

    path: str
    application_id: str
    recording_id: str
    entities: tuple[EntityInfo, ...]
    time_range: tuple[float, float] | None
    parameters: dict[str, Any]
    summary: dict[str, Any]
    has_footer: bool
    blueprint: bool

    def entity(self, path: str) -> EntityInfo:
        """The entity at ``path`` (with or without the leading slash).

        Raises:
            UnknownNameError: If the recording has no such entity.
        """
        from delta_arc.errors import UnknownNameError

        wanted = "/" + path.lstrip("/")
        for info in self.entities:
            if info.path == wanted:
                return info
        raise UnknownNameError("entity", path, [e.path for e in self.entities])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``delta-arc inspect --json``)."""
        return {
            "path": self.path,
            "application_id": self.application_id,
            "recording_id": self.recording_id,
            "timeline": TIMELINE,
            "time_range_s": list(self.time_range) if self.time_range else None,
            "entities": [
                {
                    "path": e.path,
                    "rows": e.rows,
                    "static_rows": e.static_rows,
                    "components": list(e.components),
                }
                for e in self.entities
            ],
            "parameters": self.parameters,
            "summary": self.summary,
            "has_footer": self.has_footer,
            "blueprint": self.blueprint,
        }


def _any_values(batch) -> dict[str, Any]:
    """Values of the last AnyValues row: component name -> value (decoded from JSON text)."""
    out = {}
    for name, column in zip(batch.schema.names, batch.columns, strict=True):
        if name.startswith("rerun.") or ":" in name:
            continue
        values = column.to_pylist()[-1]
        if not values:
            continue
        value = values[0] if len(values) == 1 else values
        if isinstance(value, str):
            try:
                value = json.loads(value)
            except ValueError:
                pass
        out[name] = value
    return out


def read_recording(path: str | Path) -> RecordingInfo:
    """Reads a ``.rrd`` file back with `rerun.chunk.RrdReader`.

    Args:
        path: The file.

    Returns:
        Entities, row counts, the ``sim_time`` range, parameters and summary metrics.

    Raises:
        RecordingError: If the file is missing or is not a Rerun recording.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(path, "no such file (expected a Rerun .rrd recording)")
    _import_rerun()
    from rerun.chunk import RrdReader

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            reader = RrdReader(path)
            recordings = reader.recordings()
            blueprints = reader.blueprints()
        except (RuntimeError, ValueError, OSError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise RecordingError(path, f"not a Rerun recording ({reason})") from None
    has_footer = not any("footer" in str(w.message) for w in caught)
    if not recordings:
        raise RecordingError(path, "a Rerun file without a recording (only a blueprint?)")
    store = recordings[0]
    rows: dict[str, int] = {}
    static_rows: dict[str, int] = {}
    components: dict[str, set[str]] = {}
    first, last = math.inf, -math.inf
    parameters: dict[str, Any] = {}
    summary: dict[str, Any] = {}
    try:
        chunks = reader.stream(store=store).to_chunks()
    except (RuntimeError, ValueError) as exc:
        raise RecordingError(path, f"cannot read its chunks ({exc})".splitlines()[0]) from None
    for chunk in chunks:
        entity = chunk.entity_path
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if not n.startswith("rerun.") and n != TIMELINE]
        components.setdefault(entity, set()).update(names)
        rows.setdefault(entity, 0)
        static_rows.setdefault(entity, 0)
        if chunk.is_static:
            static_rows[entity] += chunk.num_rows
            if entity in ("/" + PARAMETERS, "/" + SUMMARY):
                target = parameters if entity == "/" + PARAMETERS else summary
                target.update(_any_values(batch))
        elif TIMELINE in chunk.timeline_names:
            rows[entity] += chunk.num_rows
            column = batch.column(TIMELINE)
            if len(column):
                ns = column.cast("int64").to_numpy(zero_copy_only=False)
                first = min(first, ns.min() * 1e-9)
                last = max(last, ns.max() * 1e-9)
    entities = tuple(
        EntityInfo(p, rows[p], static_rows[p], tuple(sorted(components[p])))
        for p in sorted(rows)
        if not p.startswith("/__")
    )
    return RecordingInfo(
        path=str(path),
        application_id=str(store.application_id),
        recording_id=str(store.recording_id),
        entities=entities,
        time_range=(float(first), float(last)) if first <= last else None,
        parameters=parameters,
        summary=summary,
        has_footer=has_footer,
        blueprint=bool(blueprints),
    )


def format_recording(info: RecordingInfo) -> str:
    """Plain-text report of a recording (``delta-arc inspect``)."""
    lines = [f"{info.path}: Rerun recording {info.application_id} ({info.recording_id})"]
    if not info.has_footer:
        lines.append("  no footer: the writer never finished (crash?); data up to its last flush")
    if info.time_range:
        t0, t1 = info.time_range
        lines.append(f"{TIMELINE}: {t0:.6g} .. {t1:.6g} s")
    else:
        lines.append(f"{TIMELINE}: (no temporal data)")
    lines.append(f"blueprint: {'stored' if info.blueprint else 'none'}")
    width = max((len(e.path) for e in info.entities), default=10)
    lines.append(f"entities ({len(info.entities)}):")
    lines.append(f"  {'path':<{width}}  {'rows':>7}  {'static':>6}  components")
    for e in info.entities:
        comps = ", ".join(c.split(":")[-1] for c in e.components)
        lines.append(f"  {e.path:<{width}}  {e.rows:>7}  {e.static_rows:>6}  {comps}")
    for title, items in (("parameters", info.parameters), ("summary", info.summary)):
        lines.append(f"{title}:" + ("" if items else " (none)"))
        lines += _indented(items, "  ")
    return "\n".join(lines)


def _indented(items: Mapping[str, Any], pad: str) -> list[str]:
    """``key value`` lines, a nested table (the scenario's sections) indented under its key."""
    lines = []
    for key, value in items.items():
        if isinstance(value, Mapping):
            lines.append(f"{pad}{key}:")
            lines += _indented(value, pad + "  ")
            continue
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"{pad}{key:<{max(1, 34 - len(pad))}} {text}")
    return lines


# --- a synthetic run (tests, benchmarks, demos) --------------------------------------------------


def synthetic_log(
    duration_s: float = 1.0,
    control_rate_hz: float = 2000.0,
    *,
    variant: str = "distributed",
    amplitude_rad: float = 0.2,
    frequency_hz: float = 1.0,
    geometry: DeltaGeometry | None = None,
) -> RunLog:
    """A `RunLog` of a smooth made-up motion that really moves the robot (no simulation).

    Each arm follows ``HOME_DELTA + amplitude sin(2 pi f t + 2 pi k / 3)`` with a lagging copy
    as the desired angle; qpos comes from the closed-form closed-chain configuration, the other
    channels are smooth signals of the right shapes.

    Args:
        duration_s: Length of the run [s] (ticks = round(duration * rate), at least 1).
        control_rate_hz: Tick rate [Hz].
        variant: Model variant written to ``meta["variant"]``.
        amplitude_rad: Arm swing [rad].
        frequency_hz: Swing frequency [Hz].
        geometry: The robot (the paper's when omitted).

    Returns:
        A full log with ``meta`` (controller ``"synthetic"``, variant, gamma, rates, summary).
    """
    geometry = geometry or DeltaGeometry()
    n = max(1, round(duration_s * control_rate_hz))
    dt = 1.0 / control_rate_hz
    t = np.arange(n) * dt
    phase = 2 * math.pi * np.arange(3) / 3
    w = 2 * math.pi * frequency_hz
    arg = w * t[:, None] + phase
    lag = 0.05
    delta_d = HOME_DELTA + amplitude_rad * np.sin(arg)
    delta = HOME_DELTA + amplitude_rad * (1 - 0.1 * np.exp(-t[:, None])) * np.sin(arg - lag)
    model = loading.load_model(mjcf.model_path(variant), "as-written")
    qpos = mjcf.qpos_from_configuration(model, mjcf.closed_chain_configuration(geometry, delta))
    summary = {
        "rms_joint_error_rad_after_1s": float(np.sqrt(np.mean((delta - delta_d) ** 2))),
        "max_abs_torque_nm": 1.5,
        "max_rho_hat": float(1 + 0.5 * (1 - math.exp(-t[-1]))),
        "diverged": False,
    }
    meta = {
        "controller": "synthetic",
        "plant": "none (closed-form kinematics)",
        "variant": variant,
        "gamma": 1.0,
        "control_rate_hz": control_rate_hz,
        "physics_dt_s": mjcf.DEFAULT_TIMESTEP,
        "duration_s": duration_s,
        "summary": summary,
    }
    log = RunLog.allocate(n, model.nq, meta)
    cols = {
        "t": t,
        "delta": delta,
        "delta_dot": amplitude_rad * w * np.cos(arg - lag),
        "delta_d": delta_d,
        "delta_d_dot": amplitude_rad * w * np.cos(arg),
        "delta_d_ddot": -amplitude_rad * w**2 * np.sin(arg),
        "tau": 1.5 * np.sin(arg + 0.3),
        "rho_hat": 1 + 0.5 * (1 - np.exp(-t)),
        "gamma_bound": 2 + 0.3 * np.sin(w * t),
        "platform_pos": geometry.forward_kinematics(delta),
        "platform_pos_d": geometry.forward_kinematics(delta_d),
        "loop_closure_error": 1e-5 * (1 + np.sin(3 * w * t) ** 2),
        "platform_mass": geometry.mo * (1 + 0.2 * np.sin(0.5 * w * t)),
        "normal_force": 5 + np.cos(w * t),
        "disturbance": 0.1 * np.sin(2 * arg),
        "qpos": qpos,
        "delta_meas": delta,
        "delta_dot_meas": amplitude_rad * w * np.cos(arg - lag),
        "tau_applied": 1.5 * np.sin(arg + 0.3),
    }
    for name, values in cols.items():
        log.arrays[name][:] = values
    log.size = n
    return log
