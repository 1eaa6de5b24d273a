"""Ctrl-C at the worst moment of a sweep: while the parent starts a worker, while it stops them,
while it writes the table. Every worker must still be stopped (a live one keeps Python's exit
waiting for it: the sweep hung after ``error: interrupted``), and the table written.

The interrupts are real signals. The one "while a worker starts" goes, as the kernel sends it when
the main thread blocks SIGINT, to another thread, whose C handler only marks it; the main thread
then raises it at its next line -- inside the lines that start the worker.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

from quadform.sweep import read_table
from quadform.sweep import runner as sweep_runner
from quadform.sweep.interrupts import held_interrupts
from quadform.sweep.pool import WorkerPool
from quadform.sweep.table import MANIFEST
from tests.support.paths import DATA

pytestmark = pytest.mark.skipif(sys.platform == "win32" or not Path("/proc/self/stat").exists(),
                                reason="POSIX signals and /proc to watch the worker processes")
FAULTS = DATA / "sweep_faults"


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


class _OtherThread:
    """A thread that leaves SIGINT unblocked, to which ``fire`` sends it."""

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.stop.wait, daemon=True)
        self.thread.start()

    def fire(self) -> None:
        """SIGINT to the other thread, then a moment on this one (where Python raises it, unless held)."""
        signal.pthread_kill(self.thread.ident, signal.SIGINT)
        for _ in range(10):
            time.sleep(0.05)


class _Hooked:
    """The pool's multiprocessing context, calling ``hook`` once: after a worker starts or before the first join."""

    def __init__(self, pool: WorkerPool, hook, where: str):
        self.real, self.hook, self.where, self.pids = pool.ctx, hook, where, []

    def Pipe(self, duplex: bool = True):  # noqa: N802 - multiprocessing's name
        return self.real.Pipe(duplex=duplex)

    def Process(self, **kwargs):  # noqa: N802
        proc = self.real.Process(**kwargs)
        start, join = proc.start, proc.join

        def started() -> None:
            start()
            self.pids.append(proc.pid)
            self._once("start")

        def joined(timeout=None) -> None:
            self._once("join")
            join(timeout)

        proc.start, proc.join = started, joined
        return proc

    def _once(self, where: str) -> None:
        if where == self.where and self.hook is not None:
            hook, self.hook = self.hook, None
            hook()


@pytest.fixture
def other_thread():
    t = _OtherThread()
    yield t
    t.stop.set()


def _assert_all_gone(pids: list[int]) -> None:
    end = time.monotonic() + 30  # a hang guard: a killed worker is reaped by the pool's join
    while not all(_gone(p) for p in pids) and time.monotonic() < end:
        time.sleep(0.05)
    alive = [p for p in pids if not _gone(p)]
    for p in alive:
        os.kill(p, signal.SIGKILL)
    assert not alive, f"workers that outlived the pool: {alive}"


def test_a_ctrl_c_while_a_worker_starts_still_stops_that_worker(other_thread):
    pool = WorkerPool(2, _sleep)
    pool.ctx = hooked = _Hooked(pool, other_thread.fire, "start")
    results = pool.results([(60.0,), (60.0,)])
    with pytest.raises(KeyboardInterrupt):
        next(results)
    assert len(hooked.pids) == 1  # the interrupt came while the first worker started
    _assert_all_gone(hooked.pids)
    assert pool.workers == []


def test_a_ctrl_c_while_the_workers_are_stopped_stops_them_all(other_thread):
    pool = WorkerPool(2, _sleep)
    pool.ctx = hooked = _Hooked(pool, lambda: os.kill(os.getpid(), signal.SIGINT), "join")
    results = pool.results([(0.0,), (60.0,)])
    assert next(results)[1] == 0.0  # the first worker is idle again, the second one busy for a minute
    assert len(hooked.pids) == 2
    with pytest.raises(KeyboardInterrupt):  # held while stopping, then raised
        results.close()
    _assert_all_gone(hooked.pids)


def test_a_ctrl_c_while_the_table_is_written_still_writes_it(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(FAULTS))  # the workers (forked) import crashing_blocks
    sweep = tmp_path / "two.yaml"
    sweep.write_text(f"scenario: {FAULTS / 'crash.yaml'}\ngrid:\n  c.code: [1, 2]\n")
    real = sweep_runner.write_table

    def interrupted(rows, out):
        os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C, as the table is written
        return real(rows, out)

    monkeypatch.setattr(sweep_runner, "write_table", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sweep_runner.run_sweep(sweep, tmp_path / "out", workers=1)
    assert sorted(r["case"] for r in read_table(tmp_path / "out")) == [0, 1]
    assert json.loads((tmp_path / "out" / MANIFEST).read_text())["ran"] == 2


def test_held_interrupts_delivers_one_ctrl_c_at_the_end():
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        with held_interrupts():
            with held_interrupts():  # nested: the inner one hands it to the outer one
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)
            reached = True  # not raised at the inner end
    assert reached
    assert signal.getsignal(signal.SIGINT) is before


def test_held_interrupts_lets_an_exception_already_raised_through():
    with pytest.raises(ValueError, match="the block's own"):
        with held_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
            raise ValueError("the block's own")
    with held_interrupts():  # nothing noted: nothing raised
        pass


def test_held_interrupts_holds_nothing_off_the_main_thread():
    seen = []

    def run() -> None:
        with held_interrupts() as h:
            seen.append(h.previous)

    t = threading.Thread(target=run)
    t.start()
    t.join()
    assert seen == [None]
