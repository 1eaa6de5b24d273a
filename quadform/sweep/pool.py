"""Local worker processes for sweeps, one task in flight per process.

The parent hands each task to one idle worker over that worker's own pipe, so it always knows
which task a process holds: when a process dies (a crashing FMU, ``os._exit`` in a block) only
its task fails -- with ``worker died (signal SIGSEGV)`` or ``worker died (exit code 3)`` -- and
a fresh process takes its place for the remaining tasks. Tasks are pulled from an iterator only
when a worker is about to need them (up to one per worker generated ahead, while the workers
run), so an unbounded stream of tasks starts at once.

No worker outlives the sweep: on Linux every worker asks the kernel to kill it when its parent
dies (``prctl(PR_SET_PDEATHSIG, SIGKILL)``, which works even while the worker is stuck in C
code); elsewhere, and as a fallback, a watchdog thread ends the worker once its parent process
is gone. The parent kills its workers on any exit from ``WorkerPool.results`` (end, error,
Ctrl-C). Workers ignore SIGINT: Ctrl-C stops the parent, which stops them. A Ctrl-C waits while
the parent starts a worker or stops them (``held_interrupts``): a worker it has not recorded, or
did not stop, would keep the parent's exit waiting for it.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from .. import compilejobs
from ..lifeline import die_with_parent
from .errors import SweepRunError
from .interrupts import held_interrupts


@dataclass
class _Worker:
    proc: Any  # multiprocessing.Process
    conn: Connection
    task: Any = None  # the task it holds, None when idle


def death_reason(exitcode: int | None) -> str:
    """``worker died (signal SIGSEGV)`` / ``worker died (exit code 3)`` from a process's exit code."""
    if exitcode is None:
        return "worker died"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = str(-exitcode)
        return f"worker died (signal {name})"
    return f"worker died (exit code {exitcode})"


class WorkerPool:
    """``n`` processes that each run ``fn(*task)``, one task at a time (see the module docstring)."""

    def __init__(self, n: int, fn: Callable[..., Any]):
        self.n, self.fn = max(1, n), fn
        self.ctx = multiprocessing.get_context()
        self.workers: list[_Worker] = []
        self._idle_deaths = 0

    def results(self, tasks: Iterable[Any]) -> Iterator[tuple[Any, Any, str | None]]:
        """Yield ``(task, result, None)`` per task run, or ``(task, None, reason)`` when its worker died.

        The workers are stopped when the iteration ends, fails or is closed.
        """
        source = iter(tasks)
        ready: deque = deque()
        exhausted = False

        def take() -> Any:
            nonlocal exhausted
            if ready:
                return ready.popleft()
            if not exhausted:
                try:
                    return next(source)
                except StopIteration:
                    exhausted = True
            return None

        try:
            while True:
                while True:  # a task to every idle worker, spawning workers up to n
                    idle = next((w for w in self.workers if w.task is None), None)
                    if idle is None and len(self.workers) >= self.n:
                        break
                    task = take()
                    if task is None:
                        break
                    if idle is None:
                        idle = self._spawn()
                    self._send(idle, task, ready)
                busy = [w for w in self.workers if w.task is not None]
                if not busy:
                    return  # no task left
                waitables = [x for w in busy for x in (w.conn, w.proc.sentinel)]
                while len(ready) < self.n and not exhausted and not wait(waitables, timeout=0):
                    try:  # generate the next tasks while the workers run
                        ready.append(next(source))
                    except StopIteration:
                        exhausted = True
                signalled = set(wait(waitables))
                for w in busy:
                    if w.conn in signalled or w.proc.sentinel in signalled:
                        yield from self._collect(w)
        finally:
            self.close()

    def _collect(self, w: _Worker) -> Iterator[tuple[Any, Any, str | None]]:
        """The result of the task ``w`` holds, or its death."""
        task = w.task
        try:
            if w.conn.poll():
                result = w.conn.recv()
                w.task = None
                self._idle_deaths = 0
                if not w.proc.is_alive():  # it sent its result, then died: the next task goes to a new one
                    self._drop(w)
                yield task, result, None
                return
        except (EOFError, OSError):
            pass  # the pipe closed: the process is ending
        self._drop(w)
        yield task, None, death_reason(w.proc.exitcode)

    def _send(self, w: _Worker, task: Any, ready: deque) -> None:
        try:
            w.conn.send(task)
            w.task = task
        except (BrokenPipeError, OSError):  # it died while idle: the task waits for its successor
            ready.appendleft(task)
            self._drop(w)
            self._idle_deaths += 1
            if self._idle_deaths > 3 * self.n:
                raise SweepRunError(f"the sweep's worker processes exit before they run a case ({death_reason(w.proc.exitcode)})") from None

    def _drop(self, w: _Worker) -> None:
        w.proc.join(timeout=5)
        if w.proc.is_alive():  # its pipe broke but it lives on: not usable
            w.proc.kill()
            w.proc.join()
        w.conn.close()
        self.workers.remove(w)

    def _spawn(self) -> _Worker:
        """Start a worker and add it to ``workers`` (Ctrl-C is held back while forking, then raised)."""
        parent, child = self.ctx.Pipe(duplex=True)
        proc = self.ctx.Process(target=_serve, args=(child, self.fn, os.getpid()), name="quadform-sweep-worker")
        with held_interrupts():  # the process is in ``workers`` before a Ctrl-C can stop the parent
            mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT}) if hasattr(signal, "pthread_sigmask") else None
            try:  # the child starts with SIGINT blocked, until it ignores it
                proc.start()
                w = _Worker(proc, parent)
                self.workers.append(w)
            finally:
                child.close()
                if mask is not None:
                    signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        return w

    def close(self) -> None:
        """Stop every worker: idle ones are asked to exit, busy ones are killed (a Ctrl-C waits for it)."""
        with held_interrupts():
            self._stop_all()

    def _stop_all(self) -> None:
        for w in self.workers:
            try:
                if w.task is None:
                    w.conn.send(None)
            except OSError:
                pass
        deadline = time.monotonic() + 2.0
        for w in self.workers:
            if w.task is not None:
                w.proc.kill()
            w.proc.join(timeout=max(0.0, deadline - time.monotonic()))
            if w.proc.is_alive():
                w.proc.kill()
                w.proc.join()
            w.conn.close()
        self.workers = []


def _serve(conn: Connection, fn: Callable[..., Any], parent: int) -> None:
    """A worker's loop: receive a task, send back ``fn(*task)``; ``None`` or a closed pipe ends it."""
    die_with_parent(parent)
    compilejobs.disable()  # the workers compile side by side already: no helper process each
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # blocked by the parent while it forked
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(fn(*task))
