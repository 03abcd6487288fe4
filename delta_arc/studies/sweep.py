"""Sweeps: one base scenario, a grid or list of overrides, one run per point, one results table.

A sweep spec (TOML, shipped in ``delta_arc/sweeps/`` or the user's) names a base scenario, the
overrides applied to every point (``[set]``), a cartesian ``[grid]`` and/or explicit
``[[points]]``, and which per-point artefacts to keep (``[outputs]``)::

    base = "paper"                      # shipped name or FILE.toml (relative to the spec)
    [set]
    "run.duration" = 2.0
    [grid]                              # last key varies fastest
    "uncertainty.dm" = [0.0, 0.4, 0.8]
    "uncertainty.dfe" = [0.0, 0.8]
    [[points]]                          # each point is crossed with the whole grid
    "controller.gamma" = 1.87
    [outputs]
    save_logs = false                   # points/<id>/log.npz
    figures = false                     # points/<id>/*.png

Precedence: base < ``set`` < grid < point. Every point is validated (its Scenario built, the
control rate checked against the physics step) before anything runs.

Each point is `run_point` of its scenario, a pure function (the runner is deterministic), so a
sweep gives the same table on every executor: ``serial``, ``process`` (a spawn-context process
pool, one worker per core) or ``dask`` (an existing cluster or a `LocalCluster`). Only the
wall-clock columns `WALL_CLOCK_COLUMNS` differ between executions. Workers only compute; the
calling process writes every file, so remote Dask workers need delta_arc installed but no shared
file system. Spawned workers re-import the caller's main module: a script that runs a sweep on
the process or dask executor needs an ``if __name__ == "__main__":`` guard.

Output directory::

    results.csv, results.parquet   one row per point, sorted by point_id
    spec.json                      the sweep as run, with its ``spec_hash`` (its identity)
    points/<point_id>/summary.json the run's summary (its presence marks the point done)
    points/<point_id>/point.json   index, overrides and the full scenario of the point
    points/<point_id>/failed.json  error and traceback of a point that raised

A point's id is its index in the expansion order and the full SHA-256 of its scenario
(``0007-3f2a9c1d...``, 64 hex digits: no two distinct scenarios share one): ``resume=True`` skips
every point whose directory holds a complete summary. Failed points, and points whose summary
lacks a metric, are not done: a resumed sweep reruns them.

A sweep directory keeps its identity: ``spec.json`` records the spec's hash, and a sweep into a
directory of another spec (``resume`` or not) is refused unless ``overwrite`` is given (which
starts it over). Nothing is written before the executor is up, and process-pool workers end
when the sweep's process dies (even by ``kill -9``).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import hashlib
import itertools
import json
import math
import os
import shutil
import time
import tomllib
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from delta_arc.errors import (
    ConfigError,
    DeltaArcError,
    DependencyError,
    NotConfirmed,
    OutputError,
    SweepMismatch,
    UnknownNameError,
)
from delta_arc.sim import scenario as sc

if TYPE_CHECKING:
    from delta_arc.sim.runlog import RunLog

EXECUTORS = ("serial", "process", "dask")
STATUSES = ("ok", "diverged", "failed", "interrupted")

#: Columns that depend on the machine and its load, not on the scenario: they are kept in the
#: table but differ between otherwise identical executions.
WALL_CLOCK_COLUMNS = ("wall_time_s", "realtime_factor", "timing")

#: Keys a stored point summary must hold for the point to count as done on resume.
REQUIRED_SUMMARY_KEYS = (
    "diverged",
    "final_time_s",
    "rms_joint_error_rad_after_1s",
    "max_joint_error_rad_after_1s",
    "max_rho_hat",
    "max_abs_torque_nm",
    "wall_time_s",
)

#: A sweep above either limit asks for confirmation (`SweepPlan.is_large`).
LARGE_SWEEP_POINTS = 1000
LARGE_SWEEP_SECONDS = 3600.0

#: A sweep above either limit is announced with its estimate (`SweepPlan.is_worth_announcing`).
ANNOUNCE_SWEEP_POINTS = 100
ANNOUNCE_SWEEP_SECONDS = 60.0

#: Rough cost of one control tick [s] by loop (README speed table, this 2-core machine), and of
#: one point beyond its ticks (scenario, model, summary, files).
_TICK_COST_S = {"compiled": 35e-6, "python": 170e-6, "ode": 100e-6}
_POINT_OVERHEAD_S = 0.3

_SPEC_KEYS = ("base", "set", "grid", "points", "outputs")
_OUTPUT_FLAGS = ("save_logs", "figures")
_TMP_PREFIX = ".tmp-"
#: What a sweep writes into its directory (``overwrite`` replaces these, and nothing else).
SWEEP_ENTRIES = frozenset({"spec.json", "points", "results.csv", "results.parquet"})
_OLD_PREFIX = ".old-"


# --- the spec ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepPoint:
    """One point of an expanded sweep.

    Attributes:
        index: Position in the expansion order.
        point_id: ``"<index>-<hash of the scenario>"``, the name of its directory.
        values: ``{swept key: value}`` as the scenario holds it (lists for vectors).
        overrides: Every override applied to the base (``set``, grid and point).
        scenario: The scenario it runs.
    """

    index: int
    point_id: str
    values: Mapping[str, Any]
    overrides: Mapping[str, Any]
    scenario: sc.Scenario


@dataclass(frozen=True)
class SweepSpec:
    """A base scenario and the overrides of every point; keys are checked on construction.

    Attributes:
        base: Shipped scenario name, path to a scenario ``.toml``, or a `Scenario`.
        set: ``{"section.key": value}`` applied to every point.
        grid: ``{"section.key": [values]}``; the points are the cartesian product, the last key
            varying fastest.
        points: Explicit points ``{"section.key": value}``; each is crossed with the grid
            (with no grid they are the sweep).
        save_logs: Keep each point's ``log.npz`` (``[outputs] save_logs``).
        figures: Draw each point's paper-style PNGs (``[outputs] figures``).
        name: Name of the sweep (the spec file's stem).

    Raises:
        UnknownNameError: For a key that is not a scenario key (lists the valid ones).
        ConfigError: For a grid axis that is not a non-empty list, a key both in the grid and
            in a point, or an output flag that is not a bool.
    """

    base: str | Path | sc.Scenario = "paper"
    set: Mapping[str, Any] = field(default_factory=dict)
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    points: Sequence[Mapping[str, Any]] = ()
    save_logs: bool = False
    figures: bool = False
    name: str = "sweep"

    def __post_init__(self) -> None:
        if not isinstance(self.base, str | Path | sc.Scenario):
            raise ConfigError("base", self.base, "a scenario name, a .toml path or a Scenario")
        for flag in _OUTPUT_FLAGS:
            if not isinstance(getattr(self, flag), bool):
                raise ConfigError(f"outputs.{flag}", getattr(self, flag), "true or false")
        fixed = _flat_keys(self.set, "set")
        grid = _flat_keys(self.grid, "grid")
        flat_points = (
            [_flat_keys(p, f"points[{k}]") for k, p in enumerate(self.points)]
            if (isinstance(self.points, Sequence) and not isinstance(self.points, str | Mapping))
            else []
        )
        valid = _valid_keys(self.base, [fixed, grid, *flat_points])
        _check_keys(fixed, "set", valid)
        _check_keys(grid, "grid", valid)
        axes = {}
        for key, values in grid.items():
            if isinstance(values, str) or not isinstance(values, Sequence) or not values:
                raise ConfigError(
                    f"grid.{key}", values, "a non-empty list of values", "e.g. [0.0, 0.4, 0.8]"
                )
            axes[key] = tuple(values)
        if isinstance(self.points, Mapping | str) or not isinstance(self.points, Sequence):
            raise ConfigError("points", self.points, "a list of {key: value} tables")
        points = []
        for k, point in enumerate(self.points):
            flat = _flat_keys(point, f"points[{k}]")
            _check_keys(flat, "point", valid)
            both = sorted(set(flat) & set(axes))
            if both:
                raise ConfigError(
                    f"points[{k}]", dict(flat), "keys that are not in the grid", f"{both} are both"
                )
            points.append(MappingProxyType(flat))
        object.__setattr__(self, "set", MappingProxyType(fixed))
        object.__setattr__(self, "grid", MappingProxyType(axes))
        object.__setattr__(self, "points", tuple(points))

    @property
    def swept_keys(self) -> tuple[str, ...]:
        """The keys that vary over the points: the grid's, then the points' (first seen)."""
        keys = list(self.grid)
        for point in self.points:
            keys += [k for k in point if k not in keys]
        return tuple(keys)

    def __len__(self) -> int:
        return max(len(self.points), 1) * math.prod(len(v) for v in self.grid.values())

    def base_scenario(self) -> sc.Scenario:
        """The base scenario, loaded.

        Raises:
            UnknownNameError: For a base that is neither shipped nor an existing file.
        """
        return self.base if isinstance(self.base, sc.Scenario) else sc.load(self.base)

    def expand(self) -> tuple[SweepPoint, ...]:
        """Every point with its scenario, in the deterministic expansion order.

        Raises:
            UnknownNameError: For an unknown base scenario.
            ConfigError: For a value a scenario refuses (names the key), a control rate that is
                not a whole number of physics steps, or two points with the same scenario.
        """
        base = self.base_scenario()
        keys = self.swept_keys
        combos = list(itertools.product(*self.grid.values()))
        out: list[SweepPoint] = []
        seen: dict[str, int] = {}
        width = max(4, len(str(len(self) - 1)))
        for index, (point, combo) in enumerate(
            itertools.product(self.points or (MappingProxyType({}),), combos)
        ):
            overrides = {**self.set, **dict(zip(self.grid, combo, strict=True)), **point}
            scenario = base.with_overrides(overrides)
            if scenario.run.plant != "ode":
                scenario.run.substeps()
            digest = scenario_hash(scenario)
            if digest in seen:
                raise ConfigError(
                    "points",
                    {k: overrides[k] for k in keys if k in overrides},
                    "points with distinct scenarios",
                    f"points {seen[digest]} and {index} are the same scenario",
                )
            seen[digest] = index
            flat = scenario.flat()
            out.append(
                SweepPoint(
                    index=index,
                    point_id=f"{index:0{width}d}-{digest}",
                    values=MappingProxyType({k: flat.get(k) for k in keys}),
                    overrides=MappingProxyType(overrides),
                    scenario=scenario,
                )
            )
        return tuple(out)

    def with_paths_resolved(self, root: str | Path | None = None) -> SweepSpec:
        """A copy with every relative path in set, grid and points made absolute.

        Against ``root`` (the spec file's directory; the working directory when None), as
        `delta_arc.sim.scenario.resolve_path` does for a scenario file.
        """
        fixed, grid, points = _resolved(self.set, self.grid, self.points, root)
        return dataclasses.replace(self, set=fixed, grid=grid, points=points)

    def extended(
        self,
        *,
        base: str | Path | sc.Scenario | None = None,
        set: Mapping[str, Any] | None = None,  # the spec's [set]
        grid: Mapping[str, Sequence[Any]] | None = None,
        save_logs: bool | None = None,
        figures: bool | None = None,
    ) -> SweepSpec:
        """A copy with another base, more ``set`` values, more (or replaced) grid axes.

        A key given to ``grid`` leaves ``set``; a key given to ``set`` leaves the grid. An output
        flag left at None keeps the spec's.
        """
        fixed = dict(self.set)
        axes = dict(self.grid)
        for key, value in _flat_keys(set or {}, "set").items():
            axes.pop(key, None)
            fixed[key] = value
        for key, values in _flat_keys(grid or {}, "grid").items():
            fixed.pop(key, None)
            axes[key] = values
        return dataclasses.replace(
            self,
            base=self.base if base is None else base,
            set=fixed,
            grid=axes,
            points=tuple(dict(p) for p in self.points),
            save_logs=self.save_logs if save_logs is None else save_logs,
            figures=self.figures if figures is None else figures,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the spec (JSON-ready); a `Scenario` base becomes its dict."""
        base = self.base.to_dict() if isinstance(self.base, sc.Scenario) else str(self.base)
        return {
            "name": self.name,
            "base": base,
            "set": dict(self.set),
            "grid": {k: list(v) for k, v in self.grid.items()},
            "points": [dict(p) for p in self.points],
            "outputs": {flag: getattr(self, flag) for flag in _OUTPUT_FLAGS},
        }


def scenario_hash(scenario: sc.Scenario) -> str:
    """The SHA-256 (64 hex digits) of every setting of a scenario (its name included)."""
    text = json.dumps(scenario.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def spec_hash(spec: SweepSpec) -> str:
    """The SHA-256 of what a sweep runs: the identity of its directory.

    Hashes the base scenario's settings and every ``set``, grid and point value as the scenario
    holds it (``0`` and ``0.0`` are the same), and the output flags; not the spec's name or the
    way it was written (file, ``--grid``, Python).

    Raises:
        UnknownNameError, ConfigError: For a bad base scenario or value.
    """
    base = spec.base_scenario()

    def number(x: Any) -> Any:
        return float(x) if isinstance(x, int) and not isinstance(x, bool) else x

    def norm(key: str, value: Any) -> Any:  # the scenario holds every number as it is given
        if isinstance(value, list | tuple):
            return [number(x) for x in value]
        return number(value)

    data = {
        "base": {k: v for k, v in base.to_dict().items() if k != "name"},
        "set": {k: norm(k, v) for k, v in spec.set.items()},
        "grid": {k: [norm(k, v) for v in values] for k, values in spec.grid.items()},
        "points": [{k: norm(k, v) for k, v in point.items()} for point in spec.points],
        "outputs": {flag: getattr(spec, flag) for flag in _OUTPUT_FLAGS},
    }
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _flat_keys(mapping: Any, where: str) -> dict[str, Any]:
    """``{"controller": {"gamma": 1}}`` (TOML's bare dotted keys) -> ``{"controller.gamma": 1}``."""
    if not isinstance(mapping, Mapping):
        raise ConfigError(where, mapping, 'a table of {"section.key": value}')
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            for name, inner in value.items():
                flat[f"{key}.{name}"] = inner
        else:
            flat[str(key)] = value
    return flat


def _valid_keys(base: Any, tables: list[Mapping[str, Any]]) -> list[str]:
    """Every key a point may set: the scenario keys with the controllers' of every kind in play.

    The controller keys are those of the base scenario's kind and of every ``controller.kind``
    the spec sets (each point's scenario is validated again when it is built). User code
    (``module:Class``, ``file.py:Class``) is not imported here: with it in play any
    ``controller.*`` key passes (`_ANY_CONTROLLER_KEY`), checked when the points are built.
    """
    kinds = set()
    base_kind = _base_kind(base)
    kinds.add(base_kind if isinstance(base_kind, str) else "arc")  # a bad base fails when loaded
    for table in tables:
        for key, value in table.items():
            values = value if key in tables[1] and isinstance(value, Sequence) else [value]
            if key == "controller.kind":
                kinds.update(x for x in values if isinstance(x, str))
    keys: list[str] = []
    for kind in sorted(kinds):
        if _is_user_code(kind):  # the other sections' keys, and any controller key
            found = [k for k in sc.valid_keys() if not k.startswith("controller.")]
            found.append(_ANY_CONTROLLER_KEY)
        else:
            found = sc.valid_keys(kind)
        keys += [k for k in found if k not in keys]
    return keys


#: In `_valid_keys`: every ``controller.*`` key passes (user code in play, not imported yet).
_ANY_CONTROLLER_KEY = "controller.*"


def _is_user_code(kind: Any) -> bool:
    """Whether a ``controller.kind`` names user code (``module:Class``, ``file.py:Class``)."""
    return isinstance(kind, str) and ":" in kind


def _check_keys(keys: Mapping[str, Any], where: str, valid: list[str]) -> None:
    for key in keys:
        if key in valid or (key.startswith("controller.") and _ANY_CONTROLLER_KEY in valid):
            continue
        section = key.partition(".")[0] + "."
        in_section = [k for k in valid if k.startswith(section) and k != _ANY_CONTROLLER_KEY]
        raise UnknownNameError(f"{where} key", key, in_section or valid)


def _base_table(base: Any) -> tuple[dict[str, Any], Path] | None:
    """A base scenario file's TOML table and directory, read, not built (None if unreadable)."""
    if not isinstance(base, str | Path) or not str(base):
        return None
    path = Path(base)
    if not (path.suffix == ".toml" or path.is_file()):  # a shipped name, as `sc.load` reads it
        if str(base) not in sc.shipped():
            return None
        path = Path(str(resources.files("delta_arc") / "scenarios" / f"{base}.toml"))
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), path.parent
    except (OSError, ValueError):
        return None


def _base_kind(base: Any) -> Any:
    """The base scenario's ``controller.kind`` (a file made absolute), without importing it."""
    if isinstance(base, sc.Scenario):
        return base.controller.kind
    found = _base_table(base)
    if found is None:
        return None
    table, root = found
    controller = table.get("controller", {})
    kind = controller.get("kind", "arc") if isinstance(controller, Mapping) else None
    return sc.resolve_path("controller.kind", kind, root)


def shipped_specs() -> list[str]:
    """Names of the sweep specs shipped with the package."""
    files = resources.files("delta_arc") / "sweeps"
    return sorted(p.name.removesuffix(".toml") for p in files.iterdir() if p.name.endswith(".toml"))


def load_spec(name_or_path: str | Path) -> SweepSpec:
    """A shipped sweep spec by name (``"figure6"``) or a TOML file by path.

    Raises:
        UnknownNameError: For a name that is neither shipped nor an existing file, or an unknown
            table or key in the file.
        ConfigError: For a file that is not valid TOML or holds an ill-formed sweep.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.is_file():
        if not path.is_file():
            raise ConfigError("sweep spec", str(path), "an existing .toml file")
        text, name, root = sc.read_toml_text(path, "sweep spec"), path.stem, path.resolve().parent
    else:
        if str(name_or_path) not in shipped_specs():
            raise UnknownNameError("sweep spec", str(name_or_path), shipped_specs())
        name, root = str(name_or_path), None
        text = (resources.files("delta_arc") / "sweeps" / f"{name}.toml").read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("sweep spec", str(name_or_path), f"valid TOML ({exc})") from None
    return spec_from_dict(data, name=name, root=root)


def spec_from_dict(
    data: Mapping[str, Any], name: str = "sweep", root: str | Path | None = None
) -> SweepSpec:
    """A spec from a parsed TOML file; a relative base path is taken relative to ``root``.

    Raises:
        UnknownNameError: For an unknown table or key.
        ConfigError: For an ill-formed value.
    """
    if not isinstance(data, Mapping):
        raise ConfigError("sweep spec", data, "a table of base, set, grid, points, outputs")
    if not any(data.get(key) for key in ("set", "grid", "points")) and "base" not in data:
        raise ConfigError(
            "sweep spec",
            name,
            "a [grid] axis or [[points]] (the spec is empty)",
            'e.g. [grid] "uncertainty.dm" = [0.0, 0.4, 0.8]; see delta_arc/sweeps/figure6.toml',
        )
    for key in data:
        if key not in _SPEC_KEYS:
            raise UnknownNameError("sweep spec table", key, _SPEC_KEYS)
    base = data.get("base", "paper")
    if not isinstance(base, str):
        raise ConfigError("base", base, "a scenario name or a path to a .toml file")
    if root is not None and (base.endswith(".toml") or "/" in base):
        base_path = Path(base)
        base = str(base_path if base_path.is_absolute() else Path(root) / base_path)
    outputs = data.get("outputs", {})
    if not isinstance(outputs, Mapping):
        raise ConfigError("outputs", outputs, "a table: [outputs] save_logs = true")
    for key in outputs:
        if key not in _OUTPUT_FLAGS:
            raise UnknownNameError("outputs key", key, _OUTPUT_FLAGS)
    points = data.get("points", [])
    if isinstance(points, Mapping) or not isinstance(points, list):
        raise ConfigError("points", points, 'an array of tables: [[points]] "section.key" = v')
    fixed, grid = data.get("set", {}), data.get("grid", {})
    if root is not None:  # a path in the spec file is relative to that file
        fixed, grid, points = _resolved(fixed, grid, points, root)
    return SweepSpec(base=base, set=fixed, grid=grid, points=points, **outputs, name=name)


def _resolved(fixed: Any, grid: Any, points: Any, root: str | Path | None) -> tuple[Any, Any, Any]:
    """set, grid and points with every relative path made absolute (`sc.resolve_path`).

    Values of the wrong form are passed on as they are, for `SweepSpec` to refuse.
    """
    if isinstance(fixed, Mapping):
        fixed = sc.resolve_paths(_flat_keys(fixed, "set"), root)
    if isinstance(grid, Mapping):
        grid = {
            key: [sc.resolve_path(key, v, root) for v in values]
            if isinstance(values, list | tuple)
            else values
            for key, values in _flat_keys(grid, "grid").items()
        }
    if isinstance(points, list | tuple):
        points = [
            sc.resolve_paths(_flat_keys(p, "points"), root) if isinstance(p, Mapping) else p
            for p in points
        ]
    return fixed, grid, points


def parse_grid_option(text: str) -> tuple[str, list[Any]]:
    """``"section.key=v1,v2,..."`` -> (key, values); each value in TOML syntax, else a string.

    Commas inside brackets or quotes do not split: ``initial.delta=[0.3,0.3,0.3],[0.4,0.4,0.4]``
    is two values.

    Raises:
        ConfigError: If there is no ``=`` or no value.
    """
    key, sep, raw = text.partition("=")
    if not sep or not key.strip() or not raw.strip():
        raise ConfigError("grid", text, "KEY=V1,V2,...", "e.g. uncertainty.dm=0,0.4,0.8")
    pieces, depth, quote, start = [], 0, "", 0
    for k, ch in enumerate(raw):
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "[":
            depth += 1
        elif ch == "]":
            depth -= 1
        elif ch == "," and depth == 0:
            pieces.append(raw[start:k])
            start = k + 1
    pieces.append(raw[start:])
    values = [sc.parse_override(f"x={piece}")[1] for piece in pieces if piece.strip()]
    if not values:
        raise ConfigError("grid", text, "KEY=V1,V2,...", "e.g. uncertainty.dm=0,0.4,0.8")
    return key.strip(), values


# --- one point -----------------------------------------------------------------------------------


def run_point(scenario: Mapping[str, Any], keep_log: bool = False) -> dict[str, Any]:
    """Runs one point; the worker function of every executor (top level, so it pickles).

    Args:
        scenario: The point's scenario as `Scenario.to_dict` gives it.
        keep_log: Also return the run's log.

    Returns:
        ``{"status", "error", "traceback", "summary", "log"}``: status is ``"ok"``,
        ``"diverged"``, ``"failed"`` (the run raised; error and traceback say why; no summary)
        or ``"interrupted"`` (Ctrl-C reached the run); the summary is JSON-plain (nan -> None).
    """
    from delta_arc.outputs.run_dir import jsonable
    from delta_arc.sim import runner
    from delta_arc.sim.runlog import RunLog

    try:
        result = runner.run(sc.from_dict(dict(scenario)), record_qpos=False)
    except Exception as exc:  # a failing point is data: the sweep goes on
        return _failure(exc)
    summary = json.loads(json.dumps(jsonable(result.summary)))
    if result.interrupted:
        status = "interrupted"
    else:
        status = "diverged" if summary["diverged"] else "ok"
    log = None
    if keep_log:
        size = result.log.size
        arrays = {k: a[:size].copy() for k, a in result.log.arrays.items()}
        log = RunLog(arrays, size, result.log.meta)
    return {"status": status, "error": None, "traceback": None, "summary": summary, "log": log}


def _failure(exc: BaseException) -> dict[str, Any]:
    return {
        "status": "failed",
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": "".join(traceback.format_exception(exc)),
        "summary": None,
        "log": None,
    }


# --- executors -----------------------------------------------------------------------------------


def _ignore_sigint() -> None:
    """Process-pool workers leave Ctrl-C to the parent, which stops the sweep cleanly."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _init_worker(parent_pid: int) -> None:
    """A process-pool worker: leaves Ctrl-C to the parent and dies with it (even by kill -9)."""
    _ignore_sigint()
    die_with_parent(parent_pid)


def die_with_parent(parent_pid: int) -> None:
    """Asks Linux to kill this process when its parent dies (``PR_SET_PDEATHSIG``).

    A no-op elsewhere. If the parent is already gone, exits at once.
    """
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:  # died before the prctl took effect
        os._exit(1)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignores Ctrl-C while child processes are started, so that they ignore it too."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _Serial:
    def __init__(self, todo: Sequence[SweepPoint], keep_log: bool) -> None:
        self._todo, self._keep_log = todo, keep_log

    def results(self) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        for point in self._todo:
            try:
                outcome = run_point(point.scenario.to_dict(), self._keep_log)
            except Exception as exc:  # as a process or Dask worker would report it
                outcome = _failure(exc)
            yield point, outcome

    def stop(self) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        return iter(())

    def close(self, abandon: bool = False) -> None:
        pass


class _Process:
    """A spawn-context pool: no worker inherits the parent's threads, MuJoCo or GL state."""

    def __init__(self, todo: Sequence[SweepPoint], keep_log: bool, workers: int) -> None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self._pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(os.getpid(),),
        )
        with _sigint_ignored():  # the workers start while submitting
            self._futures = {
                self._pool.submit(run_point, p.scenario.to_dict(), keep_log): p for p in todo
            }
        self._yielded: set[Any] = set()

    def _outcome(self, future) -> dict[str, Any]:
        try:
            return future.result()
        except Exception as exc:  # the worker process died (BrokenProcessPool) or unpickling
            return _failure(exc)

    def results(self) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        from concurrent.futures import as_completed

        for future in as_completed(self._futures):
            self._yielded.add(future)
            yield self._futures[future], self._outcome(future)

    def stop(self) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        """Cancels the queued points, then waits for the running ones (Ctrl-C again abandons)."""
        from concurrent.futures import as_completed

        running = [f for f in self._futures if f not in self._yielded and not f.cancel()]
        for future in as_completed(running):
            if not future.cancelled():
                yield self._futures[future], self._outcome(future)

    def close(self, abandon: bool = False) -> None:
        if abandon:  # the only way to stop a running task; the pool's processes are private
            for process in list(getattr(self._pool, "_processes", {}).values()):
                process.terminate()
        self._pool.shutdown(wait=not abandon, cancel_futures=True)


def dask_client(address: str | None, workers: int) -> tuple[Any, Any]:
    """The Dask ``(cluster, client)`` the sweeps and studies run on.

    A local cluster of one-thread worker processes for ``None`` or ``"local"`` (TLS on
    127.0.0.1, no HTTP server), else a client of the running scheduler at ``address`` (cluster
    ``None``).

    Raises:
        DependencyError: Without Dask distributed installed.
        ConfigError: For a scheduler that cannot be reached.
    """
    try:
        import distributed
    except ImportError:
        raise DependencyError(
            "the dask executor needs Dask distributed: pip install 'delta_arc[dask]' "
            "(or pip install 'dask[distributed]')"
        ) from None
    import logging

    if address in (None, "local"):
        from delta_arc.studies._dask_local import NoHttpScheduler, NoHttpWorker

        security = _local_tls()
        # A LocalCluster's parts, with a scheduler and workers that start no HTTP server (Dask
        # starts one in each, dashboard or not): the cluster listens only on its comm ports, on
        # 127.0.0.1 with mutual TLS, so a client without this run's certificate cannot connect.
        comms = {"host": "127.0.0.1", "protocol": "tls://", "security": security}
        worker = {
            "cls": distributed.Nanny,
            "options": {**comms, "nthreads": 1, "worker_class": NoHttpWorker,
                        "dashboard": False, "silence_logs": logging.ERROR,
                        "memory_limit": 1 / workers},  # each its share, as in a LocalCluster
        }  # fmt: skip
        with _sigint_ignored():  # Ctrl-C is the parent's
            cluster = distributed.SpecCluster(
                scheduler={"cls": NoHttpScheduler, "options": {**comms, "dashboard": False}},
                workers=dict.fromkeys(range(workers), worker),
                worker=worker,
                security=security,
                silence_logs=logging.ERROR,
            )
        return cluster, distributed.Client(cluster, security=security)
    try:
        return None, distributed.Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(
            "dask",
            address,
            "'local' or the address of a running Dask scheduler (tcp://HOST:PORT)",
            f"cannot connect: {exc}",
        ) from None


def _local_tls():
    """A `distributed.Security` with a fresh self-signed key and certificate, in memory.

    Made with the ``openssl`` command (Dask's own ``Security.temporary`` needs the
    ``cryptography`` package); the files live a moment in a private temporary directory.

    Raises:
        DependencyError: Without ``openssl`` on the PATH.
    """
    import shutil
    import subprocess
    import tempfile

    from distributed.security import Security

    openssl = shutil.which("openssl")
    if openssl is None:
        raise DependencyError(
            "the local Dask cluster secures its connections with TLS and needs the openssl "
            'command (apt-get install openssl); or use `executor="process"`'
        )
    with tempfile.TemporaryDirectory(prefix="delta_arc-tls-") as tmp:  # mode 0700
        key, cert = Path(tmp) / "key.pem", Path(tmp) / "cert.pem"
        subprocess.run(
            [openssl, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "7",
             "-keyout", str(key), "-out", str(cert), "-subj", "/CN=dask-internal",
             "-addext", "subjectAltName=DNS:dask-internal"],
            check=True, capture_output=True, timeout=60,
        )  # fmt: skip
        key_pem, cert_pem = key.read_text(), cert.read_text()
    return Security(
        require_encryption=True,
        tls_ca_file=cert_pem,
        tls_client_key=key_pem,
        tls_client_cert=cert_pem,
        tls_scheduler_key=key_pem,
        tls_scheduler_cert=cert_pem,
        tls_worker_key=key_pem,
        tls_worker_cert=cert_pem,
    )


class _Dask:
    """One task per point on an existing cluster or a `LocalCluster` of one-thread workers."""

    def __init__(
        self, todo: Sequence[SweepPoint], keep_log: bool, address: str | None, workers: int
    ) -> None:
        import uuid

        self._cluster, self._client = dask_client(address, workers)
        token = uuid.uuid4().hex[:8]
        self._futures = {
            self._client.submit(
                run_point,
                p.scenario.to_dict(),
                keep_log,
                key=f"delta-arc-point-{p.point_id}-{token}",
                pure=False,
            ): p
            for p in todo
        }

    def _outcome(self, future) -> dict[str, Any]:
        try:
            return future.result()
        except Exception as exc:  # KilledWorker, a worker without delta_arc, ...
            return _failure(exc)

    def results(self) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        import distributed

        for future in distributed.as_completed(list(self._futures)):
            yield self._futures[future], self._outcome(future)

    def stop(self) -> Iterator[tuple[SweepPoint, dict[str, Any]]]:
        self._client.cancel([f for f in self._futures if not f.done()])
        return iter(())

    def close(self, abandon: bool = False) -> None:
        with contextlib.suppress(Exception):  # a cluster that is already gone
            self._client.close()
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()


# --- the sweep -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepResult:
    """The table of a sweep and what was written.

    Attributes:
        spec: The sweep.
        out_dir: Where it was written.
        table: One row dict per finished point, sorted by point_id: ``point_id``, the swept
            keys, ``status`` (``"ok"``, ``"diverged"``, ``"failed"``), ``error`` and every
            summary metric (None where missing).
        columns: The table's columns in order.
        point_ids: Ids of every point of the spec, in expansion order.
        ran: Ids of the points run by this call.
        skipped: Ids of the points found done (``resume``).
        not_run: Ids of the points an interruption left out.
        interrupted: Whether Ctrl-C stopped the sweep.
        paths: ``{"csv", "parquet", "spec", "points"}`` -> path (no parquet without pyarrow).
        elapsed_s: Wall time of the call [s].
    """

    spec: SweepSpec
    out_dir: Path
    table: tuple[dict[str, Any], ...]
    columns: tuple[str, ...]
    point_ids: tuple[str, ...] = ()
    ran: tuple[str, ...] = ()
    skipped: tuple[str, ...] = ()
    not_run: tuple[str, ...] = ()
    interrupted: bool = False
    paths: Mapping[str, Path] = field(default_factory=dict)
    elapsed_s: float = 0.0

    def counts(self) -> dict[str, int]:
        """Points per status."""
        return {s: sum(row["status"] == s for row in self.table) for s in STATUSES}

    def rows_in_spec_order(self) -> list[dict[str, Any] | None]:
        """One entry per point of the spec in expansion order: its row, or None if not run."""
        rows = {row["point_id"]: row for row in self.table}
        return [rows.get(point_id) for point_id in self.point_ids]

    def log(self, point: str | Mapping[str, Any]) -> RunLog:
        """The saved log of a point (by id or row); needs ``save_logs``.

        Raises:
            DeltaArcError: If the point has no ``log.npz`` (a failed point, or no save_logs).
        """
        from delta_arc.sim.runlog import RunLog

        point_id = point if isinstance(point, str) else point["point_id"]
        path = self.out_dir / "points" / point_id / "log.npz"
        if not path.is_file():
            raise DeltaArcError(
                f"{path}: no log for point {point_id} (failed, or the sweep ran without "
                "save_logs=True)"
            )
        return RunLog.load(path)

    def column(self, name: str) -> np.ndarray:
        """A column: float array (None -> nan) when its values are numbers, else object array.

        Raises:
            UnknownNameError: For a column the table does not have.
        """
        if name not in self.columns:
            raise UnknownNameError("results column", name, self.columns)
        values = [row.get(name) for row in self.table]
        if all(v is None or _is_number(v) for v in values):
            return np.array([math.nan if v is None else v for v in values], dtype=float)
        out = np.empty(len(values), dtype=object)
        out[:] = values
        return out

    def grid(
        self, metric: str, x: str, y: str, where: Mapping[str, Any] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A metric over two swept keys, for a heat map (``pcolormesh(xs, ys, Z)``).

        Args:
            metric: A column, e.g. ``"max_rho_hat"``.
            x: The swept key along the columns of Z, e.g. ``"uncertainty.dm"``.
            y: The swept key along the rows of Z, e.g. ``"uncertainty.dfe"``.
            where: Keep only rows whose columns equal these values, e.g. ``{"status": "ok"}``
                (diverged points keep the metrics of the run up to the divergence) or a fixed
                value of a third swept key.

        Returns:
            ``(xs, ys, Z)``: the sorted distinct values of x and y, and Z of shape
            (len(ys), len(xs)) with nan where no row (or a failed point) gives the metric.

        Raises:
            UnknownNameError: For a column the table does not have.
            ConfigError: If several rows share a cell (a third key varies: pass ``where``).
        """
        for name in (metric, x, y, *(where or {})):
            if name not in self.columns:
                raise UnknownNameError("results column", name, self.columns)
        rows = [r for r in self.table if all(r.get(k) == v for k, v in (where or {}).items())]
        xs, ys = _axis([r[x] for r in rows]), _axis([r[y] for r in rows])
        z = np.full((len(ys), len(xs)), np.nan)
        filled: dict[tuple[int, int], str] = {}
        for row in rows:
            cell = (ys.index(_hashable(row[y])), xs.index(_hashable(row[x])))
            if cell in filled:
                others = [k for k in self.spec.swept_keys if k not in (x, y)]
                raise ConfigError(
                    "where",
                    dict(where or {}),
                    f"a filter leaving one row per ({x}, {y})",
                    f"points {filled[cell]} and {row['point_id']} share a cell; "
                    f"fix the other swept keys {others}, e.g. where={{{others[0]!r}: ...}}"
                    if others
                    else f"points {filled[cell]} and {row['point_id']} share a cell",
                )
            filled[cell] = row["point_id"]
            value = row.get(metric)
            if value is not None and not isinstance(value, int | float):
                raise ConfigError("metric", metric, "a numeric column", f"it holds {value!r}")
            z[cell] = math.nan if value is None else float(value)
        return np.array(xs), np.array(ys), z


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _hashable(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _axis(values: list[Any]) -> list[Any]:
    distinct = list(dict.fromkeys(_hashable(v) for v in values))
    if all(_is_number(v) for v in distinct):
        return sorted(distinct)
    return distinct


def run_sweep(
    spec: SweepSpec | str | Path,
    out_dir: str | Path,
    *,
    executor: str = "process",
    dask: str | None = None,
    resume: bool = False,
    progress: bool = False,
    max_workers: int | None = None,
    overwrite: bool = False,
    confirm: Callable[[SweepPlan], bool] | None = None,
) -> SweepResult:
    """Runs every point of a sweep and writes the results table; never raises for a point.

    A point that raises is recorded as ``"failed"`` with its error, a diverging one as
    ``"diverged"``; the sweep goes on. Ctrl-C stops it: queued points are dropped, running
    process-pool points are waited for (Ctrl-C again abandons them), and the table of what
    finished is written (``interrupted`` is set).

    Args:
        spec: The sweep, or a shipped spec name / spec file for `load_spec`.
        out_dir: Output directory (created).
        executor: ``"serial"``, ``"process"`` or ``"dask"``.
        dask: Dask scheduler address (``tcp://HOST:PORT``) or ``"local"`` (the default) for a
            `LocalCluster`; only with the dask executor.
        resume: Skip the points whose ``points/<id>/summary.json`` (and the logs or figures the
            spec asks for) exist.
        progress: Show a progress bar on stderr (points done, failed, diverged, time left).
        max_workers: Processes or local Dask workers (default: one per core, at most one per
            point to run).
        overwrite: Start over in a directory that holds another sweep (or other files): its
            points and tables are removed once the executor is up.
        confirm: Called with the `SweepPlan` (points, estimated time) once every point is
            validated, before anything runs or is written; returning False refuses the sweep
            (`NotConfirmed`). (The CLI asks before a large sweep with `plan_sweep`, which
            expands nothing, and announces the plan here.)

    Raises:
        UnknownNameError: For an unknown executor, spec or key.
        ConfigError: For a bad value in any point (before anything runs), or ``dask`` with
            another executor.
        DependencyError: For the dask executor without Dask installed.
        SweepMismatch: If ``out_dir`` holds another sweep and ``overwrite`` is not given.
        OutputError: If ``out_dir`` is a file, not writable, or a non-sweep directory.
        NotConfirmed: If ``confirm`` returned False.
    """
    t0 = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    if executor not in EXECUTORS:
        raise UnknownNameError("executor", executor, EXECUTORS)
    if dask is not None and executor != "dask":
        raise ConfigError("dask", dask, "no address unless executor='dask'")
    if max_workers is not None and (isinstance(max_workers, bool) or max_workers < 1):
        raise ConfigError("max_workers", max_workers, "an integer >= 1")
    out = Path(out_dir)
    with _DirectoryLock(out) as lock:  # held until the table is written
        if out.is_dir():
            lock.acquire()  # before the directory is read: what resume skips stays true
        # The checks that need no scenario come first: a bad `out_dir` imports no user code.
        start_over = _check_sweep_dir(out, spec, resume=resume, overwrite=overwrite)
        resume = resume and not start_over
        points = spec.expand()
        identity = spec_hash(spec)
        plan = plan_sweep(spec, max_workers)
        if confirm is not None and not confirm(plan):
            raise NotConfirmed(plan.describe(), "nothing was run")
        points_dir = out / "points"

        rows: dict[str, dict[str, Any]] = {}
        skipped = []
        for point in points:
            if resume and _is_done(points_dir / point.point_id, spec):
                summary = _read_summary(points_dir / point.point_id)
                if summary is not None:
                    rows[point.point_id] = _row(point, _status_of(summary), None, summary)
                    skipped.append(point.point_id)
        todo = [p for p in points if p.point_id not in rows]
        ran: list[str] = []
        interrupted = False
        bar = _progress_bar(len(todo), len(skipped), progress)

        def record(point: SweepPoint, outcome: dict[str, Any]) -> None:
            if outcome["status"] == "interrupted":
                return
            _write_point(points_dir, point, outcome, spec)
            status, error = outcome["status"], outcome["error"]
            rows[point.point_id] = _row(point, status, error, outcome["summary"])
            ran.append(point.point_id)
            if bar is not None:
                failed = sum(rows[i]["status"] == "failed" for i in ran)
                diverged = sum(rows[i]["status"] == "diverged" for i in ran)
                bar.set_postfix_str(f"failed={failed} diverged={diverged}", refresh=False)
                bar.update(1)

        runner_: Any = None
        abandon = False
        try:
            if todo:
                keep_log = spec.save_logs or spec.figures
                runner_ = _make_executor(executor, todo, keep_log, dask, max_workers)
            if not lock.held:  # a fresh directory: created, then locked, once the executor is up
                _make_dir(out)
                lock.acquire()
            _prepare_sweep_dir(out, spec, identity, start_over)
            if todo:
                try:
                    for point, outcome in runner_.results():
                        if outcome["status"] == "interrupted":  # Ctrl-C reached a serial run
                            raise KeyboardInterrupt
                        record(point, outcome)
                except KeyboardInterrupt:
                    interrupted = True
                    try:
                        for point, outcome in runner_.stop():
                            record(point, outcome)
                    except KeyboardInterrupt:
                        abandon = True
        finally:
            if runner_ is not None:
                runner_.close(abandon=abandon)
            if bar is not None:
                bar.close()

        finished = [rows[p.point_id] for p in points if p.point_id in rows]
        columns = _columns(spec.swept_keys, finished)
        table = tuple({c: row.get(c) for c in columns} for row in finished)
        paths = {"points": points_dir, "spec": out / "spec.json"}
        paths.update(write_table(table, columns, out))
        return SweepResult(
            spec=spec,
            out_dir=out,
            table=table,
            columns=columns,
            point_ids=tuple(p.point_id for p in points),
            ran=tuple(sorted(ran)),
            skipped=tuple(skipped),
            not_run=tuple(p.point_id for p in points if p.point_id not in rows),
            interrupted=interrupted,
            paths=MappingProxyType(paths),
            elapsed_s=time.perf_counter() - t0,
        )


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep is about to do, for the estimate and the confirmation before it runs.

    Attributes:
        name: The sweep's name.
        points: Points in the spec.
        seconds: Estimated wall time [s] of running all of them (rough: README speeds).
        workers: Workers the estimate assumes.
    """

    name: str
    points: int
    seconds: float
    workers: int

    @property
    def is_large(self) -> bool:
        """Above `LARGE_SWEEP_POINTS` points or `LARGE_SWEEP_SECONDS` of estimated time."""
        return self.points > LARGE_SWEEP_POINTS or self.seconds > LARGE_SWEEP_SECONDS

    @property
    def is_worth_announcing(self) -> bool:
        """Above `ANNOUNCE_SWEEP_POINTS` points or `ANNOUNCE_SWEEP_SECONDS` of estimated time."""
        return self.points > ANNOUNCE_SWEEP_POINTS or self.seconds > ANNOUNCE_SWEEP_SECONDS

    def describe(self) -> str:
        """``"figure6: 25 points, about 1.2 min on 2 workers"``."""
        return (
            f"{self.name}: {self.points} points, about {_duration(self.seconds)} "
            f"on {self.workers} worker{'s' if self.workers != 1 else ''}"
        )


def user_code(spec: SweepSpec) -> list[str]:
    """The ``module:Class`` and ``file.py:Class`` controllers a sweep names (its user code).

    Read from the spec's values and the base scenario's ``[controller] kind`` (nothing is
    imported), so that a sweep can say what it imports before it asks to run.
    """
    kinds: list[Any] = [spec.set.get("controller.kind"), _base_kind(spec.base)]
    kinds += list(spec.grid.get("controller.kind", []))
    kinds += [p.get("controller.kind") for p in spec.points]
    return sorted({k for k in kinds if _is_user_code(k)})


def plan_sweep(spec: SweepSpec, max_workers: int | None = None) -> SweepPlan:
    """Points and estimated time of a sweep, from its first point (cheap: nothing expanded).

    Imports no user code: the estimate takes the first point's run settings, its controller
    left out (a base scenario naming user code is read with the default controller).

    Raises:
        UnknownNameError, ConfigError: For a bad base scenario or first point.
    """
    n = len(spec)
    first = next(iter(spec.points), {})
    combo = {key: values[0] for key, values in spec.grid.items()}
    overrides = {**spec.set, **combo, **first}
    found = _base_table(spec.base)
    if found is not None and _is_user_code(_base_kind(spec.base)):
        table, root = found
        base = sc.from_dict({k: v for k, v in table.items() if k != "controller"}, base=root)
    else:
        base = spec.base_scenario()
    scenario = base.with_overrides(
        {k: v for k, v in overrides.items() if not k.startswith("controller.")}
    )
    rs = scenario.run
    if rs.plant == "ode":
        cost = _TICK_COST_S["ode"]
    elif rs.loop == "python":
        cost = _TICK_COST_S["python"]
    else:
        cost = _TICK_COST_S["compiled"]
    workers = max(1, min(max_workers or default_workers(), n))
    per_point = rs.ticks() * cost + _POINT_OVERHEAD_S
    return SweepPlan(spec.name, n, n * per_point / workers, workers)


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def check_out_dir(out: str | Path, *, resume: bool = False, overwrite: bool = False) -> bool:
    """The checks of a sweep's ``out_dir`` that need no spec; whether it holds a sweep.

    Cheap, and before any scenario is built (so before a spec's user code is imported): the
    command line runs them before it asks to run a large sweep; `run_sweep` again, under its
    lock, before it compares the directory's sweep with its own.

    Raises:
        OutputError: For a file, an unwritable place, ``resume`` without a directory, a
            non-empty directory that holds no sweep, or ``overwrite`` of a sweep beside files
            no sweep wrote.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(out, "is a file, not a directory", "choose a directory for `out_dir`")
    probe = out.absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not _writable(probe):
        raise OutputError(
            out, f"cannot write there ({probe} is not writable)", "choose another `out_dir`"
        )
    if not out.is_dir():
        if resume:
            raise OutputError(out, "no sweep to resume there", "run it without `resume=True` first")
        return False
    if not (out / "spec.json").is_file():
        if not any(out.iterdir()):
            return False
        raise OutputError(
            out,
            "exists, is not empty and holds no sweep (no spec.json)",
            "choose another `out_dir` (`overwrite=True` replaces only another sweep)",
        )
    foreign = sorted(
        p.name for p in out.iterdir() if p.name not in SWEEP_ENTRIES and not p.name.startswith(".")
    )
    if overwrite and foreign:
        raise OutputError(
            out,
            f"holds files no sweep wrote ({', '.join(foreign[:3])}): `overwrite=True` replaces "
            "only a sweep",
            "move them away, or choose another `out_dir`",
        )
    return True


def _check_sweep_dir(out: Path, spec: SweepSpec, *, resume: bool, overwrite: bool) -> bool:
    """Checks ``out`` before anything runs; returns whether it must be started over.

    Raises:
        OutputError: See `check_out_dir`; or a spec.json that cannot be read.
        SweepMismatch: For a directory of another sweep (without ``overwrite``).
    """
    if not check_out_dir(out, resume=resume, overwrite=overwrite):
        return False
    try:
        recorded = json.loads((out / "spec.json").read_text())
        found_name = recorded.get("name", "?")
        found_hash = str(recorded.get("spec_hash", "unrecorded"))
    except (OSError, ValueError, AttributeError, TypeError):
        if overwrite:
            return True
        raise OutputError(
            out,
            "its spec.json cannot be read",
            "choose another `out_dir`, or pass `overwrite=True`",
        ) from None
    identity = spec_hash(spec)
    if found_hash == identity:
        return False
    if overwrite:
        return True
    raise SweepMismatch(
        out, f"{found_name!r} (spec {found_hash[:12]})", f"{spec.name!r} (spec {identity[:12]})"
    )


def _writable(directory: Path) -> bool:
    """Whether a file can be created in ``directory`` (tried: access() says yes to root)."""
    import tempfile

    try:
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=directory)
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


class _DirectoryLock:
    """An exclusive lock on a sweep directory (flock on its own descriptor: writes nothing).

    Held from before the directory is read until the table is written, so two sweeps into
    one directory cannot mix: the second is refused at once. The kernel drops it when the
    process dies, ``kill -9`` included. (Where ``fcntl`` is missing, nothing is locked.)
    """

    def __init__(self, out: Path) -> None:
        self.out = out
        self._fd: int | None = None
        self.held = False

    def acquire(self) -> None:
        """Takes the lock.

        Raises:
            OutputError: If another sweep holds it, or the directory cannot be opened.
        """
        try:
            import fcntl
        except ImportError:
            self.held = True
            return
        try:
            fd = os.open(self.out, os.O_RDONLY | os.O_DIRECTORY)
        except OSError as exc:
            raise OutputError(self.out, f"cannot open it ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise OutputError(
                self.out,
                "another sweep is running there",
                "wait for it to finish, or choose another `out_dir`",
            ) from None
        self._fd, self.held = fd, True

    def __enter__(self) -> _DirectoryLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing the descriptor drops the lock
        self._fd, self.held = None, False


def _make_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(out, f"cannot write the sweep ({exc.strerror or exc})") from None


def _prepare_sweep_dir(out: Path, spec: SweepSpec, identity: str, start_over: bool) -> None:
    """Creates (or starts over) the sweep directory and records the spec with its hash."""
    try:
        if start_over:  # what a sweep wrote, nothing else
            for path in out.iterdir():
                if path.name not in SWEEP_ENTRIES and not path.name.startswith(_TMP_PREFIX):
                    continue
                if path.is_dir() and not path.is_symlink():
                    shutil.rmtree(path)
                else:
                    path.unlink()
        points_dir = out / "points"
        points_dir.mkdir(parents=True, exist_ok=True)
        _remove_leftovers(points_dir)
        from delta_arc.outputs.provenance import provenance

        record = {**spec.to_dict(), "spec_hash": identity, "provenance": provenance()}
        _write_text(out / "spec.json", json.dumps(record, indent=2, default=str) + "\n")
    except OSError as exc:
        raise OutputError(out, f"cannot write the sweep ({exc.strerror or exc})") from None


def _make_executor(name, todo, keep_log, dask, max_workers):
    if name == "serial":
        return _Serial(todo, keep_log)
    workers = min(max_workers or default_workers(), len(todo))
    if name == "process":
        return _Process(todo, keep_log, workers)
    return _Dask(todo, keep_log, dask, workers)


def _progress_bar(total: int, done_before: int, enabled: bool):
    if not enabled:
        return None
    import sys

    from tqdm import tqdm

    desc = f"sweep ({done_before} done before)" if done_before else "sweep"
    return tqdm(total=total, desc=desc, unit="point", file=sys.stderr, mininterval=0.5)


# --- files ---------------------------------------------------------------------------------------


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f"{_TMP_PREFIX}{os.getpid()}-{path.name}")
    tmp.write_text(text)
    tmp.replace(path)


def _remove_leftovers(points_dir: Path) -> None:
    """Removes the half-written point directories of a sweep that was killed."""
    for path in points_dir.iterdir():
        if path.is_dir() and path.name.startswith((_TMP_PREFIX, _OLD_PREFIX)):
            shutil.rmtree(path, ignore_errors=True)


def _is_done(directory: Path, spec: SweepSpec) -> bool:
    if not (directory / "summary.json").is_file():
        return False
    if spec.save_logs and not (directory / "log.npz").is_file():
        return False
    return not spec.figures or (directory / "errors.png").is_file()


def _read_summary(directory: Path) -> dict[str, Any] | None:
    try:
        summary = json.loads((directory / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or any(key not in summary for key in REQUIRED_SUMMARY_KEYS):
        return None  # incomplete: the point runs again
    return summary


def _status_of(summary: Mapping[str, Any]) -> str:
    return "diverged" if summary.get("diverged") else "ok"


def _write_point(
    points_dir: Path, point: SweepPoint, outcome: Mapping[str, Any], spec: SweepSpec
) -> None:
    """Writes a point's directory whole: built beside it, then renamed into place."""
    tmp = points_dir / f"{_TMP_PREFIX}{point.point_id}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    info = {
        "point_id": point.point_id,
        "index": point.index,
        "values": dict(point.values),
        "overrides": dict(point.overrides),
        "scenario": point.scenario.to_dict(),
    }
    (tmp / "point.json").write_text(json.dumps(info, indent=2, default=str) + "\n")
    if outcome["status"] == "failed":
        failure = {"error": outcome["error"], "traceback": outcome["traceback"]}
        (tmp / "failed.json").write_text(json.dumps(failure, indent=2) + "\n")
    else:
        log = outcome.get("log")
        if log is not None and spec.save_logs:
            log.save(tmp / "log.npz")
        if log is not None and spec.figures and log.size:
            from delta_arc.outputs.plots import write_run_figures

            write_run_figures(log, tmp)
        (tmp / "summary.json").write_text(json.dumps(outcome["summary"], indent=2) + "\n")
    final = points_dir / point.point_id
    if final.exists():
        old = points_dir / f"{_OLD_PREFIX}{point.point_id}"
        final.rename(old)
        tmp.rename(final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        tmp.rename(final)


def _row(
    point: SweepPoint, status: str, error: str | None, summary: Mapping[str, Any] | None
) -> dict[str, Any]:
    row: dict[str, Any] = {"point_id": point.point_id, **point.values}
    row["status"] = status
    row["error"] = error
    for key, value in (summary or {}).items():
        if key in row:
            key = f"summary.{key}"
        row[key] = json.dumps(value, sort_keys=True) if isinstance(value, dict | list) else value
    return row


def _columns(swept: Sequence[str], table: Sequence[Mapping[str, Any]]) -> tuple[str, ...]:
    columns = ["point_id", *swept, "status", "error"]
    for row in table:
        columns += [k for k in row if k not in columns]
    return tuple(columns)


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    return str(value)


def write_table(
    table: Sequence[Mapping[str, Any]],
    columns: Sequence[str],
    out_dir: str | Path,
    stem: str = "results",
) -> dict[str, Path]:
    """Writes ``<stem>.csv`` and, with pyarrow installed, ``<stem>.parquet``.

    In the CSV a missing value is empty and a list is JSON; the Parquet columns are typed
    (a column of mixed types is stored as JSON text).

    Returns:
        ``{"csv": path, "parquet": path}`` of what was written.
    """
    out = Path(out_dir)
    csv_path = out / f"{stem}.csv"
    tmp = csv_path.with_name(f"{_TMP_PREFIX}{os.getpid()}-{csv_path.name}")
    with tmp.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in table:
            writer.writerow([_csv_cell(row.get(c)) for c in columns])
    tmp.replace(csv_path)
    written = {"csv": csv_path}
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    arrays = [_arrow_column(pa, [row.get(c) for row in table]) for c in columns]
    parquet_path = out / f"{stem}.parquet"
    tmp = parquet_path.with_name(f"{_TMP_PREFIX}{os.getpid()}-{parquet_path.name}")
    pq.write_table(pa.Table.from_arrays(arrays, names=list(columns)), tmp)
    tmp.replace(parquet_path)
    written["parquet"] = parquet_path
    return written


def _arrow_column(pa, values: list[Any]):
    kinds = {type(v) for v in values if v is not None}
    if kinds == {int, float}:
        values = [None if v is None else float(v) for v in values]
    elif len(kinds) < 2:
        try:
            return pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            pass
    text = [v if v is None or isinstance(v, str) else json.dumps(v) for v in values]
    return pa.array(text, type=pa.string())


def format_result(result: SweepResult) -> str:
    """A few lines for the terminal: points per status, failures and the files written."""
    counts = result.counts()
    total = len(result.spec)
    lines = [
        f"{result.spec.name}: {len(result.table)}/{total} points: "
        + ", ".join(f"{counts[s]} {s}" for s in STATUSES)
        + f" ({len(result.ran)} run, {len(result.skipped)} already done) "
        f"in {result.elapsed_s:.1f} s"
    ]
    if result.not_run:
        lines.append(
            f"  interrupted: {len(result.not_run)} points not run (rerun with `resume=True`)"
        )
    failed = [row for row in result.table if row["status"] == "failed"]
    for row in failed[:5]:
        lines.append(f"  failed {row['point_id']}: {row['error']}")
    if len(failed) > 5:
        lines.append(f"  ... {len(failed) - 5} more failed points")
    for name in ("csv", "parquet", "points"):
        if name in result.paths:
            lines.append(f"  {name:>8}: {result.paths[name]}")
    if "parquet" not in result.paths:
        lines.append("   parquet: not written (pip install pyarrow)")
    return "\n".join(lines)
