"""Shared diagrams for the MCAP tests, and unit tests of the pieces (encoding, attitude).

Other test_mcap_* files import the builders from here (pytest puts tests/ on sys.path).
"""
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
from quadform_blocks.plant import QuadrotorPlant, thrust_direction
from quadform_blocks.saturation import ThrustSaturation
from quadform_blocks.utility import Constant

TESTS = os.path.dirname(os.path.abspath(__file__))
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
    code = (f"import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); sys.path.insert(0, {TESTS!r})\n"
            f"from test_mcap_support import run_formation_to\nrun_formation_to({path!r}, {t_stop!r}, **{kw!r})\n")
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


# ---------------------------------------------------------------------------------------------
# unit tests of the pieces
# ---------------------------------------------------------------------------------------------

def _rotate(q: tuple[float, float, float, float], v: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


@pytest.mark.parametrize("angles", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-1.0, 0.7, -2.5), (0.05, 1.4, 3.0)])
def test_quaternion_rotates_body_z_like_the_plant(angles):
    from quadform.mcaplog.scene import euler_zyx_to_quaternion

    q = euler_zyx_to_quaternion(*angles)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-12)
    np.testing.assert_allclose(_rotate(q, np.array([0.0, 0.0, 1.0])), thrust_direction(*angles), atol=1e-12)
    # yaw alone rotates the body x axis in the horizontal plane
    qy = euler_zyx_to_quaternion(0.0, 0.0, angles[2])
    np.testing.assert_allclose(_rotate(qy, np.array([1.0, 0.0, 0.0])), [math.cos(angles[2]), math.sin(angles[2]), 0.0], atol=1e-12)


def test_hand_encoded_messages_decode_with_protobuf():
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    from quadform.mcaplog import schemas

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(schemas.descriptor_set()).file:
        pool.Add(f)
    cls = {n: message_factory.GetMessageClass(pool.FindMessageTypeByName(n))
           for n in (schemas.SCALAR, schemas.VECTOR3, schemas.VECTOR, schemas.RAW_ROW, schemas.SAFETY)}
    rng = np.random.default_rng(1)
    V = rng.normal(size=(5, 30)) * 10.0 ** rng.integers(-300, 300, size=(5, 30))
    V[0, 3] = -0.0
    V[1, 4] = 5e-324  # subnormal
    layouts = [schemas.signal_layout([3])[1], schemas.signal_layout([4, 5, 6])[1], schemas.signal_layout([7, 8])[1],
               schemas.signal_layout(list(range(9, 29)))[1], schemas.raw_layout(0, list(range(1, 29))),
               schemas.fixed_fields([2, 3, 4])]
    names = [schemas.SCALAR, schemas.VECTOR3, schemas.VECTOR, schemas.VECTOR, schemas.RAW_ROW, schemas.SAFETY]
    enc = schemas.RowEncoder(layouts)
    blob = enc.encode(V)
    assert len(blob) == 5 * enc.row_size
    for r in range(5):
        msgs = [cls[n].FromString(blob[r * enc.row_size + a:r * enc.row_size + b]) for n, (a, b) in zip(names, enc.bounds)]
        assert np.float64(msgs[0].value).tobytes() == V[r, 3].tobytes()
        assert [msgs[1].x, msgs[1].y, msgs[1].z] == list(V[r, 4:7])
        assert list(msgs[2].data) == list(V[r, 7:9])
        assert np.array(msgs[3].data).tobytes() == V[r, 9:29].tobytes()
        assert np.float64(msgs[4].t).tobytes() == V[r, 0].tobytes()
        assert np.array(msgs[4].data).tobytes() == V[r, 1:29].tobytes()
        assert [msgs[5].distance, msgs[5].margin_avoidance, msgs[5].margin_measurement] == list(V[r, 2:5])


def test_signal_selection_by_glob():
    from quadform.mcaplog.topics import select

    built, _ = formation()
    sigs = Simulator(built, SolverOptions(t_stop=0.01, dt=DT)).signals
    assert [s.path for s in select(sigs, ["plant*.p"])] == ["plant1.p", "plant2.p"]
    assert [s.path for s in select(sigs, ["plant1.*", "sat2.u"])] == ["plant1.p", "plant1.v", "plant1.q", "plant1.dq", "sat2.u"]
    assert select(sigs, None) == sigs
    with pytest.raises(ValueError, match="matches no signal"):
        select(sigs, ["nothing*"])
