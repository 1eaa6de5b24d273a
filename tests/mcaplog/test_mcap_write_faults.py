"""A write that fails (disk full) stops the run at once: ``OutFile`` keeps the first OS error,
the sink raises ``SimulationError`` naming the file, and the file keeps its complete chunks."""
from __future__ import annotations

import errno

import pytest

from quadform.errors import SimulationError
from quadform.mcaplog import McapSink, load_truncated, read_mcap
from quadform.mcaplog import outfile as outfile_mod
from quadform.mcaplog.outfile import OutFile
from tests.support.mcap import formation, run


def _disk_of(monkeypatch, capacity: int) -> None:
    """Every OutFile behaves as on a disk with ``capacity`` bytes: a write past it is ENOSPC."""
    real = outfile_mod._pwrite

    def pwrite(fd, data, pos):
        room = capacity - pos
        if room <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data[:room], pos)

    monkeypatch.setattr(outfile_mod, "_pwrite", pwrite)


def test_outfile_keeps_the_first_error_and_drops_later_writes(tmp_path, monkeypatch):
    _disk_of(monkeypatch, 10)
    f = OutFile(str(tmp_path / "x.bin"))
    assert f.write(b"0123456") == 7 and f.error is None
    assert f.write(b"789abc") == 6  # reported as written: the Rust writer never sees a failure
    assert f.error is not None and f.error.errno == errno.ENOSPC
    assert f.seek(0, 1) == 13 and f.seek(0, 2) == 13 and f.seek(2) == 2
    f.write(b"zz")  # dropped, even where there is room
    f.close()
    assert (tmp_path / "x.bin").read_bytes() == b"0123456789"


def test_a_full_disk_stops_the_run_and_the_log_reads_back_to_the_fault(tmp_path, monkeypatch):
    built, meta = formation()
    ref_path = str(tmp_path / "ref.mcap")
    ref = run(built, meta, [McapSink(ref_path, chunk_size=32 * 1024)], t_stop=2.0)
    size = len(open(ref_path, "rb").read())
    _disk_of(monkeypatch, size // 2)
    built, meta = formation()
    path = str(tmp_path / "half.mcap")
    with pytest.raises(SimulationError, match=f"cannot write the log {path}: No space left on device") as ec:
        run(built, meta, [McapSink(path, chunk_size=32 * 1024)], t_stop=2.0)
    assert ec.value.t is not None and 0 < ec.value.t < 2.0
    partial = ec.value.result  # the run stopped at the fault, not at t_stop
    assert partial.t[-1] == ec.value.t and partial.meta["outcome"] == "failed"
    log = load_truncated(path)
    assert log.truncated and 0 < log.result.t.size < partial.t.size
    m = log.result.t.size
    assert log.result.t.tobytes() == ref.t[:m].tobytes() and log.result.data.tobytes() == ref.data[:m].tobytes()


def test_a_full_disk_at_close_fails_the_run(tmp_path, monkeypatch):
    """All rows fit in one chunk, written at close: that write fails, and the run with it."""
    built, meta = formation()
    ref_path = str(tmp_path / "ref.mcap")
    run(built, meta, [McapSink(ref_path)], t_stop=0.1)
    _disk_of(monkeypatch, len(open(ref_path, "rb").read()) - 100)
    built, meta = formation()
    path = str(tmp_path / "short.mcap")
    with pytest.raises(SimulationError, match="cannot write the log") as ec:
        run(built, meta, [McapSink(path)], t_stop=0.1)
    assert ec.value.result.meta["outcome"] == "failed" and ec.value.result.summary  # the summary was computed
    assert load_truncated(path).truncated
    with pytest.raises(Exception, match="truncated"):
        read_mcap(path)


def test_a_folder_or_a_device_is_not_a_log_file(tmp_path):
    from quadform.mcaplog import McapLogError

    built, meta = formation()
    with pytest.raises(McapLogError, match="cannot create .*: is a folder"):
        run(built, meta, [McapSink(str(tmp_path))], t_stop=0.01)
    with pytest.raises(McapLogError, match="cannot create /dev/null: not a regular file"):
        run(built, meta, [McapSink("/dev/null")], t_stop=0.01)
