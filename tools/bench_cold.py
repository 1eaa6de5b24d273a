"""Cold start from a checkout with and without the compile helper (issue 14; ``quadform.compilejobs``).

    python tools/bench_cold.py [--repeats 3]

Each round runs, in new processes with an empty cache and nothing shipped, Section IV-A, then
IV-B with IV-A's kernels cached (a new diagram of known block types), then IV-B alone -- once
with the helper process (the default) and once without (``QUADFORM_COMPILE_HELPER=0``), the two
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


def cold(name: str, cache: str, helper: bool) -> dict:
    env = {**os.environ, "QUADFORM_CACHE": cache, SHIPPED_ENV: "", compilejobs.ENV: "1" if helper else "0",
           "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", CHILD, name], env=env, capture_output=True, text=True, check=True)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["engine"] == "compiled", got
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cases = ("IV-A cold", "IV-B after IV-A", "IV-B cold")
    times: dict[tuple[str, bool], list[float]] = {(c, h): [] for c in cases for h in (True, False)}
    split = {}
    for _ in range(args.repeats):
        for helper in (True, False):
            with tempfile.TemporaryDirectory() as empty:
                a = cold("paper_iv_a", empty, helper)
                times["IV-A cold", helper].append(a["seconds"])
                times["IV-B after IV-A", helper].append(cold("paper_iv_b", empty, helper)["seconds"])
                if helper:
                    split = a["last"]
            with tempfile.TemporaryDirectory() as empty:
                times["IV-B cold", helper].append(cold("paper_iv_b", empty, helper)["seconds"])
    print(f"# cold starts from a checkout (empty cache, nothing shipped), {args.repeats} interleaved rounds, "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"{'case':<18} {'helper: median':>15} {'min':>6} {'one process: median':>20} {'min':>6} {'ratio':>6}")
    for c in cases:
        on, off = times[c, True], times[c, False]
        print(f"{c:<18} {statistics.median(on):>13.2f} s {min(on):>6.2f} {statistics.median(off):>18.2f} s "
              f"{min(off):>6.2f} {statistics.median(on) / statistics.median(off):>6.2f}")
    if split:
        print("\n# the last cold IV-A with the helper: who compiled what")
        print(f"this process: {', '.join(split['here'])} ({split['own_seconds']:.2f} s of its own jobs)")
        secs = ", ".join(f"{name} {s:.2f} s" for name, s in split["helper_seconds"].items())
        print(f"the helper:   {secs}; all jobs done after {split['seconds']:.2f} s")


if __name__ == "__main__":
    main()
