"""Unit tests of the MCAP pieces: attitude quaternions, message encoding, names, scene, selection."""
from __future__ import annotations

import math

import numpy as np
import pytest

from quadform import Simulator, SolverOptions
from quadform_blocks.plant import thrust_direction
from tests.support.mcap import DT, bodies, formation, message_class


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



def test_block_messages_decode_with_protobuf_and_back():
    """A block message (t, scalar, 3-vector, other vector) and a flat message of doubles (the
    kind a decorator logs), hand-encoded for many rows at once: the protobuf runtime reads the
    exact values; RowEncoder.decode gets them back."""
    from quadform.mcaplog import schemas

    ports = [("F", ()), ("p", (3,)), ("eta1", (2,)), ("k", (20,)), ("big", (1,))]
    Block = message_class(schemas.block_descriptor_set("Ctrl", ports), "quadform.Ctrl")
    Flat = message_class(schemas.doubles_descriptor_set("test.Flat", ("a", "b", "c")), "test.Flat")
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
        f = Flat.FromString(blob[r * enc.row_size + c:r * enc.row_size + d])
        assert [f.a, f.b, f.c] == list(V[r, 2:5])
    msgs = b"".join(blob[r * enc.row_size + a:r * enc.row_size + b] for r in range(5))
    back = schemas.RowEncoder([block]).decode(msgs, "/ctrl")
    assert back[:, [0, *range(3, 30)]].tobytes() == V[:, [0, *range(3, 30)]].tobytes()
    with pytest.raises(ValueError, match="/ctrl: a message does not have the layout"):
        swapped = schemas.block_layout(0, [((3,), [4, 5, 6]), ((), [3]), ((2,), [7, 8]), ((20,), list(range(9, 29))), ((1,), [29])])
        schemas.RowEncoder([swapped]).decode(msgs, "/ctrl")  # same size, p before F
    with pytest.raises(ValueError, match="bytes each"):
        schemas.RowEncoder([block]).decode(msgs[:-1], "/ctrl")
    with pytest.raises(ValueError, match="package.Name"):
        schemas.doubles_descriptor_set("Flat", ("a",))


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


