"""Start-up cost of a fresh process with a warm cache (issue 14): ``quadform run paper_iv_a``.

    python tools/bench_startup.py [--repeats 5] [--scenario paper_iv_a] [--no-image] [--against CHECKOUT]

1. Whole commands, each in ``--repeats`` fresh processes (medians of wall and CPU time, the CPU
   time being the one less disturbed by other load on the machine): ``python -c pass`` (the
   interpreter alone), ``import quadform``, ``quadform run SCENARIO --quiet``.
2. Where the time of ``quadform run`` goes: a fresh process that runs the verb's steps one by
   one and times each (medians over the repeats); *exit* is the interpreter's shutdown, the
   rest of the parent's wall time after the child's last mark.

``--no-image`` times the commands of 1 also with ``QUADFORM_RUN_IMAGE=0`` (numba imported, its
cache loaded: ``quadform.runimage``), interleaved. ``--against CHECKOUT`` times the commands of 1
also with another source checkout's ``quadform`` first on ``PYTHONPATH`` (e.g. ``git worktree add
/tmp/base <commit>``), interleaved with this one's, for a before/after. The cache (``$QUADFORM_CACHE``) is warmed by one run first.

Bytecode: these machines set ``PYTHONDONTWRITEBYTECODE``, so a checkout without ``__pycache__``
compiles its modules from source in every process, which an installed package does not (pip
compiles them at install). The processes here run without it, so the warm-up run writes the
checkout's bytecode as an install has it (``--bytecode env`` keeps the environment as it is).
No assertions: a measurement only.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

#: the child: the steps of ``quadform run SCENARIO --quiet`` (quadform/cli/run.py), timed
CHILD = r"""
import sys, time, json
marks = [("start", time.perf_counter(), time.process_time())]
def mark(name):
    marks.append((name, time.perf_counter(), time.process_time()))
from quadform import cli; mark("import quadform.cli")
cli.before_start()  # as quadform.cli.main does, before numpy is loaded
import numpy; mark("import numpy")
argv = ["run", sys.argv[1], "--quiet"]; args = cli.build_parser(argv).parse_args(argv); mark("argument parser (verbs)")
from quadform.scenario import load_scenario, summarize
sc = load_scenario(args.scenario); cli.started(); mark("load scenario (YAML, plugins, blocks)")  # as the run verb
from quadform import compiled, runimage
init, loop = compiled.CompiledRun.__init__, compiled.CompiledRun.run
def timed_init(self, sim):
    mark("run: before the compiled run"); init(self, sim)
    mark("compiled function (run image)" if self.image else "compiled function (numba: import, cache load)")
def timed_loop(self, *a):
    mark("run: sinks opened"); loop(self, *a); mark("run: the compiled loop")
compiled.CompiledRun.__init__, compiled.CompiledRun.run = timed_init, timed_loop
res = sc.simulator().run(sc.meta, summarize=summarize(sc)); mark("result, summary")
print(json.dumps({"marks": marks, "engine": res.meta["engine"], "numba": "numba" in sys.modules,
                  "image": runimage.stats["loaded"]}))
cli.exit_now(0)  # as quadform.cli.main ends the command line
"""


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """(wall s, CPU s of the child, stdout) of one fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out


def quadform_command() -> list[str]:
    exe = os.path.join(os.path.dirname(sys.executable), "quadform")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "quadform.cli"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="paper_iv_a")
    ap.add_argument("--against", metavar="CHECKOUT", help="also time another checkout's quadform (before/after)")
    ap.add_argument("--no-image", action="store_true",
                    help="also time the commands with QUADFORM_RUN_IMAGE=0 (numba loads its cache), interleaved")
    ap.add_argument("--bytecode", choices=["cached", "env"], default="cached",
                    help="cached: run without PYTHONDONTWRITEBYTECODE (as installed; default); env: as the environment has it")
    args = ap.parse_args()
    env = dict(os.environ)
    if args.bytecode == "cached":
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    envs = {"": env}
    if args.against:
        # its own cache, warmed by its own run
        cache = os.path.join(env.get("QUADFORM_CACHE") or os.path.expanduser("~/.cache/quadform"), "against")
        envs["against: "] = {**env, "PYTHONPATH": os.pathsep.join(p for p in (args.against, env.get("PYTHONPATH")) if p),
                             "QUADFORM_CACHE": cache}
    if args.no_image:
        envs["no image: "] = {**env, "QUADFORM_RUN_IMAGE": "0"}
    run_cmd = [*quadform_command(), "run", args.scenario, "--quiet"]
    for e in envs.values():
        subprocess.run(run_cmd, env=e, check=True)  # warm the cache
    print(f"# fresh processes, warm cache, medians of {args.repeats}; PYTHONDONTWRITEBYTECODE="
          f"{env.get('PYTHONDONTWRITEBYTECODE', '(unset)')}, load average {os.getloadavg()[0]:.2f}")
    commands = {"python -c pass": [sys.executable, "-c", "pass"],
                "python -c 'import quadform'": [sys.executable, "-c", "import quadform"],
                f"quadform run {args.scenario} --quiet": run_cmd}
    print(f"{'command':<50} {'wall ms':>9} {'CPU ms':>9}")
    for name, cmd in commands.items():
        runs: dict[str, list[tuple[float, float]]] = {k: [] for k in envs}
        for _ in range(args.repeats):
            for k, e in envs.items():
                runs[k].append(timed(cmd, e)[:2])
        for k, r in runs.items():
            print(f"{k + name:<50} {statistics.median(w for w, _ in r) * 1e3:>9.0f} {statistics.median(c for _, c in r) * 1e3:>9.0f}")
    phases: dict[str, list[tuple[float, float]]] = {}
    info = {}
    for _ in range(args.repeats):
        wall, cpu, out = timed([sys.executable, "-c", CHILD, args.scenario], env)
        info = json.loads(out.strip().splitlines()[-1])
        marks = info["marks"]
        prev = marks[0]
        for name, t, c in marks[1:]:
            phases.setdefault(name, []).append((t - prev[1], c - prev[2]))
            prev = (name, t, c)
        # the child's own clock starts after the interpreter started: both ends go to "startup, exit"
        phases.setdefault("interpreter start-up and exit", []).append((wall - (prev[1] - marks[0][1]), cpu - (prev[2] - marks[0][2])))
    bytecode = "bytecode cached" if args.bytecode == "cached" else "bytecode as the environment has it"
    print(f"\n# where `quadform run {args.scenario} --quiet` spends its time (engine {info.get('engine')}; {bytecode}; "
          f"run image {'loaded' if info.get('image') else 'not used'}, numba {'imported' if info.get('numba') else 'not imported'})")
    print(f"{'phase':<40} {'wall ms':>9} {'CPU ms':>9}")
    total_w = total_c = 0.0
    for name, vals in phases.items():
        w, c = statistics.median(v[0] for v in vals), statistics.median(v[1] for v in vals)
        total_w, total_c = total_w + w, total_c + c
        print(f"{name:<40} {w * 1e3:>9.0f} {c * 1e3:>9.0f}")
    print(f"{'sum of the medians':<40} {total_w * 1e3:>9.0f} {total_c * 1e3:>9.0f}")
    loop = phases["run: the compiled loop"]
    print(f"{'all but the compiled loop':<40} {(total_w - statistics.median(v[0] for v in loop)) * 1e3:>9.0f} "
          f"{(total_c - statistics.median(v[1] for v in loop)) * 1e3:>9.0f}")


if __name__ == "__main__":
    main()
