"""Logged rows handed to the sinks in a thread while the compiled loop runs the next chunk.

The compiled function runs without the GIL (``numba.njit(nogil=True)``), so while it computes
chunk k+1 another thread can give the rows of chunk k to the sinks (encoding the MCAP messages,
compressing, writing): on a machine with a second core the log's cost leaves the run's critical
path (issue 14). The sinks see exactly the rows, in exactly the order, of a synchronous
delivery -- one delivery at a time, never two threads in a sink -- so the files are the same
bytes.

``Handover.submit`` waits for the previous delivery, raises what a sink raised in it (e.g. the
``SimulationError`` of a full disk: the run stops at the chunk boundary after the fault, the
sinks having stopped at the faulty row), then starts the delivery of a copy of the new rows.
``Handover.drain`` waits for the delivery in flight (and raises its error): the driver calls it
before anything else touches the sinks or the simulator's Python side -- an event, a
termination, a failure, an interrupt, the end of the run. A SIGINT while waiting is held until
the delivery is done and then raised, so a sink is never left half-way through a row.
"""
from __future__ import annotations

import threading
from typing import Sequence

import numpy as np

from .integrators import Sink


def deliver(sinks: Sequence[Sink], LOG: np.ndarray, LOGT: np.ndarray, nrow: int) -> None:
    """Rows 0..nrow-1 (their times in ``LOGT``) to every sink, row by row, in the sinks' order."""
    for i in range(nrow):
        t, row = float(LOGT[i]), LOG[i]
        for s in sinks:
            s.write(t, row)


class Handover:
    """One delivery at a time for the rows of the chunks of one run, in one thread.

    The thread is started by the first ``submit`` and lives until ``close``: starting a thread
    per chunk cost ~0.6 ms of the driver's time each (``Thread.start`` waits for the new thread
    to take the GIL), a sixth of a Section IV-A chunk.
    """

    def __init__(self, sinks: Sequence[Sink]) -> None:
        self.sinks = list(sinks)
        self._cv = threading.Condition()
        self._job: tuple[np.ndarray, np.ndarray] | None = None  # rows waiting or being delivered
        self._closed = False
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def _loop(self) -> None:
        cv = self._cv
        while True:
            with cv:
                while self._job is None and not self._closed:
                    cv.wait()
                if self._job is None:  # closed, nothing left to deliver
                    return
                LOG, LOGT = self._job
            try:
                deliver(self.sinks, LOG, LOGT, LOG.shape[0])
            except BaseException as e:  # handed to the driver's thread by drain()
                self._error = e
            with cv:
                self._job = None
                cv.notify_all()

    def submit(self, LOG: np.ndarray, LOGT: np.ndarray, nrow: int) -> None:
        """Deliver rows 0..nrow-1 (copied now) in the background, after the previous delivery."""
        self.drain()
        if nrow == 0:
            return
        job = (LOG[:nrow].copy(), LOGT[:nrow].copy())
        with self._cv:
            self._job = job
            self._cv.notify_all()
        if self._thread is None:
            self._thread = threading.Thread(target=self._loop, name="quadform-sinks", daemon=True)
            self._thread.start()

    def _wait(self) -> bool:
        """Wait until no delivery is in flight; whether a SIGINT came meanwhile (held)."""
        interrupted = False
        while True:
            try:
                with self._cv:
                    while self._job is not None:
                        self._cv.wait()
                return interrupted
            except KeyboardInterrupt:  # the sink finishes its rows first
                interrupted = True

    def drain(self) -> None:
        """Wait for the delivery in flight; raise what a sink raised in it, then a held SIGINT."""
        interrupted = self._wait()
        err, self._error = self._error, None
        if err is not None:
            raise err
        if interrupted:
            raise KeyboardInterrupt

    def close(self) -> None:
        """Wait for the delivery in flight and end the thread, dropping a delivery's error (a
        safety net on an exit that is already raising); a SIGINT while waiting is raised after."""
        interrupted = self._wait()
        with self._cv:
            self._closed = True
            self._cv.notify_all()
        t, self._thread = self._thread, None
        while t is not None and t.is_alive():
            try:
                t.join()
            except KeyboardInterrupt:
                interrupted = True
        self._error = None
        if interrupted:
            raise KeyboardInterrupt
