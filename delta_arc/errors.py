"""Project exceptions: one root, specific subclasses that carry the offending data."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np


class DeltaArcError(Exception):
    """Root of every error raised on purpose by delta_arc.

    The CLI catches this class, prints its one-line message and exits non-zero.
    """


class ConfigError(DeltaArcError, ValueError):
    """A configuration value is outside what is allowed.

    Attributes:
        field: Dotted name of the offending field (e.g. ``"geometry.lp"``).
        value: The value that was given.
        expected: What is allowed, in words (e.g. ``"> 0"``).
    """

    def __init__(self, field: str, value: Any, expected: str, hint: str = "") -> None:
        self.field = field
        self.value = value
        self.expected = expected
        self.hint = hint
        message = f"{field}={value!r} is invalid: expected {expected}"
        if hint:
            message += f"; {hint}"
        super().__init__(message)


class UnknownNameError(DeltaArcError, KeyError):
    """A name (keyframe, joint, scenario key, ...) that does not exist; lists the valid ones.

    Attributes:
        kind: What kind of name it is (``"keyframe"``, ``"scenario key"``, ...).
        name: The unknown name.
        valid: The names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = tuple(valid)
        listed = ", ".join(self.valid) if self.valid else "(none)"
        super().__init__(f"unknown {kind} {name!r}; valid: {listed}")

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0])


class ShapeError(DeltaArcError, ValueError):
    """An array argument has the wrong shape.

    Attributes:
        name: Argument name.
        shape: The shape that was given.
        expected: The expected shape, e.g. ``(3,)``.
    """

    def __init__(self, name: str, shape: Sequence[int], expected: Sequence[int] | str) -> None:
        self.name = name
        self.shape = tuple(shape)
        self.expected = expected
        super().__init__(f"{name} has shape {self.shape}, expected {expected}")


class UnreachablePoint(DeltaArcError, ValueError):
    """A Cartesian point that the platform cannot reach.

    Attributes:
        point: (3,) platform position in the base frame [m].
        workspace: Description of the workspace the point fell outside of.
    """

    def __init__(self, point: Any, workspace: str) -> None:
        self.point = np.asarray(point, dtype=float).copy()
        self.workspace = workspace
        p = ", ".join(f"{x:.4f}" for x in np.ravel(self.point))
        super().__init__(f"point ({p}) m is outside the workspace: {workspace}")


class UnreachablePath(UnreachablePoint):
    """A desired path that leaves the workspace (the runner checks it before running).

    Attributes:
        point: (3,) the first unreachable point [m] (nan when the path is given in joint space).
        workspace: Description of the workspace and where the path leaves it.
        time: The first sampled time at which the path is unreachable [s].
    """

    def __init__(self, point: Any, workspace: str, time: float) -> None:
        self.time = float(time)
        super().__init__(point, f"the path leaves it at t={self.time:.4f} s; {workspace}")


class ConfigurationOutsideWorkspace(DeltaArcError, ValueError):
    """Active joint angles outside the workspace (joint range, singularity margin, assembly).

    Attributes:
        delta: (3,) active joint angles [rad].
        reason: What is wrong with them.
    """

    def __init__(self, delta: Any, reason: str) -> None:
        self.delta = np.asarray(delta, dtype=float).copy()
        self.reason = reason
        d = ", ".join(f"{x:.4f}" for x in np.ravel(self.delta))
        super().__init__(f"delta=({d}) rad is outside the workspace: {reason}")


class UnassemblableConfiguration(ConfigurationOutsideWorkspace):
    """Joint angles for which the closed chain cannot be assembled (no forward kinematics)."""


class ModelError(DeltaArcError):
    """A model file lacks what delta_arc needs (joints, sites, constraints) or fails to load.

    Attributes:
        path: The model file.
        problem: What is wrong with it.
    """

    def __init__(self, path: Any, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"model {self.path}: {problem}")


class SimulationDiverged(DeltaArcError):
    """A simulation left the region where its results mean anything.

    Attributes:
        time: Simulated time at which divergence was detected [s].
        reason: What was detected (non-finite state, speed limit, closure error, ...).
    """

    def __init__(self, time: float, reason: str) -> None:
        self.time = float(time)
        self.reason = reason
        super().__init__(f"simulation diverged at t={self.time:.4f} s: {reason}")


class RecordingError(DeltaArcError):
    """A file that should be a Rerun recording (or a video) cannot be read as one.

    Attributes:
        path: The offending file.
        problem: What went wrong.
    """

    def __init__(self, path: Any, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class DependencyError(DeltaArcError, ImportError):
    """An optional dependency or system library is missing; names what to install."""


class _PathError(DeltaArcError):
    """A path and what is wrong with it, with an optional hint: ``PATH: problem; hint``.

    Attributes:
        path: The path.
        problem: What is wrong with it.
        hint: How to fix it.
    """

    def __init__(self, path: Any, problem: str, hint: str = "") -> None:
        self.path = str(path)
        self.problem = problem
        self.hint = hint
        message = f"{self.path}: {problem}"
        if hint:
            message += f"; {hint}"
        super().__init__(message)


class OutputError(_PathError):
    """An output path cannot be written (exists, is a file, not writable, taken by another run).

    Has ``path``, ``problem`` and ``hint``; the message is ``PATH: problem; hint``.
    """


class InputFileError(_PathError):
    """An input file (scenario, sweep spec, log) cannot be read or is not what it should be.

    Has ``path``, ``problem`` and ``hint``; the message is ``PATH: problem; hint``.
    """


class ResourceError(DeltaArcError):
    """A run needs more memory or disk than there is (estimated before any work starts).

    Attributes:
        resource: ``"memory"`` or ``"disk"``.
        needed: Bytes the run would need.
        available: Bytes available.
        hint: How to make the run fit.
    """

    def __init__(self, resource: str, needed: float, available: float, hint: str = "") -> None:
        self.resource = resource
        self.needed = float(needed)
        self.available = float(available)
        self.hint = hint
        message = (
            f"not enough {resource}: the run needs about {_bytes(self.needed)}, "
            f"{_bytes(self.available)} available"
        )
        if hint:
            message += f"; {hint}"
        super().__init__(message)


class SweepMismatch(DeltaArcError):
    """A sweep directory holds another sweep than the one asked for.

    Attributes:
        path: The sweep directory.
        found: ``"name (hash)"`` of the sweep recorded there.
        given: ``"name (hash)"`` of the sweep asked for.
    """

    def __init__(self, path: Any, found: str, given: str) -> None:
        self.path = str(path)
        self.found = found
        self.given = given
        super().__init__(
            f"{self.path} holds sweep {found}, not {given}; write it elsewhere, or pass "
            "`overwrite=True` to start it over"
        )


class NotConfirmed(DeltaArcError):
    """A large piece of work was not confirmed (the command line: no terminal to ask, no ``--yes``).

    Attributes:
        what: The work, in words (``"10000 points, about 2.1 h"``).
        hint: What to do about it.
    """

    def __init__(self, what: str, hint: str = "nothing was run") -> None:
        self.what = what
        self.hint = hint
        super().__init__(f"not confirmed: {what}; {hint}")


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (its class name when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} TB"  # pragma: no cover


class CacheError(DeltaArcError):
    """No private, writable per-user cache directory (the message says why and what to set)."""
