import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def _bench_suite():
    """scripts/bench_suite.py, which runs the quick start as it reads it from the README."""
    import importlib.util

    path = ROOT / "scripts" / "bench_suite.py"
    spec = importlib.util.spec_from_file_location("bench_suite", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quick_start_is_exactly_two_commands_and_ci_runs_the_test_one():
    commands = _bench_suite().quick_start_commands(README)
    assert len(commands) == 2
    assert "delta-arc simulate" in commands[0] and "pytest" in commands[1]
    ci = (ROOT / ".ci" / "run").read_text()
    assert commands[1] in ci


def test_readme_has_no_unfilled_placeholders():
    assert not re.search(r"\b[A-Z]+(?:_[A-Z]+)+_(?:TABLE|SECTION)\b", README)


def test_the_python_api_example_in_the_readme_runs(tmp_path):
    import subprocess
    import sys

    section = README.split("## Python API", 1)[1].split("\n## ", 1)[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert '"run.duration": 10.0' in code and '"runs/smc"' in code
    code = code.replace('"run.duration": 10.0', '"run.duration": 0.1')
    code = code.replace('"runs/smc"', repr(str(tmp_path / "smc")))
    (tmp_path / "snippet.py").write_text(code)
    done = subprocess.run(
        [sys.executable, str(tmp_path / "snippet.py")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "smc" / "summary.json").is_file()
