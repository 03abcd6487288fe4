"""Where a result came from: package and library versions, git commit, scenario hash, command."""

from __future__ import annotations

import functools
import hashlib
import json
import platform
import subprocess
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

#: distribution name -> key in `provenance()`'s ``libraries``.
LIBRARIES = {
    "mujoco": "mujoco",
    "pin": "pinocchio",
    "numpy": "numpy",
    "rerun-sdk": "rerun",
    "numba": "numba",
}


def package_version() -> str:
    """The running delta_arc's version (its source's ``__version__``, not install metadata)."""
    from delta_arc import __version__

    return __version__


def library_versions() -> dict[str, str | None]:
    """Versions of the libraries a result depends on; None for one that is not installed."""
    return dict(_library_versions())


@functools.lru_cache(maxsize=1)
def _library_versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for dist, key in LIBRARIES.items():
        try:
            out[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[key] = None
    return out


@functools.lru_cache(maxsize=8)  # one lookup per process: git takes ~10 ms
def git_commit(path: str | Path | None = None) -> str | None:
    """The commit checked out where the package lives, with ``+dirty`` for uncommitted changes.

    Args:
        path: A path inside the checkout (default: this package's directory).

    Returns:
        The full commit hash, or None when the package is not in a git checkout, git is missing
        or fails (never raises).
    """
    where = Path(path) if path is not None else Path(__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
        if head.returncode != 0:
            return None
        commit = head.stdout.strip()
        status = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if not commit:
        return None
    return commit + ("+dirty" if status.returncode == 0 and status.stdout.strip() else "")


def scenario_hash(scenario: Any) -> str:
    """The sha256 (64 hex digits) of the scenario's canonical JSON (sorted keys, no spaces).

    Args:
        scenario: A `delta_arc.sim.scenario.Scenario`, or its ``to_dict()`` (as a log's
            ``meta["scenario"]`` holds it).
    """
    data = scenario if isinstance(scenario, Mapping) else scenario.to_dict()
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def provenance(scenario: Any | None = None, argv: list[str] | None = None) -> dict[str, Any]:
    """Everything needed to say which code and inputs produced a result.

    Args:
        scenario: The scenario run (its content hash is included), or None.
        argv: The command line (default: ``sys.argv``).

    Returns:
        ``{"delta_arc": version, "git_commit": hash or None, "libraries": {name: version},
        "python": version, "platform": text, "scenario_sha256": hash or None,
        "command_line": [args]}`` (JSON-ready).
    """
    return {
        "delta_arc": package_version(),
        "git_commit": git_commit(),
        "libraries": library_versions(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "scenario_sha256": scenario_hash(scenario) if scenario is not None else None,
        "command_line": list(sys.argv if argv is None else argv),
    }


def version_text() -> str:
    """``delta-arc --version``: package version and commit, then the library versions."""
    commit = git_commit()
    libs = ", ".join(f"{k} {v or 'missing'}" for k, v in library_versions().items())
    return (
        f"delta_arc {package_version()} (commit {commit or 'unknown: not a git checkout'})\n"
        f"{libs}, python {platform.python_version()}"
    )


def markdown(info: dict[str, Any]) -> str:
    """A Markdown list of a `provenance` dict (report.md's Provenance section)."""
    libs = info.get("libraries") or {}
    lines = [
        f"- delta_arc {info.get('delta_arc')}, git commit `{info.get('git_commit') or 'none'}`",
        "- "
        + ", ".join(f"{k} {v or 'missing'}" for k, v in libs.items())
        + f", python {info.get('python')}",
        f"- platform: {info.get('platform')}",
    ]
    if info.get("scenario_sha256"):
        lines.append(f"- scenario sha256: `{info['scenario_sha256']}`")
    command = " ".join(info.get("command_line") or [])
    lines.append(f"- command line: `{command}`")
    return "\n".join(lines)
