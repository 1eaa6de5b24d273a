"""The compiled loop hands each chunk's rows to the sinks in a thread while it runs the next one
(quadform.handover): the same rows, the same order, the same file bytes as a synchronous
delivery; a sink's error still stops the run where it stopped the sink."""
from __future__ import annotations

import threading

import pytest

import quadform
from quadform import compiled
from quadform.errors import SimulationError
from quadform.mcaplog import read_mcap

SHORT = ["time.stop=3.0"]


class Probe:
    """A sink noting each row's time and the thread that delivered it; raises at ``fail_at``."""

    background = True
    taper = True

    def __init__(self, fail_at: float | None = None) -> None:
        self.t: list[float] = []
        self.threads: set[str] = set()
        self.fail_at = fail_at

    def open(self, signals, meta) -> None:
        pass

    def write(self, t, values) -> None:
        self.threads.add(threading.current_thread().name)
        if self.fail_at is not None and t >= self.fail_at:
            raise SimulationError(f"probe refuses the row at t={t}", t)
        self.t.append(t)

    def close(self, summary, error) -> None:
        pass


def _run(tmp_path, overlap: bool, monkeypatch, name: str, overrides=SHORT, probe: Probe | None = None):
    monkeypatch.setattr(compiled, "OVERLAP_SINKS", overlap)
    path = tmp_path / f"{name}.mcap"
    probe = probe or Probe()
    res = quadform.run("paper_iv_a", overrides, out=path, sinks=[probe])
    return res, path, probe


def test_the_log_is_the_same_bytes_delivered_in_the_thread_or_not(tmp_path, monkeypatch):
    res_sync, p_sync, probe_sync = _run(tmp_path, False, monkeypatch, "sync")
    res_thr, p_thr, probe_thr = _run(tmp_path, True, monkeypatch, "thread")
    assert res_thr.meta["engine"] == "compiled" and not res_thr.meta.get("engine_python_blocks")
    assert probe_sync.threads == {"MainThread"}
    assert probe_thr.threads == {"quadform-sinks"}  # the overlap was really used
    assert probe_thr.t == probe_sync.t and len(probe_thr.t) == res_thr.t.size == 301
    assert p_thr.read_bytes() == p_sync.read_bytes()
    assert res_thr.data.tobytes() == res_sync.data.tobytes()
    assert read_mcap(p_thr).result.data.tobytes() == res_thr.data.tobytes()


def test_a_sink_error_in_the_thread_stops_the_run_as_without_it(tmp_path, monkeypatch):
    got = {}
    for overlap in (False, True):
        with pytest.raises(SimulationError, match="probe refuses the row at t=1.2") as ec:
            _run(tmp_path, overlap, monkeypatch, f"fail{overlap}", probe=Probe(fail_at=1.2))
        got[overlap] = ec.value
    sync, thr = got[False], got[True]
    assert thr.t == sync.t == pytest.approx(1.2)
    # the rows the other sinks got: up to the faulty one, with and without the thread
    assert thr.result.t.tobytes() == sync.result.t.tobytes() and sync.result.t[-1] == pytest.approx(1.2)
    assert thr.result.meta["outcome"] == "failed"
    # the MCAP log is finished properly and reads back to the fault (its rows precede the probe's)
    log = read_mcap(tmp_path / "failTrue.mcap")
    assert log.result.t.tobytes() == read_mcap(tmp_path / "failFalse.mcap").result.t.tobytes()
    assert log.outcome["status"] == "error" and "probe refuses the row at t=1.2" in log.outcome["error"]


def test_a_diagram_with_a_python_block_delivers_on_the_main_thread(tmp_path, monkeypatch):
    from tests.support.mcap import formation, run

    built, meta = formation()  # LeaderStub has no kernel: called from the loop, holding the GIL
    probe = Probe()
    res = run(built, meta, [probe], t_stop=0.6)
    assert res.meta["engine"] == "compiled" and res.meta.get("engine_python_blocks")
    assert probe.threads == {"MainThread"} and len(probe.t) == res.t.size


class Blocking(Probe):
    """A sink that does not allow the delivery thread (no ``background``)."""

    background = False


def test_one_sink_without_background_keeps_every_delivery_on_the_main_thread(tmp_path, monkeypatch):
    probe = Blocking()
    res, _, _ = _run(tmp_path, True, monkeypatch, "blocking", probe=probe)
    assert probe.threads == {"MainThread"} and len(probe.t) == res.t.size


