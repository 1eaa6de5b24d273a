"""Unit tests of the MCAP pieces: attitude quaternions, message encoding, names, scene, selection."""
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

TESTS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROOT = os.path.dirname(TESTS)
DT = 1e-3


from tests.support.mcap import formation, run  # noqa: F401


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


def _message_class(fds: bytes, name: str):
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(fds).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def test_block_messages_decode_with_protobuf_and_back():
    """A block message (t, scalar, 3-vector, other vector) and FormationSafety, hand-encoded for
    many rows at once: the protobuf runtime reads the exact values; RowEncoder.decode gets them back."""
    from quadform.mcaplog import schemas

    ports = [("F", ()), ("p", (3,)), ("eta1", (2,)), ("k", (20,)), ("big", (1,))]
    Block = _message_class(schemas.block_descriptor_set("Ctrl", ports), "quadform.Ctrl")
    Safety = _message_class(schemas.types_descriptor_set(), schemas.SAFETY)
    rng = np.random.default_rng(1)
    V = rng.normal(size=(5, 30)) * 10.0 ** rng.integers(-300, 300, size=(5, 30))
    V[0, 3] = -0.0
    V[1, 4] = 5e-324  # subnormal
    V[2, 5] = np.nan
    block = schemas.block_layout(0, [((), [3]), ((3,), [4, 5, 6]), ((2,), [7, 8]), ((20,), list(range(9, 29))), ((1,), [29])])
    enc = schemas.RowEncoder([block, schemas.fixed_fields([2, 3, 4])])
    blob = enc.encode(V)
    assert len(blob) == 5 * enc.row_size
    (a, b), (c, d) = enc.bounds
    assert b - a == 9 + 9 + 2 + 27 + 2 + 16 + 3 + 160 + 2 + 8 and d - c == 27  # every field, fixed sizes
    for r in range(5):
        m = Block.FromString(blob[r * enc.row_size + a:r * enc.row_size + b])
        got = [m.t, m.F, m.p.x, m.p.y, m.p.z, *m.eta1, *m.k, *m.big]
        assert np.array(got).tobytes() == V[r, [0, *range(3, 30)]].tobytes()  # bit for bit, -0.0 and NaN too
        f = Safety.FromString(blob[r * enc.row_size + c:r * enc.row_size + d])
        assert [f.distance, f.margin_avoidance, f.margin_measurement] == list(V[r, 2:5])
    msgs = b"".join(blob[r * enc.row_size + a:r * enc.row_size + b] for r in range(5))
    back = schemas.RowEncoder([block]).decode(msgs, "/ctrl")
    assert back[:, [0, *range(3, 30)]].tobytes() == V[:, [0, *range(3, 30)]].tobytes()
    with pytest.raises(ValueError, match="/ctrl: a message does not have the layout"):
        swapped = schemas.block_layout(0, [((3,), [4, 5, 6]), ((), [3]), ((2,), [7, 8]), ((20,), list(range(9, 29))), ((1,), [29])])
        schemas.RowEncoder([swapped]).decode(msgs, "/ctrl")  # same size, p before F
    with pytest.raises(ValueError, match="bytes each"):
        schemas.RowEncoder([block]).decode(msgs[:-1], "/ctrl")


def test_message_names_follow_the_block_types():
    from quadform.mcaplog.schemas import message_name
    from quadform.mcaplog.topics import message_names

    assert [message_name(k) for k in ("quadrotor", "thrust_saturation", "leader_iv_a", "fmu:My-Plant", "3d")] == \
        ["Quadrotor", "ThrustSaturation", "LeaderIvA", "FmuMyPlant", "Block3d"]
    built, meta = formation()
    sigs = Simulator(built, SolverOptions(t_stop=0.01, dt=DT)).signals
    blocks: dict[str, list] = {}
    for s in sigs:
        blocks.setdefault(s.block, []).append(s)
    names = message_names(blocks, meta["blocks"])
    assert names["plant1"] == names["plant2"] == "Quadrotor" and names["sat1"] == "ThrustSaturation"
    assert names["zero3"] == names["zero_tau"] == "Constant" and names["F1"] == names["F2"] == "Constant_2"  # y: 3-vector, scalar
    blocks["plant2"] = blocks["plant2"][:1]  # plant2 logs p only: another layout, another name
    names = message_names(blocks, meta["blocks"])
    assert names["plant1"] == "Quadrotor" and names["plant2"] == "Quadrotor_2"
    assert message_names(blocks, {})["plant1"] == "Plant1"  # no types: the block's own name


