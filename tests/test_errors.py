"""The API speaks the project's errors: exported, documented, raised alone, in library words."""

import ast
import inspect
from pathlib import Path

import pytest

import delta_arc as da
from delta_arc import errors
from delta_arc.cli import get_argument_parser
from delta_arc.cli.options import in_flags

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "delta_arc"
PROJECT_ERRORS = {
    name
    for name, obj in vars(errors).items()
    if inspect.isclass(obj) and issubclass(obj, errors.DeltaArcError) and not name.startswith("_")
}
#: (file, exception) raised on purpose that is not a project error, and why it may be.
FOREIGN_RAISES = {
    ("sim/runlog.py", "TypeError"): "json's default= hook: TypeError is its protocol",
    ("studies/robustness.py", "TypeError"): "json's default= hook: TypeError is its protocol",
    ("sim/runlog.py", "OSError"): "caught by LogWriter.close and turned into an OutputError",
    ("sim/runner.py", "_Divergence"): "internal: caught by the runner, reported as the result's",
    ("studies/sweep.py", "KeyboardInterrupt"): "the user's Ctrl-C, passed on from a serial point",
    ("outputs/render.py", "SystemExit"): "the exit status of the render worker subprocess",
    ("__main__.py", "SystemExit"): "python -m delta_arc: the command's exit status",
    ("cli/__init__.py", "KeyboardInterrupt"): "SIGTERM/SIGHUP handled as the user's Ctrl-C is",
    ("cli/simulate.py", "KeptRunBrokenPipe"): "a closed pipe after the run was kept: main's 141",
    ("_jit.py", "TypeError"): "a programming error in the package's own use of compose",
    ("_native.py", "TypingError"): "numba's at compile time, for a kernel of the wrong arity or "
    "argument types; the runner turns it into a ConfigError",
    ("dynamics/nominal/pinocchio_twin.py", "IndexError"): "a programming error: a kernel's "
    "scratch sized smaller than the views it carves (compiled code, `_carved`)",
    ("design/optimal.py", "ValueError"): "scipy.optimize.brentq's contract, kept by its port",
    ("design/optimal.py", "RuntimeError"): "scipy.optimize.brentq's contract, kept by its port",
    ("outputs/run_dir.py", "ValueError"): "caught by check_written, raised as an OutputError",
    ("sim/callback.py", "ValueError"): "caught at once: the user's controller failing",
}


def raises_in_package():
    """(file, raised class name, the raise node) for every ``raise Name(...)`` in delta_arc.

    An AttributeError raised by a ``__getattr__`` is Python's protocol for a missing name, and
    left out.
    """
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        protocol = {
            id(node)
            for f in ast.walk(tree)
            if isinstance(f, ast.FunctionDef) and f.name == "__getattr__"
            for node in ast.walk(f)
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.Raise) and node.exc is not None:
                exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                name = exc.id if isinstance(exc, ast.Name) else getattr(exc, "attr", "")
                if name == "AttributeError" and id(node) in protocol:
                    continue
                if name[:1].isupper() or name[:1] == "_":  # a class, not a caught variable
                    yield path.relative_to(PACKAGE).as_posix(), name, node


def test_every_project_error_is_exported_and_in_the_api_reference():
    api = (ROOT / "docs" / "api.md").read_text()
    assert "UnreachablePath" in PROJECT_ERRORS
    assert sorted(PROJECT_ERRORS - set(da.__all__)) == []
    assert sorted(name for name in PROJECT_ERRORS if f"`{name}`" not in api) == []
    for name in PROJECT_ERRORS:
        assert getattr(da, name) is getattr(errors, name)


def test_the_package_raises_only_project_errors():
    foreign = sorted(
        f"{where}: raise {name}"
        for where, name, _ in raises_in_package()
        if name not in PROJECT_ERRORS and (where, name) not in FOREIGN_RAISES
    )
    assert foreign == []


def test_every_foreign_raise_allowed_is_still_there():
    found = {(where, name) for where, name, _ in raises_in_package()}
    assert sorted(set(FOREIGN_RAISES) - found) == []


def _flags() -> set[str]:
    found = set()
    stack = [get_argument_parser()]
    while stack:
        parser = stack.pop()
        for action in parser._actions:
            found.update(o for o in action.option_strings if o.startswith("--"))
            if hasattr(action, "choices") and isinstance(action.choices, dict):
                stack.extend(action.choices.values())
    return found - {"--help"}


def test_no_library_error_names_a_command_line_flag():
    flags = _flags()
    named = []
    for where, _, node in raises_in_package():
        if where.startswith("cli/"):
            continue
        for part in ast.walk(node):
            if isinstance(part, ast.Constant) and isinstance(part.value, str):
                words = {w.strip(".,;:()'\"`") for w in part.value.split()}
                named += [f"{where}:{node.lineno} {w}" for w in sorted(words & flags)]
    assert named == []


def test_the_command_line_says_a_library_error_in_its_flags(tmp_path, capsys):
    from delta_arc.cli import main

    assert main(["simulate", "--out", str(tmp_path / "o"), "--video-fps", "0"]) == 2
    err = capsys.readouterr().err
    assert "--video-fps" in err and "fps=0.0" in err


def test_a_library_error_names_the_argument_and_the_cli_names_the_flag(tmp_path):
    (tmp_path / "kept.txt").write_text("the user's")
    scenario = da.load_scenario("paper").with_overrides({"run.duration": 0.01})
    with pytest.raises(errors.OutputError) as caught:
        da.simulate_to_directory(scenario, tmp_path, da.Outputs(figures=False, rrd=False))
    assert "`overwrite=True`" in str(caught.value) and "--" not in str(caught.value)
    assert "--overwrite" in in_flags(caught.value) and "--out" in in_flags(caught.value)
    assert (tmp_path / "kept.txt").read_text() == "the user's"


def test_an_empty_inertia_bound_is_a_config_error():
    model = da.LumpedNominal()
    with pytest.raises(da.ConfigError, match="configurations"):
        model.inertia_bound([])
