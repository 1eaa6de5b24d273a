"""How much of a run's wall time goes to MCAP logging (McapSink).

First the paper's Section IV-A (``scenarios/paper_iv_a.yaml``, 20 s logged every 10 ms):
``quadform.run(sc)`` against ``quadform.run(sc, out=path)``, medians of ``--iv-a-repeat`` warm
runs (and the same with lz4 and without compression), the messages written, and where the
sink's time goes in instrumented runs: encoding the block and formation messages (numpy, and
the lists handed to foxglove), ``Channel.log`` of every message (foxglove-sdk, compression
included), building the scene messages, and the rest (copying rows, opening and closing the
file). Target: the whole IV-A run with its log <= 200 ms, the log <= ~40 ms of it.

Then a built-in diagram without and with ``McapSink`` (alternating, best of ``--repeat``), as a
table: wall times, the logging share of the run ((with - without) / with), the time spent
inside the sink measured directly, file size and cost per logged row.

    python tools/bench_logging.py                      # IV-A; leader + 3 PD followers, 10 s, dt 1 ms
    python tools/bench_logging.py --iv-a-only
    python tools/bench_logging.py --followers 5 --log-every 10
    python tools/bench_logging.py --scenario scenarios/paper_iv_a.yaml --set time.stop=5
    python tools/bench_logging.py --factory mypkg.bench:make   # make() -> (built, SolverOptions, meta)

The built-in diagram stands in for the real scenario: a leader, and per follower a quadrotor
plant, a thrust saturation, constant disturbances and a PD position/attitude controller block.
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import statistics
import sys
import tempfile
import time
from typing import Any

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from quadform import Block, Diagram, Param, Simulator, SolverOptions, compiled  # noqa: E402
from quadform.mcaplog import McapSink  # noqa: E402
from quadform.stdblocks import Constant  # noqa: E402
from quadform_blocks.plant import QuadrotorPlant  # noqa: E402
from quadform_blocks.saturation import ThrustSaturation  # noqa: E402


class Leader(Block):
    type_name = "leader_expr"
    params = (Param("R", "float", 5.0, "radius", unit="m"), Param("w", "float", 0.2, "rate", unit="rad/s"))

    def setup(self, p) -> None:
        self.add_output("p", 3, "m", "leader position", depends=())
        self.add_output("psi", (), "rad", "leader yaw", depends=())

    def output(self, t, x, u, p):
        return np.array([p.R * math.cos(p.w * t), p.R * math.sin(p.w * t), 2.0 + 0.05 * t]), p.w * t


class PDFollower(Block):
    """Keeps an offset to the leader: thrust F and torques tau from PD laws (cost of a controller)."""

    type_name = "pd_follower"
    params = (Param("offset", "vector", [2.0, 0.0, 0.0], "desired offset", unit="m", shape=(3,)),
              Param("m", "float", 4.34, "mass", unit="kg"), Param("g", "float", 9.8, "gravity", unit="m/s^2"))

    def setup(self, p) -> None:
        for name, unit in (("p", "m"), ("v", "m/s"), ("q", "rad"), ("dq", "rad/s"), ("pl", "m")):
            self.add_input(name, 3, unit)
        self.add_output("F", (), "N", "commanded thrust")
        self.add_output("tau", 3, "N*m", "control torque")
        self.add_output("e", 3, "m", "position tracking error")

    def output(self, t, x, u, p):
        pos, vel, q, dq, pl = u
        e = pos - (pl + p.offset)
        a = -1.5 * e - 2.0 * vel
        a[2] += p.g
        F = p.m * float(np.linalg.norm(a))
        phi_d = math.asin(max(-0.5, min(0.5, (a[0] * math.sin(q[2]) - a[1] * math.cos(q[2])) / max(np.linalg.norm(a), 1e-6))))
        th_d = math.atan2(a[0] * math.cos(q[2]) + a[1] * math.sin(q[2]), a[2])
        tau = -np.array([4.0, 4.0, 2.0]) * (q - np.array([phi_d, th_d, 0.0])) - np.array([1.0, 1.0, 0.8]) * dq
        return F, tau, e


def representative(followers: int, t_stop: float, dt: float, log_every: int) -> tuple[Any, SolverOptions, dict[str, Any]]:
    d = Diagram("bench")
    d.add(Leader("leader"))
    form = []
    for i in range(1, followers + 1):
        ang = 2 * math.pi * i / followers
        off = [3 * math.cos(ang), 3 * math.sin(ang), 0.0]
        d.add(QuadrotorPlant(f"plant{i}", p0=[5 + off[0], off[1], 2.0]))
        d.add(PDFollower(f"ctrl{i}", offset=off))
        d.add(ThrustSaturation(f"sat{i}"))
        d.add(Constant(f"dist{i}", value=[0.1, 0.0, 0.0], unit="N"))
        d.add(Constant(f"tdist{i}", value=[0.0, 0.001, 0.0], unit="N*m"))
        for port in ("p", "v", "q", "dq"):
            d.connect(f"plant{i}.{port}", f"ctrl{i}.{port}")
        d.connect("leader.p", f"ctrl{i}.pl")
        d.connect(f"ctrl{i}.F", f"sat{i}.F")
        d.connect(f"sat{i}.u", f"plant{i}.u")
        d.connect(f"ctrl{i}.tau", f"plant{i}.tau")
        d.connect(f"dist{i}.y", f"plant{i}.d")
        d.connect(f"tdist{i}.y", f"plant{i}.tau_d")
        form.append({"follower": f"plant{i}", "leader": "leader", "r_a": 2.0, "r_c": 15.0, "thrust": f"sat{i}.u", "name": f"R{i}"})
    built = d.build()
    meta = {"blocks": {p: type(b).type_name for p, b in built.blocks}, "formation": form}
    return built, SolverOptions(t_stop=t_stop, dt=dt, log_every=log_every), meta


class Timed:
    """Wraps a sink and adds up the wall time spent in it."""

    def __init__(self, sink: Any) -> None:
        self.sink, self.seconds = sink, 0.0

    def open(self, signals, meta) -> None:
        t0 = time.perf_counter()
        self.sink.open(signals, meta)
        self.seconds += time.perf_counter() - t0

    def write(self, t, values) -> None:
        t0 = time.perf_counter()
        self.sink.write(t, values)
        self.seconds += time.perf_counter() - t0

    def close(self, summary, error) -> None:
        t0 = time.perf_counter()
        self.sink.close(summary, error)
        self.seconds += time.perf_counter() - t0


def _run(built, opt, sinks, meta):
    """Run; a run that fails part-way (a scenario guard, say) still counts up to the failure."""
    from quadform.errors import SimulationError

    try:
        return Simulator(built, opt, sinks).run(meta=meta)
    except SimulationError as e:
        return e.result  # type: ignore[attr-defined]


def measure(make, repeat: int, sink_kw: dict[str, Any], tmp: str) -> dict[str, float]:
    best_without = best_with = math.inf
    sink_s = math.inf
    rows = size = 0
    path = os.path.join(tmp, "bench.mcap")
    for _ in range(repeat):
        built, opt, meta = make()
        t0 = time.perf_counter()
        res = _run(built, opt, [], meta)
        best_without = min(best_without, time.perf_counter() - t0)
        built, opt, meta = make()
        timed = Timed(McapSink(path, **sink_kw))
        t0 = time.perf_counter()
        _run(built, opt, [timed], meta)
        wall = time.perf_counter() - t0
        if wall < best_with:
            best_with, sink_s = wall, timed.seconds
        rows, size = res.t.size, os.path.getsize(path)
    return {"rows": rows, "without": best_without, "with": best_with, "sink": sink_s, "size": size}


IV_A = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scenarios", "paper_iv_a.yaml")


def _median_ms(xs: list[float]) -> float:
    return 1e3 * statistics.median(xs)


def _message_counts(path: str) -> dict[str, int]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    return {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}


def _split(sc: Any, path: str) -> dict[str, float]:
    """Milliseconds spent in the parts of the sink during one run (methods wrapped with timers)."""
    import quadform
    from quadform.mcaplog import scene, topics

    spent = dict.fromkeys(("flush", "log", "scene", "queue"), 0.0)
    patched = [(topics.Publisher, "flush", "flush"), (topics.Publisher, "_send", "log"),
               (scene.SceneBuilder, "transforms", "scene"), (scene.SceneBuilder, "dynamic", "scene"),
               (topics.Publisher, "_queue_scene", "queue")]
    originals = [getattr(cls, name) for cls, name, _ in patched]

    def timed(fn, key):
        def wrapper(*a, **kw):
            t0 = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                spent[key] += time.perf_counter() - t0
        return wrapper

    for (cls, name, key), fn in zip(patched, originals):
        setattr(cls, name, timed(fn, key))
    sink = Timed(McapSink(path, ports=sc.log_ports))
    try:
        quadform.run(sc, sinks=[sink])
    finally:
        for (cls, name, _), fn in zip(patched, originals):
            setattr(cls, name, fn)
    out = {"encode": spent["flush"] - spent["log"] - spent["scene"], "Channel.log": spent["log"],
           "scene": spent["scene"] + spent["queue"]}
    out["other"] = sink.seconds - sum(out.values())
    out["sink"] = sink.seconds
    return {k: 1e3 * v for k, v in out.items()}


def iv_a(repeat: int, tmp: str) -> None:
    """The IV-A figures (see the module docstring)."""
    import quadform

    sc = quadform.load_scenario(IV_A)
    path = os.path.join(tmp, "iv_a.mcap")
    variants = {"compression=lz4": {"compression": "lz4"}, "compression=None": {"compression": None},
                "rows on the main thread": {}}
    quadform.run(sc)
    quadform.run(sc, out=path)  # warm: compiled kernels, imports, first file
    without, with_log = [], []
    cpu = {"without": [], "with": [], "rows on the main thread": []}
    other: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        res = quadform.run(sc)
        without.append(time.perf_counter() - t0)
        cpu["without"].append(time.process_time() - c0)
        c0, t0 = time.process_time(), time.perf_counter()
        quadform.run(sc, out=path)
        with_log.append(time.perf_counter() - t0)
        cpu["with"].append(time.process_time() - c0)
        for label, kw in variants.items():
            overlap = compiled.OVERLAP_SINKS
            compiled.OVERLAP_SINKS = label != "rows on the main thread"
            try:
                c0, t0 = time.process_time(), time.perf_counter()
                quadform.run(sc, sinks=[McapSink(os.path.join(tmp, f"{label}.mcap"), ports=sc.log_ports, **kw)])
                other[label].append(time.perf_counter() - t0)
                if label in cpu:
                    cpu[label].append(time.process_time() - c0)
            finally:
                compiled.OVERLAP_SINKS = overlap
    counts = _message_counts(path)
    rows = res.t.size
    scene = sum(n for t, n in counts.items() if t == "/tf" or t.startswith("/scene/"))
    per_row = [t for t, n in counts.items() if n == rows]
    total = sum(counts.values())
    splits = [_split(sc, path) for _ in range(5)]
    split = {k: statistics.median(d[k] for d in splits) for k in splits[0]}
    a, b = _median_ms(without), _median_ms(with_log)
    print(f"Section IV-A ({os.path.basename(IV_A)}): {rows} logged rows, medians of {repeat} warm runs (min in brackets)")
    print(f"  quadform.run(sc)            {a:8.1f} ms  [{1e3 * min(without):.1f}]")
    print(f"  quadform.run(sc, out=path)  {b:8.1f} ms  [{1e3 * min(with_log):.1f}]   logging {b - a:.1f} ms "
          f"({100 * (b - a) / b:.1f} % of the run), zstd (the default), file {os.path.getsize(path) / 1e6:.2f} MB")
    for label, xs in other.items():
        c, size = _median_ms(xs), os.path.getsize(os.path.join(tmp, f"{label}.mcap"))
        print(f"  same, {label:<20}  {c:8.1f} ms  [{1e3 * min(xs):.1f}]   logging {c - a:.1f} ms, file {size / 1e6:.2f} MB")
    print(f"  messages: {total} = {len(per_row)} per row ({', '.join(per_row[:3])}, ...) x {rows} rows + {scene} scene; "
          f"{len(counts)} topics")
    ca, cb, cm = (_median_ms(cpu[k]) for k in ("without", "with", "rows on the main thread"))
    print(f"  CPU time (both threads): without the log {ca:.1f} ms, with it {cb:.1f} ms (the log {cb - ca:.1f} ms of CPU, "
          f"{100 * (cb - ca) / cb:.1f} %), rows on the main thread {cm:.1f} ms")
    print("  time in the sink (medians of 5 instrumented runs, rows on the main thread): " + ", ".join(
        f"{k} {v:.1f} ms" for k, v in split.items()), flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--followers", type=int, default=3)
    ap.add_argument("--t-stop", type=float, default=10.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    ap.add_argument("--log-every", type=int, nargs="*", default=None,
                    help="log every n-th step (default: 1 and 10; for --scenario: its own rate and 1)")
    ap.add_argument("--scenario", help="a scenario file: bench the real diagram")
    ap.add_argument("--set", action="append", default=[], help="scenario override KEY=VALUE (with --scenario)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--factory", help="module:function returning (built diagram, SolverOptions, meta) for a real scenario")
    ap.add_argument("--iv-a-repeat", type=int, default=7, help="warm runs of Section IV-A (medians)")
    ap.add_argument("--iv-a-only", action="store_true", help="only the Section IV-A figures")
    ap.add_argument("--no-iv-a", action="store_true", help="skip the Section IV-A figures")
    args = ap.parse_args(argv)
    if not args.no_iv_a and os.path.exists(IV_A):
        with tempfile.TemporaryDirectory() as tmp:
            iv_a(max(1, args.iv_a_repeat), tmp)
        if args.iv_a_only:
            return 0
        print()
    configs: list[tuple[str, dict[str, Any]]] = [("all", {}), ("no scene", {"scene": False})]
    print("share = (with - without) / with, best of --repeat; in sink = time inside McapSink / wall time with it")
    print(f"{'diagram':<28} {'log every':>9} {'sink':<14} {'rows':>7} {'w/o [s]':>8} {'with [s]':>8} "
          f"{'share':>6} {'in sink':>7} {'us/row':>7} {'file MB':>8}")
    if args.scenario:
        from quadform.scenario import load_scenario

        own = load_scenario(args.scenario, args.set).options.log_every
        everies = args.log_every or [own, 1]
    else:
        everies = args.log_every or [1, 10]
    with tempfile.TemporaryDirectory() as tmp:
        for every in everies:
            if args.scenario:
                def make(every=every):
                    sc = load_scenario(args.scenario, args.set)
                    sc.options.log_every = every
                    return sc.built, sc.options, sc.meta
                name = os.path.basename(args.scenario)
            elif args.factory:
                mod, fn = args.factory.split(":")
                make = getattr(importlib.import_module(mod), fn)
                name = args.factory
            else:
                def make(every=every):
                    return representative(args.followers, args.t_stop, args.dt, every)
                name = f"leader + {args.followers} PD followers"
            for label, kw in configs:
                r = measure(make, args.repeat, kw, tmp)
                share = (r["with"] - r["without"]) / r["with"]
                print(f"{name:<28} {every:>9} {label:<14} {r['rows']:>7} {r['without']:>8.3f} {r['with']:>8.3f} "
                      f"{100 * share:>5.1f}% {100 * r['sink'] / r['with']:>6.1f}% {1e6 * r['sink'] / r['rows']:>7.1f} "
                      f"{r['size'] / 1e6:>8.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
