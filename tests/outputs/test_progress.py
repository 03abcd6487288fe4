import io
import re

import pytest

from delta_arc.outputs.progress import COMPILE_NOTICE, Progress


def test_plain_mode_writes_one_line_per_finished_phase_and_the_compile_notice():
    out = io.StringIO()
    display = Progress("simulate", ["simulate", "figures"], live=False, stream=out)
    with display.phase("simulate"):  # as simulate_to_directory runs the runner
        display("compile", 0, 1)
        display("compile", 1, 1)
        for done in range(0, 1001, 250):
            display("simulate", done, 1000)
    with display.phase("figures"):
        pass
    lines = out.getvalue().splitlines()
    assert lines[0] == COMPILE_NOTICE
    assert re.fullmatch(r"delta-arc simulate: compiled the kernels in \d+\.\d s", lines[1])
    assert [line.split(" done")[0] for line in lines[2:]] == [
        "delta-arc simulate [1/2] simulate",
        "delta-arc simulate [2/2] figures",
    ]
    assert "(1000 ticks)" in lines[2] and "\r" not in out.getvalue()
    assert "compile" in display.times and "about" not in COMPILE_NOTICE  # measured, not guessed


def test_the_phase_count_never_restarts_when_a_phase_is_added():
    out = io.StringIO()
    display = Progress("simulate", ["simulate", "log"], live=False, stream=out)
    for phase in ("simulate", "log", "video"):  # video: not announced up front
        with display.phase(phase):
            pass
    counts = re.findall(r"\[(\d+)/(\d+)\]", out.getvalue())
    assert [int(k) for k, _ in counts] == [1, 2, 3]


def test_live_mode_rewrites_one_line_in_place():
    out = io.StringIO()
    display = Progress("simulate", ["simulate"], live=True, stream=out)
    display("simulate", 0, 100)
    display("simulate", 100, 100)
    text = out.getvalue()
    assert "\r\x1b[2K" in text and "100%" in text and text.endswith("(100 ticks)\n")


def test_quiet_writes_nothing_and_a_failed_phase_leaves_no_done_line():
    out = io.StringIO()
    Progress("simulate", quiet=True, stream=out)("simulate", 1, 1)
    assert out.getvalue() == ""
    display = Progress("simulate", ["video"], live=False, stream=out)
    with pytest.raises(RuntimeError), display.phase("video"):
        raise RuntimeError("no EGL")
    assert out.getvalue() == ""  # the error is the one line to read
