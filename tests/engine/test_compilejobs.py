"""A cold run's compile shared with a forked helper process (issue 14, cold start; ``quadform.compilejobs``).

Each job (the loop, each trampoline the cache misses) is compiled once, by the run's process or
the helper; what the helper compiled is a real cache entry (a next process loads it) and the run
gets the bits of a run compiled without the helper. A helper that does not finish in time is
stopped and its jobs compiled by the run; a sweep's workers start no helper. No timing
assertions (tools/bench.py and tools/bench_cold.py time the cold start)."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

import quadform
from quadform import compilejobs
from quadform.sweep.pool import WorkerPool
from tests.support.paths import ROOT

#: a cheap shipped scenario with enough to compile for the helper (the loop, RB-SMC, ...)
NAME, STOP = "paper_iv_a_rbsmc", "time.stop=0.2"

CHILD = """
import json, os, signal, sys, time
import quadform
from quadform import compilejobs, kernelcache
compilejobs.HELPER_TIMEOUT = float(sys.argv[2])
if sys.argv[4] == "hang":  # the helper freezes (SIGSTOP) in the middle of the first job it claims
    claim = compilejobs._Helper.claim
    def frozen(self, index):
        if not getattr(self, "stopped", False):
            deadline = time.monotonic() + 120
            while not os.listdir(self.folder) or not any(f.endswith(".claim") for f in os.listdir(self.folder)):
                assert time.monotonic() < deadline, "the helper claimed nothing"
                time.sleep(0.005)
            os.kill(self.pid, signal.SIGSTOP)
            self.stopped = True
        return claim(self, index)
    compilejobs._Helper.claim = frozen
res = quadform.run(sys.argv[1], [sys.argv[3]])
print(json.dumps({"engine": res.meta["engine"], "data": res.data[-1].tolist(), "last": compilejobs.last,
                  **kernelcache.stats}))
"""


def child(cache, helper: bool = True, timeout: float = compilejobs.HELPER_TIMEOUT, how: str = "run") -> dict:
    env = {**os.environ, "QUADFORM_CACHE": str(cache), compilejobs.ENV: "1" if helper else "0", "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", CHILD, NAME, str(timeout), STOP, how], capture_output=True, text=True,
                         check=True, cwd=ROOT, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_cold_run_compiles_each_job_once_with_a_helper_and_gets_the_same_bits(tmp_path):
    shared = child(tmp_path / "a")
    alone = child(tmp_path / "b", helper=False)
    last = shared["last"]
    assert shared["engine"] == alone["engine"] == "compiled"
    assert last["helper"] and last["here"] and not set(last["helper"]) & set(last["here"])
    assert sorted([*last["helper"], *last["here"]]) == sorted([*alone["compiled_names"], "loop"])
    assert shared["helper"] == len(set(last["helper"]) - {"loop"}) and shared["compiled"] == alone["compiled"]
    assert alone["last"] == {} and alone["helper"] == 0
    assert np.array_equal(shared["data"], alone["data"])
    assert np.array_equal(shared["data"], quadform.run(NAME, [STOP]).data[-1])
    again = child(tmp_path / "a")  # what the helper compiled is in the cache: nothing compiles
    assert again["compiled"] == 0 and again["loaded"] == alone["compiled"] and again["last"] == {}
    assert np.array_equal(again["data"], shared["data"])


def test_a_helper_that_hangs_is_stopped_and_its_job_compiled_here(tmp_path):
    got = child(tmp_path / "a", timeout=0.5, how="hang")
    last = got["last"]
    assert last["helper"] == [] and got["helper"] == 0  # it finished nothing
    assert "ran past" in " ".join(last["helper_log"])
    alone = child(tmp_path / "b", helper=False)
    assert sorted(got["compiled_names"]) == sorted(alone["compiled_names"])  # the helper's job, compiled here
    assert got["engine"] == "compiled" and np.array_equal(got["data"], alone["data"])


def _helper_setting() -> str | None:
    return os.environ.get(compilejobs.ENV)


def test_a_sweeps_workers_start_no_helper():
    pool = WorkerPool(1, _helper_setting)
    try:
        (got,) = [result for _, result, _ in pool.results([()])]
    finally:
        pool.close()
    assert got == "0"
