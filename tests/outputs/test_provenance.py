"""Provenance: versions, commit, scenario hash and command line; ``delta-arc --version``."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys

import pytest

from delta_arc.cli import main
from delta_arc.outputs import provenance
from delta_arc.sim import scenario as sc


def test_provenance_names_package_libraries_python_hash_and_command_line() -> None:
    scenario = sc.load("paper")
    info = provenance.provenance(scenario, argv=["delta-arc", "simulate", "--out", "x"])
    assert info["delta_arc"] == provenance.package_version()
    assert set(info["libraries"]) == {"mujoco", "pinocchio", "numpy", "rerun", "numba"}
    import mujoco
    import numpy

    assert info["libraries"]["mujoco"] == mujoco.__version__
    assert info["libraries"]["numpy"] == numpy.__version__
    assert info["python"] == ".".join(map(str, sys.version_info[:3]))
    assert info["command_line"] == ["delta-arc", "simulate", "--out", "x"]
    assert re.fullmatch(r"[0-9a-f]{64}", info["scenario_sha256"])
    json.dumps(info)  # JSON-ready


def test_scenario_hash_is_the_sha256_of_the_canonical_json_and_sees_every_change() -> None:
    scenario = sc.load("paper")
    text = json.dumps(scenario.to_dict(), sort_keys=True, separators=(",", ":"))
    assert provenance.scenario_hash(scenario) == hashlib.sha256(text.encode()).hexdigest()
    assert provenance.scenario_hash(scenario.to_dict()) == provenance.scenario_hash(scenario)
    changed = scenario.with_overrides({"controller.gamma": 12.54})
    assert provenance.scenario_hash(changed) != provenance.scenario_hash(scenario)


def test_git_commit_is_a_hash_in_a_checkout_and_none_outside_one(tmp_path) -> None:
    commit = provenance.git_commit()
    if commit is not None:  # this package is in a git checkout
        assert re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", commit)
    provenance.git_commit.cache_clear()
    assert provenance.git_commit(tmp_path) is None  # not a checkout: None, never an error


def test_git_commit_is_none_when_git_is_missing(monkeypatch, tmp_path) -> None:
    def missing(*args, **kwargs):
        raise FileNotFoundError("git")

    provenance.git_commit.cache_clear()
    monkeypatch.setattr(subprocess, "run", missing)
    assert provenance.git_commit(tmp_path / "elsewhere") is None
    provenance.git_commit.cache_clear()


def test_version_flag_prints_version_commit_and_libraries(capsys) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert f"delta_arc {provenance.package_version()}" in out
    assert "commit" in out
    for name in ("mujoco", "pinocchio", "numpy", "rerun", "numba", "python"):
        assert name in out
    assert len(out.strip().splitlines()) <= 3
