"""A first run's compile shared with a helper process (issue 14: the cold start).

A run whose cache misses compiles its loop (``quadform.compiled``) and the trampolines of its
kernels (``quadform.kernelcache``) one after another: Section IV-A ~7 s of numba, IV-B ~11 s,
on one core of two. ``compile_all`` starts one helper process (``python -m
quadform.compilejobs``) that compiles trampolines into the same disk cache while this process
compiles the loop and the rest, then loads what the helper compiled from that cache.

Who compiles what: each job has a weight, the size of the source numba compiles for it (the
kernel and every Python function it calls, ``kernelcache.reachable``; the loop: its generated
source). The helper takes the trampolines from the heaviest down, this process the loop first
and then the trampolines from the lightest up, so that they meet in the middle whatever the
weights are worth. A job is claimed by creating its file in a private folder (``O_EXCL``):
each is compiled once. This process then waits for the jobs the helper claimed; one the helper
did not finish (it failed, crashed or ran past ``HELPER_TIMEOUT``) it compiles itself. What runs
is the same machine code either way: numba's cache entry of the very source and types.

When: a cold run with at least two jobs whose helper's share would weigh ``MIN_WEIGHT`` or more,
on a machine with two usable cores or more, unless ``QUADFORM_COMPILE_HELPER=0`` (a sweep's
workers, which compile side by side already, set it). A kernel whose module the helper cannot
import by name, or whose types do not pickle, stays with this process.
"""
from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from . import kernelcache

#: the environment variable that disables the helper ("0")
ENV = "QUADFORM_COMPILE_HELPER"
#: the least weight (characters of source; numba compiles ~5000 a second here) of the helper's
#: share (half the jobs' weight at most) for it to be started: its own start-up is ~0.6 s
MIN_WEIGHT = 4000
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
    spec: tuple | None = None  # what the helper needs (module, qualname, file, layout, ptype, argtys), if it can


def enabled() -> bool:
    """Whether a helper may be started here (``ENV``, usable cores)."""
    if os.environ.get(ENV, "1") == "0":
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
    among this process's jobs; with a helper process where that is worth it (module docstring)."""
    tramps = [kernelcache.trampoline(fn, layout, ptype) for fn, layout, _, ptype in calls]
    addrs: list[int | None] = [kernelcache.cached_address(t, tys) for t, (_, _, tys, _) in zip(tramps, calls)]
    jobs = [Job(i, kernelcache.weight(calls[i][0]), calls[i]) for i, a in enumerate(addrs) if a is None]
    if loop is not None:
        jobs.append(Job(-1, loop_weight, None))
    last.clear()
    helper = _Helper.start(jobs) if len(jobs) >= 2 and enabled() else None
    mine: set[int] = set()
    t0 = time.perf_counter()
    try:
        order = sorted(jobs, key=lambda j: (j.call is not None, j.weight))  # the loop, then the lightest first
        for job in order:
            if helper is None or helper.claim(job.index):
                mine.add(job.index)
                if job.call is None:
                    loop()  # type: ignore[misc]
                else:
                    addrs[job.index] = kernelcache.address(tramps[job.index], job.call[2], prepare)
        t_own = time.perf_counter() - t0
        theirs = helper.finish(mine) if helper is not None else set()
    finally:
        if helper is not None:
            helper.close()
    for i, a in enumerate(addrs):
        if a is None:  # the helper's (loaded from the cache; compiled here if it did not finish)
            addrs[i] = kernelcache.address(tramps[i], calls[i][2], prepare, compiled_elsewhere=i in theirs)
    if helper is not None:
        names = {j.index: kernelcache.label(j.call[0], j.call[1]) if j.call else "loop" for j in jobs}
        last.update(helper=sorted(names[i] for i in theirs), here=sorted(names[i] for i in mine),
                    seconds=time.perf_counter() - t0, own_seconds=t_own, helper_seconds=helper.seconds,
                    helper_log=helper.log)
    return [int(a) for a in addrs]  # type: ignore[arg-type]


