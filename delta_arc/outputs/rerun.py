"""Running a run directory again: its ``scenario.toml``, optionally overridden, into a new one.

A run directory written by `delta_arc.outputs.run_dir.simulate_to_directory` holds
``scenario.toml``, the resolved scenario with every override. `rerun` loads it, applies further
overrides and runs it into a new directory; on the same machine and versions the new log is bit
for bit the old one. `version_differences` says what changed between the original run's
provenance and this one's (a newer library can move results in the last bits).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from delta_arc.errors import InputFileError
from delta_arc.outputs.run_dir import SCENARIO_FILE, Outputs, simulate_to_directory
from delta_arc.sim import scenario as sc

if TYPE_CHECKING:
    from delta_arc.outputs.progress import Progress
    from delta_arc.sim.runner import RunResult

#: Provenance entries whose change can change a result (the command line and platform cannot).
COMPARED = ("delta_arc", "git_commit", "python")


@dataclass(frozen=True)
class Rerun:
    """What `rerun` did.

    Attributes:
        result: The new run's result.
        written: ``{artefact: path}`` in the new directory.
        scenario: The scenario that ran (the original's with the overrides).
        differences: Provenance entries that differ from the original run's:
            ``(name, original, now)``, empty on the same versions.
    """

    result: RunResult
    written: dict[str, Path]
    scenario: sc.Scenario
    differences: tuple[tuple[str, Any, Any], ...]


def run_scenario(run_dir: str | Path) -> sc.Scenario:
    """The scenario a run directory ran (its ``scenario.toml``).

    Raises:
        InputFileError: If ``run_dir`` is not a directory, holds no ``scenario.toml`` (a run
            written by an older version), or ran a controller or trajectory object passed from
            Python, which the file does not hold.
    """
    directory = Path(run_dir)
    if not directory.is_dir():
        raise InputFileError(
            directory, "is not a run directory", "give a run directory (the `out_dir` of a run)"
        )
    path = directory / SCENARIO_FILE
    if not path.is_file():
        hint = "a run written by an older delta_arc, before run directories held it"
        if (directory / "log.npz").is_file():
            hint += "; its scenario is in log.npz: da.RunLog.load(RUN_DIR).meta['scenario']"
        raise InputFileError(directory, f"holds no {SCENARIO_FILE}", hint)
    replaced = original_provenance(directory).get("replaced_by_objects") or []
    if replaced:
        raise InputFileError(
            directory,
            f"ran a {' and a '.join(replaced)} passed as an object from Python, which "
            f"{SCENARIO_FILE} does not hold",
            "rerun it from Python with the same objects",
        )
    return sc.load(path)


def original_provenance(run_dir: str | Path) -> dict[str, Any]:
    """The provenance in a run directory's ``summary.json`` (empty if it has none)."""
    try:
        summary = json.loads((Path(run_dir) / "summary.json").read_text())
    except (OSError, ValueError):
        return {}
    provenance = summary.get("provenance") if isinstance(summary, dict) else None
    return provenance if isinstance(provenance, dict) else {}


def version_differences(
    before: dict[str, Any], after: dict[str, Any]
) -> tuple[tuple[str, Any, Any], ...]:
    """``(name, before, after)`` of the package, commit, Python and library versions that differ."""
    out = [(k, before.get(k), after.get(k)) for k in COMPARED if before.get(k) != after.get(k)]
    libs_before, libs_after = before.get("libraries") or {}, after.get("libraries") or {}
    for name in sorted(set(libs_before) | set(libs_after)):
        if libs_before.get(name) != libs_after.get(name):
            out.append((name, libs_before.get(name), libs_after.get(name)))
    return tuple(out)


def format_differences(differences: tuple[tuple[str, Any, Any], ...]) -> str:
    """One line: ``numba 0.60.0 -> 0.61.0, git_commit abc -> def``."""
    return ", ".join(
        f"{name} {old or 'unknown'} -> {new or 'unknown'}" for name, old, new in differences
    )


def rerun(
    run_dir: str | Path,
    out_dir: str | Path,
    outputs: Outputs | None = None,
    overrides: dict[str, Any] | None = None,
    *,
    progress: bool | Progress = False,
    overwrite: bool = False,
) -> Rerun:
    """Runs a run directory's scenario again (with ``overrides``) into ``out_dir``.

    Args:
        run_dir: A directory written by ``delta-arc simulate`` (or `simulate_to_directory`).
        out_dir: The new run directory (as for `simulate_to_directory`).
        outputs: Which artefacts to write.
        overrides: ``{"section.key": value}`` applied to the original scenario.
        progress: As for `simulate_to_directory`.
        overwrite: Replace a non-empty ``out_dir`` whole.

    Raises:
        InputFileError: For a directory without ``scenario.toml`` (see `run_scenario`).
        OutputError: For an ``out_dir`` that is ``run_dir`` itself or cannot be written.
    """
    from delta_arc.errors import OutputError

    scenario = run_scenario(run_dir).with_overrides(dict(overrides or {}))
    if Path(out_dir).absolute() == Path(run_dir).absolute():
        raise OutputError(out_dir, "is the run being rerun", "choose another `out_dir`")
    result, written = simulate_to_directory(
        scenario, out_dir, outputs, progress, overwrite=overwrite
    )
    now = result.summary.get("provenance", {})
    differences = version_differences(original_provenance(run_dir), now)
    return Rerun(result, written, scenario, differences)