def test_engine_scene_of_plain_bodies_is_what_foxglove_objects_encode():
    """Without decorators: every block with p [m] is a vehicle body, with its ZYX attitude when it
    has q [rad]; /tf and the default models decode like the foxglove-sdk objects; nothing dynamic."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, SceneUpdate, Timestamp, Vector3

    from quadform.mcaplog.cast import bind_scene
    from quadform.mcaplog.scene import SceneBuilder, euler_zyx_to_quaternion

    sigs = Simulator(bodies(), SolverOptions(t_stop=0.01, dt=DT)).signals
    scene = bind_scene(sigs, {}, decorators=[])
    assert [(b.path, b.role, b.q is not None) for b in scene.bodies] == [("car", "vehicle", True), ("goal", "vehicle", False)]
    assert scene.bodies[0].color != scene.bodies[1].color  # palette
    sb = SceneBuilder(scene)
    assert not sb.has_dynamic
    rows = np.random.default_rng(2).normal(size=(4, 1 + sum(s.port.size for s in sigs)))
    ns = [0, 7, 1_000_000_000, 3_000_000_001]
    FT = message_class(FrameTransforms.get_schema().data, "foxglove.FrameTransforms")
    car, goal = scene.bodies
    for row, t, tf in zip(rows, ns, sb.transforms(rows, ns)):
        ts = Timestamp(t // 10**9, t % 10**9)
        x, y, z, w = (float(c) for c in euler_zyx_to_quaternion(*row[car.q]))
        want = [FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="car",
                               translation=Vector3(x=row[car.p[0]], y=row[car.p[1]], z=row[car.p[2]]),
                               rotation=Quaternion(x=x, y=y, z=z, w=w)),
                FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="goal",
                               translation=Vector3(x=row[goal.p[0]], y=row[goal.p[1]], z=row[goal.p[2]]),
                               rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))]
        assert FT.FromString(tf) == FT.FromString(FrameTransforms(transforms=want).encode())
    SU = message_class(SceneUpdate.get_schema().data, "foxglove.SceneUpdate")
    models = SU.FromString(sb.models(5))
    assert [(e.id, e.frame_id, e.frame_locked, len(e.cubes), e.texts[0].text) for e in models.entities] == \
        [("vehicle/car", "car", True, 2, "car"), ("vehicle/goal", "goal", True, 2, "goal")]
    paths = SU.FromString(sb.paths(rows[0], 5))
    assert [e.id for e in paths.entities] == ["path/car", "path/goal"]


def test_a_decorator_adds_topics_entities_and_reshapes_models():
    """The SceneDecorator protocol for another domain: a reference body, a per-row topic, a
    dynamic line, a model part; what the engine asks of it is checked."""
    from foxglove.messages import SceneUpdate

    from quadform.mcaplog import schemas
    from quadform.mcaplog.cast import REFERENCE, Decoration, RowTopic, bind_scene
    from quadform.mcaplog.scene import SceneBuilder
    from quadform.mcaplog.wire import line_entity

    class GoalScene:
        name = "goal"

        def bind(self, scene):
            goal, car = scene.body("goal"), scene.body("car")
            goal.role = REFERENCE
            data = schemas.doubles_descriptor_set("demo.Gap", ("gap",))
            gap = lambda rows: np.linalg.norm(rows[:, car.p] - rows[:, goal.p], axis=1)[:, None]  # noqa: E731
            rgba = lambda rows: np.column_stack([rows[:, car.p], rows[:, goal.p], np.ones((rows.shape[0], 4))])  # noqa: E731
            return Decoration(topics=[RowTopic("/gap", "demo.Gap", data, schemas.fixed_fields([0]))], values=gap,
                              entities=[line_entity("gap", "world", 0.1, [[0, 1, 2], [3, 4, 5]], [6, 7, 8, 9])],
                              entity_values=rgba, model=lambda b, parts: {**parts, "id": f"goal/{b.path}"} if b is goal else None)

    sigs = Simulator(bodies(), SolverOptions(t_stop=0.01, dt=DT)).signals
    scene = bind_scene(sigs, {}, decorators=[GoalScene()])
    assert scene.decorations[0].name == "goal" and scene.decorations[0].width == 1
    assert [b.path for b in scene.frames] == ["car", "goal"] and scene.body("goal").color == (1.0, 0.84, 0.0)
    sb = SceneBuilder(scene)
    assert sb.has_dynamic
    rows = np.random.default_rng(4).normal(size=(3, 1 + sum(s.port.size for s in sigs)))
    SU = message_class(SceneUpdate.get_schema().data, "foxglove.SceneUpdate")
    for row, dyn in zip(rows, sb.dynamic(rows, [0, 1, 2])):
        (ent,) = SU.FromString(dyn).entities
        line = ent.lines[0]
        assert ent.id == "gap" and line.thickness == 0.1 and line.color.a == 1.0
        assert [line.points[1].x, line.points[1].y, line.points[1].z] == list(row[scene.body("goal").p])
    ids = [e.id for e in SU.FromString(sb.models(0)).entities]
    assert ids == ["vehicle/car", "goal/goal"]
    bad = GoalScene()
    bad.bind = lambda scene: Decoration(entities=[line_entity("x", "world", 0.1, [[0, 1, 2]], [0, 1, 2, 3])],
                                        entity_values=lambda rows: np.zeros((rows.shape[0], 2)))
    with pytest.raises(ValueError, match=r"'goal'.*shape \(0, 2\).*need \(0, 4\)"):
        SceneBuilder(bind_scene(sigs, {}, decorators=[bad]))


def test_signal_selection_by_glob():
    from quadform.mcaplog.topics import select

    built, _ = formation()
    sigs = Simulator(built, SolverOptions(t_stop=0.01, dt=DT)).signals
    assert [s.path for s in select(sigs, ["plant*.p"])] == ["plant1.p", "plant2.p"]
    assert [s.path for s in select(sigs, ["plant1.*", "sat2.u"])] == ["plant1.p", "plant1.v", "plant1.q", "plant1.dq", "sat2.u"]
    assert select(sigs, None) == sigs
    with pytest.raises(ValueError, match="matches no signal"):
        select(sigs, ["nothing*"])
