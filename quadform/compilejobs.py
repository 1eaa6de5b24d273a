"""A first run's compile shared with a helper process (issue 14: the cold start).

A run whose cache misses compiles its loop (``quadform.compiled``) and the trampolines of its
kernels (``quadform.kernelcache``) one after another: Section IV-A ~6 s of numba, IV-B ~10 s,
on one core of two. ``compile_all`` forks one helper process that compiles some of them into
the same disk cache while this process compiles the others, then loads the helper's from that
cache. Forked once numba's typing and lowering registries are set up (``_ready``), the helper
starts at once, with this process's modules, kernels and generated loop: nothing is imported
or pickled again.

Who compiles what: each job has a weight, the size of the source numba compiles for it (the
kernel and every Python function it calls, ``kernelcache.reachable``; the loop: its generated
source). Both processes take the jobs from the heaviest down (longest first), each claiming
the next one not yet claimed by creating its file in a private folder (``O_EXCL``): each is
compiled once, and whichever is free takes the next. This process then waits for the jobs the
helper claimed; one the helper did not finish (it failed, crashed or ran past
``HELPER_TIMEOUT``) it compiles itself. What runs is the same machine code either way: numba's
cache entry of the very source and types.

When: a cold run with at least two jobs and ``MIN_WEIGHT`` to share, on Linux (``os.fork``) with
two usable cores or more, unless ``QUADFORM_COMPILE_HELPER=0`` (a sweep's workers, which compile
side by side already, set it).
"""
from __future__ import annotations

import os
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from . import kernelcache
from .lifeline import die_with_parent

#: the environment variable that disables the helper ("0")
ENV = "QUADFORM_COMPILE_HELPER"
#: the least weight (characters of source; numba compiles ~5000 a second here) of half the jobs
#: for the helper to be started
MIN_WEIGHT = 2000
#: how long this process waits for the helper's jobs after its own before compiling them itself
HELPER_TIMEOUT = 600.0
#: what the last cold run did (tests and benchmarks): jobs, who compiled which, seconds
last: dict[str, Any] = {}


@dataclass
class Job:
    """One thing to compile: a trampoline (``call``: kernel, layout, argument types, parameter type)
    or, with ``call`` None, the loop."""

    index: int
    weight: int
    call: tuple[Callable, str, tuple, Any] | None


def enabled() -> bool:
    """Whether a helper may be started here (``ENV``, ``os.fork`` on Linux, usable cores)."""
    if os.environ.get(ENV, "1") == "0" or not sys.platform.startswith("linux") or not hasattr(os, "fork"):
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return cores >= 2


def disable() -> None:
    """No helper in this process and its children (a sweep's workers)."""
    os.environ[ENV] = "0"


def compile_all(calls: Sequence[tuple[Callable, str, tuple, Any]], loop: Callable[[], None] | None,
                loop_weight: int, prepare: Callable[[], None]) -> list[int]:
    """The addresses of the trampolines of ``calls`` (kernel, layout, argument types, parameter
    type), loaded or compiled, with ``loop`` (the loop's compile, or None if it is loaded) run
    among the jobs; with a helper process where that is worth it (module docstring). ``loop``
    is run here in any case: after the helper compiled it, it loads numba's cache entry."""
    tramps = [kernelcache.trampoline(fn, layout, ptype) for fn, layout, _, ptype in calls]
    addrs: list[int | None] = [kernelcache.cached_address(t, tys) for t, (_, _, tys, _) in zip(tramps, calls)]
    jobs = [Job(i, kernelcache.weight(calls[i][0]), calls[i]) for i, a in enumerate(addrs) if a is None]
    if loop is not None:
        jobs.append(Job(-1, loop_weight, None))
    jobs.sort(key=lambda j: -j.weight)  # the longest first

    def run(job: Job) -> None:
        if job.call is None:
            loop()  # type: ignore[misc]
        else:
            addrs[job.index] = kernelcache.address(tramps[job.index], job.call[2], prepare)

    last.clear()
    t0 = time.perf_counter()
    worth = len(jobs) >= 2 and sum(j.weight for j in jobs) / 2 >= MIN_WEIGHT and enabled()
    helper = _Helper.fork(jobs, run, prepare) if worth else None
    mine: set[int] = set()
    theirs: set[int] = set()
    try:
        for job in jobs:
            if helper is None or helper.claim(job.index):
                mine.add(job.index)
                run(job)
        t_own = time.perf_counter() - t0
        if helper is not None:
            theirs = helper.finish(mine)
    finally:
        if helper is not None:
            helper.close()
    for job in jobs:  # the helper's: loaded from the cache (compiled here if it did not finish them)
        if job.index not in mine:
            if job.call is None:
                loop()  # type: ignore[misc]
            else:
                addrs[job.index] = kernelcache.address(tramps[job.index], job.call[2], prepare,
                                                       compiled_elsewhere=job.index in theirs)
    if helper is not None:
        names = {j.index: kernelcache.label(j.call[0], j.call[1]) if j.call else "loop" for j in jobs}
        last.update(helper=sorted(names[i] for i in theirs), here=sorted(names[i] for i in mine),
                    seconds=time.perf_counter() - t0, own_seconds=t_own,
                    helper_seconds={names[i]: s for i, s in helper.seconds.items()}, helper_log=helper.log)
    return [int(a) for a in addrs]  # type: ignore[arg-type]


