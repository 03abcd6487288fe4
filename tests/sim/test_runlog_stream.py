import os
import signal
import subprocess
import sys
import textwrap
import time
import tracemalloc

import numpy as np
import pytest

from delta_arc.errors import DeltaArcError, InputFileError
from delta_arc.sim.runlog import (
    CHANNELS,
    LogBuffer,
    LogWriter,
    RunLog,
    bytes_per_tick,
    stream_path,
)

NQ = 5


def random_log(ticks: int, seed: int = 0) -> RunLog:
    rng = np.random.default_rng(seed)
    log = RunLog.allocate(ticks, NQ, {"control_rate_hz": 4000.0})
    for a in log.arrays.values():
        a[:] = rng.standard_normal(a.shape)
    log.size = ticks
    return log


def test_blocks_written_then_closed_read_back_exactly_like_save(tmp_path):
    log = random_log(1000)
    writer = LogWriter(tmp_path / "log.npz", {"control_rate_hz": 4000.0})
    for start in range(0, 1000, 128):
        writer.append(log.rows(start, start + 128))
    writer.close({"max_rho_hat": 1.5})
    streamed = RunLog.load(tmp_path / "log.npz")
    log.meta["summary"] = {"max_rho_hat": 1.5}
    log.save(tmp_path / "saved.npz")
    saved = RunLog.load(tmp_path / "saved.npz")
    assert streamed.size == saved.size == 1000
    assert streamed.meta == saved.meta
    for name in CHANNELS:
        np.testing.assert_array_equal(streamed[name], saved[name])
    assert not stream_path(tmp_path / "log.npz").exists()  # the stream is removed at close
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.npz", "saved.npz"]


def test_a_partial_stream_is_readable_with_its_rows_reported(tmp_path):
    log = random_log(300)
    writer = LogWriter(tmp_path / "log.npz", {"run": "partial"})
    writer.append(log.rows(0, 200))
    for where in (tmp_path, tmp_path / "log.stream", tmp_path / "log.npz"):
        partial = RunLog.load(where)
        assert partial.size == 200 and partial.meta["stream"]["rows"] == 200
        assert partial.meta["run"] == "partial"
        np.testing.assert_array_equal(partial["qpos"], log["qpos"][:200])
    writer.close()


def test_close_twice_and_append_after_close_are_refused(tmp_path):
    writer = LogWriter(tmp_path / "log.npz")
    writer.append(random_log(3))
    writer.close()
    with pytest.raises(DeltaArcError, match="called twice"):
        writer.close()
    with pytest.raises(DeltaArcError, match="after close"):
        writer.append(random_log(3))


def test_an_empty_run_closes_to_an_empty_log(tmp_path):
    LogWriter(tmp_path / "log.npz").close({"diverged": True})
    log = RunLog.load(tmp_path / "log.npz")
    assert log.size == 0 and log.meta["summary"] == {"diverged": True}


def test_a_torn_last_row_is_dropped_not_misread(tmp_path):
    writer = LogWriter(tmp_path / "log.npz")
    writer.append(random_log(10))
    with open(tmp_path / "log.stream" / "qpos.f8", "ab") as f:
        f.write(b"\0" * 12)  # half a row, as a kill in the middle of a write leaves it
    assert RunLog.load(tmp_path).size == 10


def test_bad_log_files_raise_the_projects_error(tmp_path):
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "text.npz").write_text("not a zip")
    random_log(50).save(tmp_path / "good.npz")
    (tmp_path / "cut.npz").write_bytes((tmp_path / "good.npz").read_bytes()[:300])
    for name in ("empty.npz", "text.npz", "cut.npz", "missing.npz"):
        with pytest.raises(InputFileError):
            RunLog.load(tmp_path / name)
    (tmp_path / "d").mkdir()
    with pytest.raises(InputFileError, match="no log.npz"):
        RunLog.load(tmp_path / "d")


WRITER_SCRIPT = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from delta_arc.sim.runlog import LogWriter, RunLog
    log = RunLog.allocate(100, 5)
    for k, a in log.arrays.items():
        a[:] = np.arange(100).reshape(100, *([1] * (a.ndim - 1)))
    log.size = 100
    writer = LogWriter(sys.argv[1], {"killed": True})
    block = 0
    while True:
        writer.append(log)
        block += 1
        print(block, flush=True)
        time.sleep(0.002)
    """
)


def test_a_writer_killed_with_sigkill_keeps_every_appended_block(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-c", WRITER_SCRIPT, str(tmp_path / "log.npz")],
        stdout=subprocess.PIPE,
        text=True,
    )
    blocks = 0
    while blocks < 20:
        blocks = int(proc.stdout.readline())
    proc.send_signal(signal.SIGKILL)
    blocks = max([blocks, *(int(line) for line in proc.stdout.read().split())])
    proc.wait()
    log = RunLog.load(tmp_path)
    # Every block it reported appended is there (the one in flight may be too).
    assert log.size >= blocks * 100 and log.size % 1 == 0
    assert log.meta["killed"] and log.meta["stream"]["partial"]
    full = log.size // 100 * 100
    np.testing.assert_array_equal(log["t"][:full], np.tile(np.arange(100.0), full // 100))


def test_memory_of_writing_is_flat_in_the_number_of_blocks(tmp_path):
    block = random_log(1000)

    def peak(blocks: int, name: str) -> int:
        tracemalloc.start()
        writer = LogWriter(tmp_path / name / "log.npz")
        for _ in range(blocks):
            writer.append(block)
        writer.close()
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top

    # Both above the 1 MB copy chunk of close: four times the rows, not four times the memory.
    peak(50, "warm")  # first-use allocations (imports, caches) are not the log's
    small, large = peak(50, "a"), peak(200, "b")
    assert RunLog.load(tmp_path / "b").size == 200_000
    assert large < 1.2 * small
    assert bytes_per_tick(NQ) == 8 * (42 + NQ)  # 33 state channels + 9 of sensing / actuation


def test_stream_appends_are_unbuffered_so_readers_see_them_at_once(tmp_path):
    writer = LogWriter(tmp_path / "log.npz")
    writer.append(random_log(7))
    time.sleep(0)  # no flush, no close: the data is already in the files
    assert RunLog.load(tmp_path).size == 7
    assert os.path.getsize(tmp_path / "log.stream" / "t.f8") == 7 * 8
    writer.close()


def test_a_log_buffer_holds_the_blocks_it_took_and_refuses_more_than_its_capacity():
    log = random_log(300)
    buffer = LogBuffer(300, NQ, {"control_rate_hz": 4000.0})
    for start in range(0, 300, 128):
        buffer.append(log.rows(start, start + 128))
    kept = buffer.log()
    assert kept.size == 300 and kept.meta == {"control_rate_hz": 4000.0}
    for name in CHANNELS:  # one reservation for all channels: none overlaps another
        np.testing.assert_array_equal(kept[name], log[name], err_msg=name)
        assert kept[name].flags.c_contiguous, name
    with pytest.raises(DeltaArcError, match="capacity of 300"):
        buffer.append(log.rows(0, 1))
    assert buffer.log().size == 300  # the refused block changed nothing