def test_scene_messages_are_what_foxglove_objects_encode():
    """/tf and /scene/dynamic are encoded by hand (all rows of a batch at once): they decode to
    the same messages as the foxglove-sdk objects built for a row, and /scene/models too."""
    from foxglove.messages import (ArrowPrimitive, Color, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
                                   Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3)

    from quadform.mcaplog.scene import SceneBuilder, euler_zyx_to_quaternion, find_cast

    built, meta = formation()
    sigs = Simulator(built, SolverOptions(t_stop=0.01, dt=DT)).signals
    cast = find_cast(sigs, meta)
    sb = SceneBuilder(cast)
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(6, 1 + sum(s.port.size for s in sigs))) * 3
    thrust = cast.vehicles[0].thrust
    rows[1, thrust] = -2.0  # no negative arrow
    rows[2, cast.vehicles[1].p] = rows[2, cast.leaders[0].p] + 1.0  # inside r_a: a red link
    ns = [0, 5, 999_999_999, 1_000_000_000, 12_345_678_901, 20_000_000_000]
    FT = _message_class(FrameTransforms.get_schema().data, "foxglove.FrameTransforms")
    SU = _message_class(SceneUpdate.get_schema().data, "foxglove.SceneUpdate")
    v3 = lambda row, c: Vector3(x=float(row[c[0]]), y=float(row[c[1]]), z=float(row[c[2]]))  # noqa: E731
    p3 = lambda row, c: Point3(x=float(row[c[0]]), y=float(row[c[1]]), z=float(row[c[2]]))  # noqa: E731
    h = math.sqrt(0.5)
    for row, t, tf, dyn in zip(rows, ns, sb.transforms(rows, ns), sb.dynamic(rows, ns)):
        ts = Timestamp(t // 10**9, t % 10**9)
        want = []
        for v in cast.vehicles:
            x, y, z, w = (float(c) for c in euler_zyx_to_quaternion(*row[v.q]))
            want.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=v.path, translation=v3(row, v.p),
                                       rotation=Quaternion(x=x, y=y, z=z, w=w)))
        for ld in cast.leaders:
            half = 0.5 * float(row[ld.psi])
            want.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=ld.path, translation=v3(row, ld.p),
                                       rotation=Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))))
        assert FT.FromString(tf) == FT.FromString(FrameTransforms(transforms=want).encode())
        ents = []
        for k in cast.links:
            d = math.dist(row[k.follower.p], row[k.leader.p])
            rgba = (0.2, 0.85, 0.3, 1.0) if k.r_a < d < k.r_c else (1.0, 0.1, 0.1, 1.0)
            line = LinePrimitive(thickness=0.04, points=[p3(row, k.leader.p), p3(row, k.follower.p)], color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))
            ents.append(SceneEntity(timestamp=ts, frame_id="world", id=f"link/{k.name}", lines=[line]))
        for v in cast.vehicles:
            arrow = ArrowPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=-h, z=0.0, w=h)),
                                   shaft_length=max(0.0, float(row[v.thrust])) * 0.02, shaft_diameter=0.05, head_length=0.15,
                                   head_diameter=0.12, color=Color(r=1.0, g=0.6, b=0.0, a=1.0))
            ents.append(SceneEntity(timestamp=ts, frame_id=v.path, id=f"thrust/{v.path}", frame_locked=True, arrows=[arrow]))
        got = SU.FromString(dyn)
        assert got == SU.FromString(SceneUpdate(entities=ents).encode())
        models = SU.FromString(sb.models(t))
        assert [e.timestamp.seconds * 10**9 + e.timestamp.nanos for e in models.entities] == [t] * 3
    assert SU.FromString(sb.dynamic(rows[2:3], [0])[0]).entities[1].lines[0].color.r == 1.0  # the red link
    assert SU.FromString(sb.dynamic(rows[1:2], [0])[0]).entities[2].arrows[0].shaft_length == 0.0


def test_signal_selection_by_glob():
    from quadform.mcaplog.topics import select

    built, _ = formation()
    sigs = Simulator(built, SolverOptions(t_stop=0.01, dt=DT)).signals
    assert [s.path for s in select(sigs, ["plant*.p"])] == ["plant1.p", "plant2.p"]
    assert [s.path for s in select(sigs, ["plant1.*", "sat2.u"])] == ["plant1.p", "plant1.v", "plant1.q", "plant1.dq", "sat2.u"]
    assert select(sigs, None) == sigs
    with pytest.raises(ValueError, match="matches no signal"):
        select(sigs, ["nothing*"])
