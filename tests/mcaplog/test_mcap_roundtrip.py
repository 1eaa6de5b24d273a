"""A logged run reads back bit for bit; files are reproducible; metadata, topics and scene."""
from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from quadform.mcaplog import McapSink, load_mcap, read_mcap
from quadform.mcaplog.scene import euler_zyx_to_quaternion
from tests.support.mcap import ROOT, TESTS, formation, run


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """One formation run recorded with every signal: (in-memory result, path)."""
    path = str(tmp_path_factory.mktemp("log") / "run.mcap")
    built, meta = formation()
    res = run(built, meta, [McapSink(path, chunk_size=256 * 1024)], t_stop=2.0)
    return res, path, meta


def test_reload_is_bit_identical(logged):
    res, path, _ = logged
    back = load_mcap(path)
    assert back.t.dtype == np.float64 and back.t.tobytes() == res.t.tobytes()
    assert back.signals == res.signals  # paths, offsets, shapes, units, descriptions
    assert back.data.tobytes() == res.data.tobytes()
    for p in res.paths():
        assert back[p].tobytes() == res[p].tobytes(), p
    assert back.info("plant1.p").port.unit == "m" and back.info("sat1.u").port.unit == "N"
    assert back.summary == res.summary and back.summary["t_end"] == 2.0


def test_metadata_and_attachments(logged):
    res, path, meta = logged
    log = read_mcap(path)
    assert not log.truncated and log.note == ""
    assert log.outcome == {"status": "ok", "error": "", "rows": str(res.t.size), "t_first": "0.0", "t_last": repr(float(res.t[-1]))}
    assert set(log.versions) == {"python", "numpy", "quadform", "mcap", "foxglove-sdk", "protobuf"}
    # the scenario is stored under its file name, with its text; no absolute path anywhere
    assert log.attachments["formation_example.yaml"] == meta["scenario_text"].encode()
    assert json.loads(log.attachments["params.json"]) == json.loads(json.dumps(meta["params"]))
    assert json.loads(log.attachments["guards.json"]) == meta["guards"]
    assert json.loads(log.attachments["summary.json"]) == res.summary
    assert log.meta["scenario_file"] == "formation_example.yaml"
    assert log.meta["formation"] == meta["formation"] and log.meta["blocks"] == meta["blocks"]
    assert "scenario_text" not in log.meta
    assert log.metadata["quadform.params"]["plant1.m"] == "4.34"
    assert log.metadata["quadform.guards"]["leader_lost.r_c"] == "15.0"
    blob = open(path, "rb").read()
    assert TESTS.encode() not in blob and b"/tmp/" not in blob