class _Helper:
    """The forked helper process and the claim folder shared with it."""

    def __init__(self, pid: int, folder: str, jobs: list[Job]) -> None:
        self.pid, self.folder, self.jobs = pid, folder, jobs
        self.log: list[str] = []
        self.seconds: dict[int, float] = {}  # of each job the helper finished
        self.exited = False

    @classmethod
    def fork(cls, jobs: list[Job], run: Callable[[Job], None], prepare: Callable[[], None]) -> _Helper | None:
        """The helper, forked (None if that fails): it claims and runs jobs until none is left."""
        try:
            _ready(prepare)
        except Exception:  # noqa: BLE001 - numba's set-up fails here as it will in the compile: no helper
            return None
        import warnings

        from numba.core.compiler_lock import global_compiler_lock

        folder = tempfile.mkdtemp(prefix="quadform-claims-")
        for stream in (sys.stdout, sys.stderr):  # nothing buffered twice
            try:
                stream.flush()
            except (AttributeError, OSError, ValueError):
                pass
        try:
            out = os.open(os.path.join(folder, "stdout"), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
            err = os.open(os.path.join(folder, "stderr"), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
            parent = os.getpid()
            # held across the fork: no other thread of this process holds them in the helper
            with global_compiler_lock, kernelcache._lock, warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # Python >= 3.12 on a threaded fork
                pid = os.fork()
        except OSError:
            shutil.rmtree(folder, ignore_errors=True)
            return None
        if pid == 0:  # the helper
            code = 1
            try:
                os.dup2(out, 1)  # its output in the folder, not in this process's terminal or pipes
                os.dup2(err, 2)
                signal.signal(signal.SIGINT, signal.SIG_DFL)
                die_with_parent(parent)
                for job in jobs:
                    if _claim(folder, job.index):
                        t = time.perf_counter()
                        run(job)
                        os.write(1, f"{job.index} {time.perf_counter() - t:.3f}\n".encode())
                code = 0
            except BaseException:  # noqa: BLE001 - whatever it is, the run compiles the job itself
                import traceback

                os.write(2, traceback.format_exc().encode(errors="replace"))
            finally:
                os._exit(code)  # no atexit handlers, no flushing of the parent's buffers
        os.close(out)
        os.close(err)
        return cls(pid, folder, jobs)

    def claim(self, index: int) -> bool:
        return _claim(self.folder, index)

    def finish(self, mine: set[int]) -> set[int]:
        """Wait for the jobs the helper claimed (all are claimed by now); the ones it finished."""
        claimed = {j.index for j in self.jobs if j.index not in mine}
        if not claimed:
            if err := self._read("stderr"):
                self.log.append(err[-2000:])
            return set()
        deadline = time.monotonic() + HELPER_TIMEOUT
        while not self._exited():
            if time.monotonic() > deadline:
                self.log.append(f"the helper ran past {HELPER_TIMEOUT:.0f} s and was stopped")
                break
            time.sleep(0.002)
        done = set()
        for line in self._read("stdout").splitlines():
            try:
                index, seconds = line.split()
                done.add(int(index))
                self.seconds[int(index)] = float(seconds)
            except ValueError:
                continue
        if err := self._read("stderr"):
            self.log.append(err[-2000:])
        return done & claimed

    def _exited(self) -> bool:
        if not self.exited:
            try:
                self.exited = os.waitpid(self.pid, os.WNOHANG)[0] != 0
            except ChildProcessError:
                self.exited = True
        return self.exited

    def _read(self, name: str) -> str:
        try:
            return (Path(self.folder) / name).read_bytes().decode(errors="replace").strip()
        except OSError:
            return ""

    def close(self) -> None:
        if not self._exited():
            try:
                os.kill(self.pid, signal.SIGKILL)
                os.waitpid(self.pid, 0)
            except (ProcessLookupError, ChildProcessError):
                pass
            self.exited = True
        shutil.rmtree(self.folder, ignore_errors=True)


def _ready(prepare: Callable[[], None]) -> None:
    """What every compile needs set up once per process, before the fork (the helper inherits
    it): the kernels' helpers registered, numba's typing and lowering registries installed
    (``BaseContext.refresh``, what numba's compiler does first; ~0.3 s in a new process)."""
    from numba.core.registry import cpu_target

    prepare()
    cpu_target.target_context.refresh()


def _claim(folder: str, index: int) -> bool:
    """Claim job ``index`` in ``folder``: True for the one process that creates its file."""
    try:
        os.close(os.open(os.path.join(folder, f"{index}.claim"), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        return False
