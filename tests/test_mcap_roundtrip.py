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
from test_mcap_support import ROOT, TESTS, formation, run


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
    res, path, _ = logged
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics["/plant1/p"] == "quadform.Vector3" and topics["/sat1/u"] == "quadform.Scalar"
        assert topics["/raw/plant1"] == "quadform.RawRow" and topics["/formation/R1"] == "quadform.FormationSafety"
        assert topics["/tf"] == "foxglove.FrameTransforms" and topics["/scene/models"] == "foxglove.SceneUpdate"
        counts = {summary.channels[c].topic: n for c, n in summary.statistics.channel_message_counts.items()}
        assert counts["/plant1/p"] == counts["/raw/sat2"] == counts["/formation/R2"] == res.t.size
        assert counts["/tf"] == 61 and counts["/scene/dynamic"] == 61  # 30 Hz over 2 s, both ends
        assert counts["/scene/models"] == counts["/scene/paths"] == 3  # 1 Hz
        times, pz, dist, tfs, models = [], [], [], [], []
        for _, ch, msg, dec in reader.iter_decoded_messages(topics=["/plant1/p", "/formation/R1", "/tf", "/scene/models"]):
            if ch.topic == "/plant1/p":
                times.append(msg.log_time)
                assert msg.publish_time == msg.log_time
                pz.append(dec.z)
            elif ch.topic == "/formation/R1":
                dist.append((dec.distance, dec.margin_avoidance, dec.margin_measurement))
            elif ch.topic == "/tf":
                tfs.append((msg.log_time, dec))
            else:
                models.append(dec)
    assert times == [int(round(t * 1e9)) for t in res.t]
    assert np.array(pz).tobytes() == res["plant1.p"][:, 2].tobytes()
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
    code = (f"import sys; sys.path.insert(0, {TESTS!r}); from test_mcap_support import run_formation_to\n"
            f"run_formation_to({c!r}, 0.5, chunk_size={64 * 1024})")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=os.path.dirname(c), capture_output=True)
    data = open(a, "rb").read()
    assert len(data) > 10_000
    assert data == open(b, "rb").read()
    assert data == open(c, "rb").read()


def test_port_selection_and_raw_groups(tmp_path):
    built, meta = formation()
    path = str(tmp_path / "sel.mcap")
    res = run(built, meta, [McapSink(path, ports=["plant*.p", "sat1.*"], raw_groups="run", scene=False)], t_stop=0.3)
    log = read_mcap(path)
    assert log.result.paths() == ["plant1.p", "sat1.u", "sat1.saturated", "plant2.p"]  # the run's order
    for p in log.result.paths():
        assert log.result[p].tobytes() == res[p].tobytes()
    assert [t for t in log.topics if t.startswith("/raw")] == ["/raw"]
    assert not any(t.startswith("/scene") or t == "/tf" for t in log.topics)
    with pytest.raises(ValueError, match="matches no signal"):
        run(built, meta, [McapSink(str(tmp_path / "bad.mcap"), ports=["nope.*"])], t_stop=0.01)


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
    for name in ("writer.py", "topics.py", "scene.py", "metadata.py", "schemas.py"):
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
