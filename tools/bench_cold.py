"""Cold start from a checkout, as it is and with one setting changed (issue 14).

    python tools/bench_cold.py [--repeats 3] [--variant QUADFORM_COMPILE_HELPER=0]

Each round runs, in new processes with an empty cache and nothing shipped, Section IV-A, then
IV-B with IV-A's kernels cached (a new diagram of known block types), then IV-B alone -- once
as it is and once with the environment variable of ``--variant`` set: by default without the
compile helper (``QUADFORM_COMPILE_HELPER=0``, ``quadform.compilejobs``); e.g.
``QUADFORM_TYPING_MEMO=0`` without the typing memo (``quadform.typingmemo``). The two are
interleaved so that the machine's changes of speed fall on both. Medians and minima of the
wall times (import and run included), and the split of the last cold IV-A with the helper:
which jobs each process compiled and how long each took. No assertions: a measurement only.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from quadform import compilejobs  # noqa: E402
from quadform.kernelcache import SHIPPED_ENV  # noqa: E402

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import quadform
from quadform import compilejobs
r = quadform.run(sys.argv[1])
print(json.dumps({"seconds": time.perf_counter() - t0, "engine": r.meta["engine"], "last": compilejobs.last}))
"""


def cold(name: str, cache: str, variant: dict[str, str]) -> dict:
    env = {**os.environ, "QUADFORM_CACHE": cache, SHIPPED_ENV: "", "PYTHONPATH": str(ROOT), **variant}
    out = subprocess.run([sys.executable, "-c", CHILD, name], env=env, capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["engine"] == "compiled", got
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--variant", default=f"{compilejobs.ENV}=0", help="NAME=VALUE set for the other side")
    args = ap.parse_args()
    name, sep, value = args.variant.partition("=")
    if not name or not sep:
        ap.error(f"--variant: expected NAME=VALUE, got {args.variant!r}")
    cases = ("IV-A cold", "IV-B after IV-A", "IV-B cold")
    times: dict[tuple[str, bool], list[float]] = {(c, as_is): [] for c in cases for as_is in (True, False)}
    split = {}
    for _ in range(args.repeats):
        for as_is in (True, False):
            env = {} if as_is else {name: value}
            with tempfile.TemporaryDirectory() as empty:
                a = cold("paper_iv_a", empty, env)
                times["IV-A cold", as_is].append(a["seconds"])
                times["IV-B after IV-A", as_is].append(cold("paper_iv_b", empty, env)["seconds"])
                if as_is:
                    split = a["last"]
            with tempfile.TemporaryDirectory() as empty:
                times["IV-B cold", as_is].append(cold("paper_iv_b", empty, env)["seconds"])
    print(f"# cold starts from a checkout (empty cache, nothing shipped), {args.repeats} interleaved rounds, "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'case':<18} {'as is: median':>15} {'min':>6} {args.variant + ': median':>26} {'min':>6} {'ratio':>6}")
    for c in cases:
        on, off = times[c, True], times[c, False]
        print(f"{c:<18} {statistics.median(on):>13.2f} s {min(on):>6.2f} {statistics.median(off):>24.2f} s "
              f"{min(off):>6.2f} {statistics.median(on) / statistics.median(off):>6.2f}")
    if split:
        print("\n# the last cold IV-A as it is: who compiled what (the helper's split)")
        print(f"this process: {', '.join(split['here'])} ({split['own_seconds']:.2f} s of its own jobs)")
        secs = ", ".join(f"{job} {s:.2f} s" for job, s in split["helper_seconds"].items())
        print(f"the helper:   {secs}; all jobs done after {split['seconds']:.2f} s")


if __name__ == "__main__":
    main()
