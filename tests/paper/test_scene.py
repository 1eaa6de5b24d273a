"""The paper's formation in the log: the same message bytes as before the engine was made generic."""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

import quadform
from tests.support.fingerprint import mcap_digest
from tests.support.mcap import message_class
from tests.support.paths import DATA, SCENARIOS


def test_iv_a_log_has_the_reference_message_data_on_every_topic(tmp_path):
    """``quadform run scenarios/paper_iv_a.yaml --out X.mcap``: every topic's messages (log time
    and data) hash as they did before the redesign (the metadata records may change)."""
    ref = json.loads((DATA / "reference" / "paper_iv_a.mcap_digest.json").read_text())["topics"]
    path = tmp_path / "iv_a.mcap"
    quadform.run(SCENARIOS / "paper_iv_a.yaml", out=str(path))
    got = mcap_digest(str(path))["topics"]
    assert set(got) == set(ref), f"topics differ: {sorted(set(got) ^ set(ref))}"
    changed = sorted(t for t in ref if got[t] != ref[t])
    assert not changed, f"message data changed on {changed}"



def test_formation_decorator_is_registered_as_a_plugin():
    from quadform import plugins
    from quadform_blocks.scene import FormationScene

    assert plugins.load(plugins.SCENE, "formation") is FormationScene
    assert isinstance(FormationScene(), plugins.SceneDecorator)


def test_formation_scene_messages_are_what_foxglove_objects_encode():
    """/tf and /scene/dynamic of the formation are encoded by hand (all rows of a batch at once):
    they decode to the same messages as the foxglove-sdk objects built for a row; the models are
    quadrotors and a leader with its r_a and r_c spheres."""
    from foxglove.messages import (
        ArrowPrimitive,
        Color,
        FrameTransform,
        FrameTransforms,
        LinePrimitive,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        Timestamp,
        Vector3,
    )

    from quadform import Simulator, SolverOptions
    from quadform.mcaplog.cast import bind_scene
    from quadform.mcaplog.scene import SceneBuilder, euler_zyx_to_quaternion
    from quadform_blocks.scene import FormationScene
    from tests.support.mcap import DT, formation

    built, meta = formation()
    sigs = Simulator(built, SolverOptions(t_stop=0.01, dt=DT)).signals
    scene = bind_scene(sigs, meta, [FormationScene()])
    assert [b.path for b in scene.vehicles] == ["plant1", "plant2"] and [b.path for b in scene.references] == ["leader"]
    leader, (plant1, plant2) = scene.references[0], scene.vehicles
    sb = SceneBuilder(scene)
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(6, 1 + sum(s.port.size for s in sigs))) * 3
    thrust = {v.path: scene.columns(f"sat{i}.u", 1)[0] for i, v in ((1, plant1), (2, plant2))}
    rows[1, thrust["plant1"]] = -2.0  # no negative arrow
    rows[2, plant2.p] = rows[2, leader.p] + 1.0  # inside r_a: a red link
    ns = [0, 5, 999_999_999, 1_000_000_000, 12_345_678_901, 20_000_000_000]
    FT = message_class(FrameTransforms.get_schema().data, "foxglove.FrameTransforms")
    SU = message_class(SceneUpdate.get_schema().data, "foxglove.SceneUpdate")
    v3 = lambda row, c: Vector3(x=float(row[c[0]]), y=float(row[c[1]]), z=float(row[c[2]]))  # noqa: E731
    p3 = lambda row, c: Point3(x=float(row[c[0]]), y=float(row[c[1]]), z=float(row[c[2]]))  # noqa: E731
    h = math.sqrt(0.5)
    for row, t, tf, dyn in zip(rows, ns, sb.transforms(rows, ns), sb.dynamic(rows, ns)):
        ts = Timestamp(t // 10**9, t % 10**9)
        want = []
        for v in (plant1, plant2):
            x, y, z, w = (float(c) for c in euler_zyx_to_quaternion(*row[v.q]))
            want.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id=v.path, translation=v3(row, v.p),
                                       rotation=Quaternion(x=x, y=y, z=z, w=w)))
        half = 0.5 * float(row[leader.yaw])
        want.append(FrameTransform(timestamp=ts, parent_frame_id="world", child_frame_id="leader", translation=v3(row, leader.p),
                                   rotation=Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))))
        assert FT.FromString(tf) == FT.FromString(FrameTransforms(transforms=want).encode())
        ents = []
        for name, v in (("R1", plant1), ("R2", plant2)):
            d = math.dist(row[v.p], row[leader.p])
            rgba = (0.2, 0.85, 0.3, 1.0) if 2.0 < d < 15.0 else (1.0, 0.1, 0.1, 1.0)
            line = LinePrimitive(thickness=0.04, points=[p3(row, leader.p), p3(row, v.p)], color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))
            ents.append(SceneEntity(timestamp=ts, frame_id="world", id=f"link/{name}", lines=[line]))
        for v in (plant1, plant2):
            arrow = ArrowPrimitive(pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=-h, z=0.0, w=h)),
                                   shaft_length=max(0.0, float(row[thrust[v.path]])) * 0.02, shaft_diameter=0.05, head_length=0.15,
                                   head_diameter=0.12, color=Color(r=1.0, g=0.6, b=0.0, a=1.0))
            ents.append(SceneEntity(timestamp=ts, frame_id=v.path, id=f"thrust/{v.path}", frame_locked=True, arrows=[arrow]))
        assert SU.FromString(dyn) == SU.FromString(SceneUpdate(entities=ents).encode())
        models = SU.FromString(sb.models(t))
        assert [e.timestamp.seconds * 10**9 + e.timestamp.nanos for e in models.entities] == [t] * 3
    assert SU.FromString(sb.dynamic(rows[2:3], [0])[0]).entities[1].lines[0].color.r == 1.0  # the red link
    assert SU.FromString(sb.dynamic(rows[1:2], [0])[0]).entities[2].arrows[0].shaft_length == 0.0
    models = {e.id: e for e in SU.FromString(sb.models(0)).entities}
    assert list(models) == ["vehicle/plant1", "vehicle/plant2", "leader/leader"]
    assert len(models["vehicle/plant1"].cubes) == 4 and len(models["vehicle/plant1"].cylinders) == 4  # a quadrotor
    assert sorted(s.size.x for s in models["leader/leader"].spheres) == pytest.approx([0.15, 4.0, 30.0])