def test_topics_schemas_and_log_times(logged):
    """A third-party reader (mcap + mcap-protobuf-support) decodes every block message with the
    schema in the file: t and the ports, exact."""
    res, path, _ = logged
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == {"/leader": "quadform.LeaderExpr", "/zero3": "quadform.Constant", "/zero_tau": "quadform.Constant",
                          "/plant1": "quadform.Quadrotor", "/F1": "quadform.Constant_2", "/tau1": "quadform.Constant",
                          "/sat1": "quadform.ThrustSaturation", "/plant2": "quadform.Quadrotor", "/F2": "quadform.Constant_2",
                          "/tau2": "quadform.Constant", "/sat2": "quadform.ThrustSaturation",
                          "/formation/R1": "quadform.FormationSafety", "/formation/R2": "quadform.FormationSafety",
                          "/tf": "foxglove.FrameTransforms", "/scene/models": "foxglove.SceneUpdate",
                          "/scene/dynamic": "foxglove.SceneUpdate", "/scene/paths": "foxglove.SceneUpdate"}
        plant = next(c for c in summary.channels.values() if c.topic == "/plant1")
        assert plant.metadata["block"] == "plant1" and plant.metadata["unit.p"] == "m" and plant.metadata["unit.dq"] == "rad/s"
        assert [r["path"] for r in json.loads(plant.metadata["signals"])] == ["plant1.p", "plant1.v", "plant1.q", "plant1.dq"]
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        assert counts["/plant1"] == counts["/sat2"] == counts["/formation/R2"] == res.t.size
        assert counts["/tf"] == 61 and counts["/scene/dynamic"] == 61  # 30 Hz over 2 s, both ends
        assert counts["/scene/models"] == counts["/scene/paths"] == 3  # 1 Hz
        times, plant1, sat1, dist, tfs, models = [], [], [], [], [], []
        for _, ch, msg, dec in reader.iter_decoded_messages(topics=["/plant1", "/sat1", "/formation/R1", "/tf", "/scene/models"]):
            if ch.topic == "/plant1":
                times.append(msg.log_time)
                assert msg.publish_time == msg.log_time
                plant1.append([dec.t, dec.p.x, dec.p.y, dec.p.z, dec.v.x, dec.v.y, dec.v.z, dec.q.x, dec.q.y, dec.q.z,
                               dec.dq.x, dec.dq.y, dec.dq.z])
            elif ch.topic == "/sat1":
                sat1.append([dec.t, dec.u, dec.saturated])
            elif ch.topic == "/formation/R1":
                dist.append((dec.distance, dec.margin_avoidance, dec.margin_measurement))
            elif ch.topic == "/tf":
                tfs.append((msg.log_time, dec))
            else:
                models.append(dec)
    assert times == [int(round(t * 1e9)) for t in res.t]
    assert np.array(plant1).tobytes() == np.c_[res.t, res["plant1.p"], res["plant1.v"], res["plant1.q"], res["plant1.dq"]].tobytes()
    assert np.array(sat1).tobytes() == np.c_[res.t, res["sat1.u"], res["sat1.saturated"]].tobytes()
    d = np.linalg.norm(res["plant1.p"] - res["leader.p"], axis=1)
    np.testing.assert_allclose(np.array(dist), np.c_[d, d - 2.0, 15.0 - d], rtol=0, atol=1e-12)
    # transforms: world -> plant1 at t = 1 s is the plant's position and ZYX attitude
    lt, tf = next((lt, tf) for lt, tf in tfs if lt == 1_000_000_000)
    k = int(np.argmin(abs(res.t - 1.0)))
    by_child = {x.child_frame_id: x for x in tf.transforms}
    assert set(by_child) == {"plant1", "plant2", "leader"} and by_child["plant1"].parent_frame_id == "world"
    tr, rot = by_child["plant1"].translation, by_child["plant1"].rotation
    assert (tr.x, tr.y, tr.z) == tuple(res["plant1.p"][k])
    np.testing.assert_allclose((rot.x, rot.y, rot.z, rot.w), euler_zyx_to_quaternion(*res["plant1.q"][k]), atol=1e-15)
    assert by_child["leader"].rotation.z == pytest.approx(math.sin(0.5 * res["leader.psi"][k]))
    # scene: a model per vehicle and leader; spheres of diameter 2 r_a and 2 r_c around the leader
    ents = {e.id: e for e in models[0].entities}
    assert set(ents) == {"vehicle/plant1", "vehicle/plant2", "leader/leader"}
    assert ents["vehicle/plant1"].frame_id == "plant1" and ents["vehicle/plant1"].frame_locked
    assert sorted(s.size.x for s in ents["leader/leader"].spheres) == pytest.approx([0.3 * 0.5, 4.0, 30.0])


def test_two_runs_give_byte_identical_files(tmp_path):
    built, meta = formation()
    a, b = str(tmp_path / "a.mcap"), str(tmp_path / "b.mcap")
    run(built, meta, [McapSink(a, chunk_size=64 * 1024)], t_stop=0.5)
    built, meta = formation()
    run(built, meta, [McapSink(b, chunk_size=64 * 1024)], t_stop=0.5)
    # and one from another process, in another working directory
    c = str(tmp_path / "sub" / "c.mcap")
    os.makedirs(os.path.dirname(c))
    code = (f"import sys; sys.path.insert(0, {ROOT!r}); from tests.support.mcap import run_formation_to\n"
            f"run_formation_to({c!r}, 0.5, chunk_size={64 * 1024})")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=os.path.dirname(c), capture_output=True)
    data = open(a, "rb").read()
    assert len(data) > 10_000
    assert data == open(b, "rb").read()
    assert data == open(c, "rb").read()