CHILD = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)
import quadform
from quadform.errors import SimulationError
def progress(t):
    if t >= 1.0 and not progress.said:
        progress.said = True
        print("running", t, flush=True)
progress.said = False
try:
    quadform.run("paper_iv_a", ["time.stop=2000"], out=sys.argv[1], progress=progress)
except SimulationError as e:
    print("failed:", e, flush=True)
    sys.exit(3)
"""


def test_sigint_while_the_thread_delivers_finishes_the_file(tmp_path):
    """SIGINT lands while the compiled loop runs and the delivery thread writes: the run ends as
    interrupted, the file is finished (no truncation), its rows are the fresh run's prefix."""
    import signal
    import subprocess
    import sys

    from tests.support.mcap import ROOT, wait_for_line

    path = str(tmp_path / "interrupted.mcap")
    proc = subprocess.Popen([sys.executable, "-c", CHILD, path], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=ROOT)
    try:
        wait_for_line(proc, "running")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 3, err
    assert "interrupted" in out
    log = read_mcap(path)
    assert not log.truncated and log.outcome["status"] == "interrupted"
    res = log.result
    assert 1.0 <= res.t[-1] < 2000.0 and int(log.outcome["rows"]) == res.t.size
    ref = quadform.run("paper_iv_a", [f"time.stop={float(min(res.t[-1], 3.0))!r}"])
    m = min(res.t.size, ref.t.size)
    assert res.t[:m].tobytes() == ref.t[:m].tobytes() and res.data[:m].tobytes() == ref.data[:m].tobytes()


def test_the_bytes_do_not_depend_on_the_chunk_length_nor_on_the_encoding_batch(tmp_path, monkeypatch):
    """CHUNK_SECONDS and McapSink's batch_rows are speed settings only (chosen so that a chunk's
    delivery hides behind the next chunk): messages go to the file in row order either way."""
    from quadform.mcaplog.writer import McapSink

    files = []
    for chunk, batch in ((2.0, 64), (0.13, 7), (5.0, 1000)):
        monkeypatch.setattr(compiled, "CHUNK_SECONDS", chunk)
        a, b = tmp_path / f"a_{chunk}.mcap", tmp_path / f"b_{chunk}.mcap"
        quadform.run("paper_iv_a", SHORT, out=a, sinks=[McapSink(b, batch_rows=batch)])
        files += [a.read_bytes(), b.read_bytes()]
    assert len(files[0]) > 100_000
    assert all(f == files[0] for f in files)


def test_the_chunks_taper_towards_the_end_so_the_last_delivery_is_short(monkeypatch):
    """With a delivery thread, the rows of the last chunk are delivered after the loop, on the
    run's critical path (compiled.TAPER_FLOOR): the chunks shrink to a third of what is left,
    down to CHUNK_SECONDS / TAPER_FLOOR, and still cover every step exactly once."""
    sizes: list[int] = []
    submit = compiled.Handover.submit

    def noting(self, LOG, LOGT, nrow):
        sizes.append(nrow)
        return submit(self, LOG, LOGT, nrow)

    monkeypatch.setattr(compiled.Handover, "submit", noting)
    probe = Probe()
    res = quadform.run("paper_iv_a", ["time.stop=11.0"], sinks=[probe])
    full, floor = max(sizes), max(sizes) // compiled.TAPER_FLOOR
    assert sum(sizes) == len(probe.t) == res.t.size  # every logged row once, in order
    assert probe.t == sorted(probe.t) and sizes[0] == full
    assert all(b <= a + 1 for a, b in zip(sizes, sizes[1:]))  # never longer (but for a row of the log grid)
    assert sizes[-1] <= floor + 1  # the last delivery: a short one
    untapered = len(sizes)
    sizes.clear()
    quadform.run("paper_iv_a", ["time.stop=11.0"])  # the in-memory recorder alone: full chunks
    assert len(sizes) < untapered and sizes[0] == full and sizes[-1] > floor + 1
    monkeypatch.setattr(compiled, "OVERLAP_SINKS", False)  # rows on the main thread, full chunks
    ref = quadform.run("paper_iv_a", ["time.stop=11.0"])
    assert res.t.tobytes() == ref.t.tobytes() and res.data.tobytes() == ref.data.tobytes()