class _Helper:
    """The helper process and the claim folder shared with it."""

    def __init__(self, proc: subprocess.Popen, folder: str, jobs: list[Job]) -> None:
        self.proc, self.folder, self.jobs = proc, folder, jobs
        self.log: list[str] = []
        self.seconds: dict[int, float] = {}  # of each job the helper finished

    @classmethod
    def start(cls, jobs: list[Job]) -> _Helper | None:
        for job in jobs:
            job.spec = _spec(job)
        share = sorted((j for j in jobs if j.spec is not None), key=lambda j: -j.weight)
        if min(sum(j.weight for j in share), sum(j.weight for j in jobs) / 2) < MIN_WEIGHT:
            return None
        from .compiled import cache_dir

        folder = tempfile.mkdtemp(prefix="quadform-claims-")
        order = [(j.index, *j.spec) for j in share]  # type: ignore[misc]
        try:
            payload = pickle.dumps({"claims": folder, "path": list(sys.path), "jobs": order}, protocol=pickle.HIGHEST_PROTOCOL)
            here = str(Path(__file__).resolve().parent.parent)  # this quadform first, however it was found
            env = {**os.environ, "QUADFORM_CACHE": str(cache_dir()), ENV: "0",
                   "PYTHONPATH": os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)}
            # its output in files: never a full pipe
            with open(os.path.join(folder, "stdout"), "wb") as out, open(os.path.join(folder, "stderr"), "wb") as err:
                proc = subprocess.Popen([sys.executable, "-m", "quadform.compilejobs"], stdin=subprocess.PIPE,
                                        stdout=out, stderr=err, env=env)
            assert proc.stdin is not None
            proc.stdin.write(payload)
            proc.stdin.close()
        except (OSError, pickle.PicklingError, TypeError, AttributeError, ValueError):
            if "proc" in locals():
                proc.kill()
                proc.wait()
            shutil.rmtree(folder, ignore_errors=True)
            return None
        return cls(proc, folder, jobs)

    def claim(self, index: int) -> bool:
        return _claim(self.folder, index)

    def finish(self, mine: set[int]) -> set[int]:
        """Wait for the jobs the helper claimed (all are claimed by now); the ones it finished."""
        claimed = {j.index for j in self.jobs if j.index not in mine}
        if not claimed:
            return set()
        try:
            self.proc.wait(timeout=HELPER_TIMEOUT)
        except subprocess.TimeoutExpired:
            self.log.append(f"the helper ran past {HELPER_TIMEOUT:.0f} s and was stopped")
        done = set()
        for line in self._read("stdout").splitlines():
            try:
                row = json.loads(line)
                done.add(int(row["done"]))
                self.seconds[int(row["done"])] = float(row["seconds"])
            except (ValueError, KeyError, TypeError):
                continue
        if err := self._read("stderr"):
            self.log.append(err[-2000:])
        return done & claimed

    def _read(self, name: str) -> str:
        try:
            return (Path(self.folder) / name).read_bytes().decode(errors="replace").strip()
        except OSError:
            return ""

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()
        shutil.rmtree(self.folder, ignore_errors=True)


def _claim(folder: str, index: int) -> bool:
    """Claim job ``index`` in ``folder``: True for the one process that creates its file."""
    try:
        os.close(os.open(os.path.join(folder, f"{index}.claim"), os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        return False


def _spec(job: Job) -> tuple | None:
    """What the helper needs to compile ``job`` (a trampoline whose kernel it can import by name and
    whose types pickle), or None."""
    if job.call is None:
        return None
    fn, layout, argtys, ptype = job.call
    origin = kernelcache.source_file(fn)
    if origin is None or _found_by_name(fn.__module__) != origin:
        return None
    try:
        pickle.loads(pickle.dumps((ptype, argtys)))
    except Exception:  # noqa: BLE001 - e.g. a type of a class that pickle cannot name
        return None
    return (fn.__module__, fn.__qualname__, origin, layout, ptype, tuple(argtys))


def _found_by_name(name: str) -> str | None:
    """The file ``import name`` would load from ``sys.path`` (its package's ``__path__``), without
    importing it: a module loaded from a file by path (a user's block file) is not found."""
    from importlib.machinery import PathFinder

    package, _, _ = name.rpartition(".")
    try:
        where = sys.path if not package else list(getattr(sys.modules.get(package), "__path__", None) or [])
        spec = PathFinder.find_spec(name, where) if where else None
    except (ImportError, ValueError, AttributeError):
        return None
    return spec.origin if spec is not None else None


def _serve(request: dict) -> None:
    """The helper: claim and compile jobs from the heaviest down, one JSON line per finished job."""
    from .compiled import _prepare_compile

    _die_with_parent()
    sys.path[:] = request["path"]
    import importlib

    runnable = []
    for index, module, qualname, origin, layout, ptype, argtys in request["jobs"]:
        try:  # before any claim: a kernel this process cannot find stays with the parent
            fn: Any = importlib.import_module(module)
            for part in qualname.split("."):
                fn = getattr(fn, part)
        except Exception as e:  # noqa: BLE001
            print(f"{module}.{qualname}: not importable here ({type(e).__name__}: {e})", file=sys.stderr)
            continue
        if kernelcache.source_file(fn) != origin:
            print(f"{module}.{qualname}: another file here ({kernelcache.source_file(fn)}, not {origin})", file=sys.stderr)
            continue
        runnable.append((index, fn, layout, ptype, argtys))
    for index, fn, layout, ptype, argtys in runnable:
        if not _claim(request["claims"], index):
            continue
        t = time.perf_counter()
        kernelcache.address(kernelcache.trampoline(fn, layout, ptype), argtys, _prepare_compile)
        print(json.dumps({"done": index, "seconds": round(time.perf_counter() - t, 3)}), flush=True)


def _die_with_parent() -> None:
    """End this process when its parent ends (Linux: PR_SET_PDEATHSIG)."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass


if __name__ == "__main__":
    _serve(pickle.loads(sys.stdin.buffer.read()))