def test_port_selection_logs_only_the_selected_ports(tmp_path):
    from quadform.mcaplog import McapLogError

    built, meta = formation()
    path = str(tmp_path / "sel.mcap")
    res = run(built, meta, [McapSink(path, ports=["plant*.p", "sat1.*"], scene=False)], t_stop=0.3)
    log = read_mcap(path)
    assert log.result.paths() == ["plant1.p", "sat1.u", "sat1.saturated", "plant2.p"]  # the run's order
    for p in log.result.paths():
        assert log.result[p].tobytes() == res[p].tobytes()
    assert list(log.topics) == ["/plant1", "/sat1", "/plant2", "/formation/R1", "/formation/R2"]
    assert log.topics["/plant1"].schema == log.topics["/plant2"].schema == "quadform.Quadrotor"
    assert [r["path"] for r in json.loads(log.topics["/plant1"].metadata["signals"])] == ["plant1.p"]
    with open(path, "rb") as f:
        _, _, _, dec = next(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/plant1"]))
    assert [f.name for f in dec.DESCRIPTOR.fields] == ["t", "p"]  # the message holds p only
    with pytest.raises(ValueError, match="matches no signal"):
        run(built, meta, [McapSink(str(tmp_path / "bad.mcap"), ports=["nope.*"])], t_stop=0.01)
    with pytest.raises(McapLogError, match="raw_groups='run' is no longer an option"):
        McapSink(str(tmp_path / "raw.mcap"), raw_groups="run")


def test_one_message_per_block_and_link_per_row(tmp_path):
    """No per-port messages: each logged row is one message per block with logged ports and one
    per formation link; the scene adds its own (30 Hz and 1 Hz)."""
    built, meta = formation()
    path = str(tmp_path / "count.mcap")
    res = run(built, meta, [McapSink(path)], t_stop=1.0)
    log = read_mcap(path)
    blocks = {s.block for s in res.signals}
    per_row = len(blocks) + len(meta["formation"])
    scene = {t: v.messages for t, v in log.topics.items() if t == "/tf" or t.startswith("/scene/")}
    assert scene == {"/tf": 31, "/scene/dynamic": 31, "/scene/models": 2, "/scene/paths": 2}
    assert sum(v.messages for v in log.topics.values()) == per_row * res.t.size + sum(scene.values())
    assert len(log.topics) == per_row + 4 and per_row == 13
    # with a port selection, only the blocks with selected ports
    path = str(tmp_path / "count_sel.mcap")
    res = run(built, meta, [McapSink(path, ports=["plant*.*", "leader.p"], scene=False)], t_stop=0.2)
    log = read_mcap(path)
    assert sum(v.messages for v in log.topics.values()) == (3 + 2) * res.t.size


def test_a_port_named_t_is_a_clear_error(tmp_path):
    from quadform import Block, Diagram
    from quadform.mcaplog import McapLogError

    class Clock(Block):
        type_name = "clock"

        def setup(self, p) -> None:
            self.add_output("t", (), "s", "time", depends=())

        def output(self, t, x, u, p):
            return (t,)

    d = Diagram("clock")
    d.add(Clock("clk"))
    with pytest.raises(McapLogError, match=r"output port clk\.t is named 't'.*ports="):
        run(d.build(), {}, [McapSink(str(tmp_path / "t.mcap"))], t_stop=0.01)


def test_logs_of_the_first_format_still_read(tmp_path):
    """A log written before the block topics (a topic per port plus /raw/<block> RawRow rows)
    reads back bit for bit."""
    import foxglove

    from quadform.mcaplog import metadata as md
    from quadform.mcaplog import schemas

    rng = np.random.default_rng(5)
    t = np.arange(4) * 0.25
    p, u = rng.normal(size=(4, 3)), rng.normal(size=(4, 1))
    sigs = [{"path": "b.p", "shape": [3], "unit": "m", "description": "position"}, {"path": "b.u", "shape": [], "unit": "N", "description": ""}]
    path = str(tmp_path / "v1.mcap")
    ctx = foxglove.Context()
    w = foxglove.open_mcap(path, context=ctx)
    w.write_metadata(md.RUN, {"format": "quadform-mcap/1", "signals": json.dumps(sigs)})
    raw = foxglove.Channel("/raw/b", schema=foxglove.Schema(name=schemas.RAW_ROW, encoding="protobuf", data=b""),
                           message_encoding="protobuf", context=ctx, metadata={"block": "b", "signals": json.dumps(sigs)})
    blob = schemas.RowEncoder([schemas.raw_layout(0, [1, 2, 3, 4])]).encode(np.c_[t, p, u])
    for r in range(4):
        raw.log(blob[r * len(blob) // 4:(r + 1) * len(blob) // 4], log_time=int(t[r] * 1e9))
    w.write_metadata(md.OUTCOME, md.outcome(None, 4, 0.0, 0.75))
    w.close()
    res = load_mcap(path)
    assert res.t.tobytes() == t.tobytes() and res["b.p"].tobytes() == p.tobytes() and res["b.u"].tobytes() == u[:, 0].tobytes()
    assert res.info("b.p").port.unit == "m"


def test_log_every_and_no_formation_degrades_gracefully(tmp_path):
    built, meta = formation()
    meta = {k: v for k, v in meta.items() if k not in ("formation", "blocks")}  # nothing known: heuristics only
    path = str(tmp_path / "plain.mcap")
    res = run(built, meta, [McapSink(path)], t_stop=0.2, log_every=10)
    log = read_mcap(path)
    assert log.result.t.tobytes() == res.t.tobytes() and res.t.size == 21
    assert not any(t.startswith("/formation") for t in log.topics)
    assert "/tf" in log.topics and log.topics["/tf"].messages == 7  # vehicles found by their p [m] and q [rad]
    assert "/scene/dynamic" not in log.topics


def test_writer_uses_no_wall_clock():
    """The files that write logs never read the clock (reproducible files)."""
    here = os.path.join(ROOT, "quadform", "mcaplog")
    for name in ("writer.py", "topics.py", "cast.py", "scene.py", "wire.py", "metadata.py", "schemas.py"):
        src = open(os.path.join(here, name)).read()
        assert not re.search(r"\bimport time\b|\bdatetime\b|time\.time|perf_counter|monotonic", src), name


def test_unwritable_path_is_a_clear_error(tmp_path):
    from quadform.mcaplog import McapLogError

    built, meta = formation()
    with pytest.raises(McapLogError, match="cannot create"):
        run(built, meta, [McapSink(str(tmp_path / "no" / "such" / "dir" / "x.mcap"))], t_stop=0.01)


def test_log_closed_before_any_row_reads_as_empty(tmp_path):
    from quadform import Simulator, SolverOptions

    built, meta = formation()
    sim = Simulator(built, SolverOptions(t_stop=0.01, dt=1e-3))
    path = str(tmp_path / "empty.mcap")
    sink = McapSink(path)
    sink.open(sim.signals, meta)
    sink.close(None, "failed before the first step")
    log = read_mcap(path)
    assert log.result.t.size == 0 and log.result.data.shape == (0, sim.S.size)
    assert log.result.signals == sim.signals
    assert log.outcome["status"] == "error" and log.outcome["rows"] == "0"


def test_the_records_sanitize_meta_once_with_the_same_result(tmp_path):
    """open_records / open_attachments sanitize ``meta`` in one pass (issue 14: it was six, a
    third of opening a log): the records are those of sanitizing each part on its own."""
    from quadform.mcaplog import metadata as md

    here = tmp_path / "gains.csv"
    here.write_text("1\n")
    params = {"ctrl": {"K": np.array([1.5, -2.0]), "file": str(here), "tags": {"b", "a"}}, 2: np.float32(0.25)}
    meta = {"params": params, "guards": {"r_a": np.float64(0.5)}, "scenario_text": "a: 1\n", "note": str(here)}
    recs = dict(md.open_records(meta, [{"path": "a.b", "shape": [3]}], "s.yaml"))
    atts = {name: data for name, _, data in md.open_attachments(meta, "s.yaml", stored=md.sanitized_meta(meta, False))}
    clean = md.sanitize(params)
    assert recs[md.PARAMS] == md.flatten(clean) and recs[md.PARAMS]["ctrl.file"] == "gains.csv"
    assert recs[md.PARAMS]["ctrl.K"] == "[1.5,-2.0]" and recs[md.PARAMS]["ctrl.tags"] == '["a","b"]'
    assert recs[md.GUARDS] == {"r_a": "0.5"}
    assert json.loads(recs[md.META]["json"]) == {"params": json.loads(md.dumps(clean)), "guards": {"r_a": 0.5},
                                                  "note": "gains.csv"}
    assert atts["params.json"] == md.dumps(clean).encode() and atts["guards.json"] == b'{"r_a":0.5}'
    assert atts == {name: data for name, _, data in md.open_attachments(meta, "s.yaml")}
