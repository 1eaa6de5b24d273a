"""Shared diagrams for the MCAP tests (a small formation, two domain-free bodies, a block that
fails on purpose, child processes that write logs)."""
from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from typing import Any

import numpy as np
import pytest

from quadform import Block, Diagram, Param, Simulator, SolverOptions
from quadform.errors import SimulationError
from quadform.stdblocks import Constant
from quadform_blocks.plant import QuadrotorPlant
from quadform_blocks.saturation import ThrustSaturation

TESTS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROOT = os.path.dirname(TESTS)
DT = 1e-3


class LeaderStub(Block):
    """A leader on a rising circle: p = (R cos wt, R sin wt, z0 + c t), psi = w t."""

    type_name = "leader_expr"
    params = (Param("R", "float", 1.0, "radius", unit="m"), Param("w", "float", 0.5, "rate", unit="rad/s"))

    def setup(self, p) -> None:
        self.add_output("p", 3, "m", "leader position", depends=())
        self.add_output("psi", (), "rad", "leader yaw", depends=())

    def output(self, t, x, u, p):
        return np.array([p.R * math.cos(p.w * t), p.R * math.sin(p.w * t), 1.0 + 0.1 * t]), p.w * t


class Body(Block):
    """A domain-free rigid body: position p [m] on a line, ZYX attitude q [rad], speed v."""

    type_name = "body"

    def setup(self, p) -> None:
        self.add_output("p", 3, "m", "position", depends=())
        self.add_output("q", 3, "rad", "ZYX Euler angles", depends=())
        self.add_output("v", (), "m/s", "speed", depends=())

    def output(self, t, x, u, p):
        return np.array([t, 2.0 * t, 1.0]), np.array([0.1, -0.2, 0.3 * t]), 1.0


class Marker(Block):
    """A point without attitude (p [m] only)."""

    type_name = "marker"

    def setup(self, p) -> None:
        self.add_output("p", 3, "m", "position", depends=())

    def output(self, t, x, u, p):
        return (np.array([0.0, 0.0, t]),)


def bodies():
    """A built diagram of two domain-free bodies: ``car`` (p, q, v) and ``goal`` (p only)."""
    d = Diagram("bodies")
    d.add(Body("car"))
    d.add(Marker("goal"))
    return d.build()


class Bomb(Block):
    """Outputs 0 until ``at``, then raises (a block failing inside the run)."""

    type_name = "bomb"
    params = (Param("at", "float", 1.0, "time of failure", unit="s"),)

    def setup(self, p) -> None:
        self.add_output("y", (), "1", "zero", depends=())

    def output(self, t, x, u, p):
        if t >= p.at:
            raise RuntimeError(f"bomb went off at t={t}")
        return (0.0,)


class Mark:
    """A sink that prints ``mark <t>`` once t reaches ``at`` and then sleeps (to be killed)."""

    def __init__(self, at: float, sleep: float = 0.0) -> None:
        self.at, self.sleep, self.done = at, sleep, False

    def open(self, signals, meta) -> None:
        pass

    def write(self, t: float, values) -> None:
        if not self.done and t >= self.at:
            self.done = True
            print(f"mark {t!r}", flush=True)
            if self.sleep:
                time.sleep(self.sleep)

    def close(self, summary, error) -> None:
        pass


def formation(n: int = 2, bomb_at: float | None = None) -> tuple[Any, dict[str, Any]]:
    """Leader + n open-loop quadrotors (thrust through a saturation), with a formation meta."""
    d = Diagram("formation")
    d.add(LeaderStub("leader", R=1.5))
    d.add(Constant("zero3", value=[0.0, 0.0, 0.0], unit="N"))
    d.add(Constant("zero_tau", value=[0.0, 0.0, 0.0], unit="N*m"))
    form = []
    for i in range(1, n + 1):
        ang = 2 * math.pi * i / n
        d.add(QuadrotorPlant(f"plant{i}", p0=[4 * math.cos(ang), 4 * math.sin(ang), 1.0], q0=[0.02 * i, -0.01 * i, 0.3 * i]))
        d.add(Constant(f"F{i}", value=42.6 + 0.2 * i, unit="N"))
        d.add(Constant(f"tau{i}", value=[0.001 * i, -0.002, 0.003], unit="N*m"))
        d.add(ThrustSaturation(f"sat{i}"))
        d.connect(f"F{i}.y", f"sat{i}.F")
        d.connect(f"sat{i}.u", f"plant{i}.u")
        d.connect(f"tau{i}.y", f"plant{i}.tau")
        d.connect("zero3.y", f"plant{i}.d")
        d.connect("zero_tau.y", f"plant{i}.tau_d")
        form.append({"follower": f"plant{i}", "leader": "leader", "r_a": 2.0, "r_c": 15.0, "thrust": f"sat{i}.u", "name": f"R{i}"})
    if bomb_at is not None:
        d.add(Bomb("bomb", at=bomb_at))
    built = d.build()
    meta = {
        "blocks": {p: type(b).type_name for p, b in built.blocks},
        "formation": form,
        "scenario_file": os.path.join(TESTS, "formation_example.yaml"),
        "scenario_text": "name: formation\nfollowers: %d\n" % n,
        "params": {p: {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in b.p._asdict().items()} for p, b in built.blocks},
        "guards": {"leader_lost": {"r_c": 15.0}},
    }
    return built, meta


def summarize(res) -> dict[str, Any]:
    return {"t_end": float(res.t[-1]), "z_max": {p: float(res[f"{p}.p"][:, 2].max()) for p in ("plant1", "plant2") if f"{p}.p" in res}}


def run(built, meta, sinks, t_stop: float = 2.0, log_every: int = 1):
    return Simulator(built, SolverOptions(t_stop=t_stop, dt=DT, log_every=log_every), sinks).run(meta=meta, summarize=summarize)


def run_formation_to(path: str, t_stop: float, **sink_kw) -> None:
    """Entry point of the subprocess runs: record the formation into ``path``."""
    from quadform.mcaplog import McapSink

    built, meta = formation()
    mark = sink_kw.pop("mark", None)
    sinks: list[Any] = [McapSink(path, **sink_kw)]
    if mark is not None:
        sinks.append(Mark(*mark))
    try:
        run(built, meta, sinks, t_stop=t_stop)
    except SimulationError as e:
        print(f"failed: {e}", flush=True)
        sys.exit(3)
    print("finished", flush=True)


def child(path: str, t_stop: float, **kw) -> subprocess.Popen:
    """A Python subprocess running ``run_formation_to`` (SIGINT handled as by an interactive run)."""
    code = (f"import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); sys.path.insert(0, {ROOT!r})\n"
            f"from tests.support.mcap import run_formation_to\nrun_formation_to({path!r}, {t_stop!r}, **{kw!r})\n")
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def wait_for_line(proc: subprocess.Popen, prefix: str, timeout: float = 120.0) -> str:
    """Read the child's stdout until a line starting with prefix (fails if it exits first)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith(prefix):
            return line.strip()
        if line == "" and proc.poll() is not None:
            break
    err = proc.stderr.read() if proc.stderr else ""
    proc.kill()
    pytest.fail(f"child never printed {prefix!r}; stderr:\n{err}")


def message_class(fds: bytes, name: str):
    """The protobuf message class ``name`` from a serialized FileDescriptorSet (to decode a log)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(fds).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