def test_bad_formation_entries_are_warnings_not_errors():
    from quadform import Simulator, SolverOptions
    from quadform.mcaplog.cast import bind_scene
    from quadform_blocks.scene import FormationScene
    from tests.support.mcap import DT, formation

    built, meta = formation()
    meta["formation"] = [*meta["formation"][:1], "R9", {"follower": "nope", "leader": "leader", "name": "R3"},
                         {"follower": "plant2", "leader": "leader", "name": "R4", "thrust": "plant2.p"}]
    sigs = Simulator(built, SolverOptions(t_stop=0.01, dt=DT)).signals
    with pytest.warns(UserWarning) as got:
        scene = bind_scene(sigs, meta, [FormationScene()])
    text = " | ".join(str(w.message) for w in got)
    assert "formation entry 2 is not a mapping" in text and "'R3': follower 'nope'" in text
    assert "'R4': thrust signal 'plant2.p' is not a scalar output" in text
    (deco,) = scene.decorations
    assert [t.topic for t in deco.topics] == ["/formation/R1", "/formation/R4"]
    assert len(deco.entities) == 3  # two links, one thrust arrow (R1's)


def test_replay_plot_draws_the_formation_distances(tmp_path):
    from quadform.mcaplog import McapSink, load_mcap
    from quadform.mcaplog.plot import plot_result
    from tests.support.mcap import formation, run

    built, meta = formation()
    path = str(tmp_path / "run.mcap")
    run(built, meta, [McapSink(path, scene=False)], t_stop=0.2)
    names = [os.path.basename(p) for p in plot_result(load_mcap(path), tmp_path / "figs")]
    assert names[:2] == ["trajectories_3d.png", "formation_distances.png"]
    names = [os.path.basename(p) for p in plot_result(load_mcap(path), tmp_path / "plain", decorators=[])]
    assert "formation_distances.png" not in names and names[0] == "trajectories_3d.png"
