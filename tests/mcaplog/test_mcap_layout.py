"""The Foxglove layouts refer to topics and fields the writer really produces."""
from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool
from google.protobuf.descriptor import FieldDescriptor
from mcap.reader import make_reader

from quadform.mcaplog import McapSink, read_mcap
from quadform.mcaplog.layout import build_layout
from quadform_blocks import layout_file
from quadform_blocks.layout import default_layout
from tests.support.mcap import ROOT, formation, run


def message_paths(path: str) -> dict[str, set[str]]:
    """topic -> every Plot message path of its protobuf schema (``p.x``, ``F``, ``eta1[]``),
    from the schemas stored in the file."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    out = {}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        if not schema.name.startswith("quadform."):
            continue
        pool = descriptor_pool.DescriptorPool()
        for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
            pool.Add(fd)
        paths = set()

        def walk(desc, prefix):
            for fld in desc.fields:
                name = prefix + fld.name
                if fld.type == FieldDescriptor.TYPE_MESSAGE:
                    walk(fld.message_type, name + ".")
                elif fld.is_repeated:
                    paths.add(name + "[]")
                else:
                    paths.add(name)
        walk(pool.FindMessageTypeByName(schema.name), "")
        out[ch.topic] = paths
    return out


def _split(p: str) -> tuple[str, str]:
    """``/f1/plant.q.x`` -> (``/f1/plant``, ``q.x``); ``/f1/ctrl.eta1[0]`` -> (..., ``eta1[]``)."""
    m = re.fullmatch(r"(/[^.]+)\.([A-Za-z_][A-Za-z0-9_.]*?)(\[\d+\])?", p)
    assert m, p
    return m.group(1), m.group(2) + ("[]" if m.group(3) else "")


def _paths(layout: dict) -> list[str]:
    return [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]


def _panels_in_tree(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels_in_tree(node["first"]) + _panels_in_tree(node["second"])


def test_shipped_layout_is_the_default_layout():
    assert layout_file() == Path(ROOT) / "blocks" / "data" / "foxglove_layout.json"
    with open(layout_file()) as f:
        shipped = json.load(f)
    assert shipped == default_layout()
    assert sorted(_panels_in_tree(shipped["layout"])) == sorted(shipped["configById"])
    assert shipped["configById"]["3D!scene"]["followTf"] == "world"
    paths = _paths(shipped)
    for expected in ("/f1/plant.q.x", "/f2/plant.q.z", "/formation/R2.distance", "/formation/R1.margin_avoidance",
                     "/f2/sat.u", "/f2/ctrl.tau.y", "/f1/sensor.e1.x"):
        assert expected in paths
    assert not any(p.startswith("/f1/ctrl.e1") for p in paths)  # errors from the sensors only


def test_shipped_layout_fits_the_paper_scenario(tmp_path):
    """Every message path of the shipped layout exists in a log of scenarios/paper_iv_a.yaml."""
    scen = os.path.join(ROOT, "scenarios", "paper_iv_a.yaml")
    if not os.path.exists(scen):
        pytest.skip("scenarios/paper_iv_a.yaml is not there")
    from quadform.scenario import load_scenario
    from quadform.scenario import run as run_scenario

    path = str(tmp_path / "iva.mcap")
    run_scenario(load_scenario(scen, ["time.stop=0.05"]), out=path)
    log = read_mcap(path)
    fields = message_paths(path)
    for p in _paths(default_layout()):
        topic, field = _split(p)
        assert topic in fields and field in fields[topic], p
    for topic in default_layout()["configById"]["3D!scene"]["topics"]:
        assert log.topics[topic].messages > 0


def test_layout_of_a_log_uses_its_topics_and_fields(tmp_path):
    path = str(tmp_path / "run.mcap")
    built, meta = formation()
    run(built, meta, [McapSink(path)], t_stop=0.2)
    log = read_mcap(path)
    layout = build_layout(log.result.signals, log.meta)
    paths = _paths(layout)
    assert paths
    fields = message_paths(path)
    assert fields["/plant1"] >= {"t", "p.x", "p.y", "p.z", "q.z", "dq.x"} and fields["/sat1"] >= {"u", "saturated"}
    for p in paths:
        topic, field = _split(p)
        assert topic in fields and field in fields[topic], p
    titles = {cfg.get("title") for cfg in layout["configById"].values()}
    assert {"Distances to the leader [m]", "Euler angles [rad]", "Thrust [N]", "Torques [N*m]"} <= titles
    for topic in layout["configById"]["3D!scene"]["topics"]:
        assert topic in log.topics


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_layout_without_formation_has_no_distance_plots(tmp_path):
    built, meta = formation()
    path = str(tmp_path / "run.mcap")
    run(built, {"blocks": meta["blocks"]}, [McapSink(path)], t_stop=0.1)
    log = read_mcap(path)
    layout = build_layout(log.result.signals, log.meta)
    assert "Plot!distances" not in layout["configById"] and "Plot!euler" in layout["configById"]


def test_without_decorators_the_layout_has_the_engine_panels_only(tmp_path):
    """The formation's panels come from its decorator: the engine alone plots the errors, Euler
    angles, forces and torques it finds."""
    path = str(tmp_path / "run.mcap")
    built, meta = formation()
    run(built, meta, [McapSink(path, scene=False)], t_stop=0.1)
    log = read_mcap(path)
    plain = build_layout(log.result.signals, log.meta, decorators=[])
    assert set(plain["configById"]) == {"3D!scene", "Plot!euler", "Plot!forces", "Plot!torques"}
    assert plain["configById"]["Plot!forces"]["title"] == "Forces [N]"
    full = build_layout(log.result.signals, log.meta)
    assert {"Plot!distances", "Plot!margins", "Plot!thrust"} <= set(full["configById"]) and "Plot!forces" not in full["configById"]
    assert [p["value"] for p in full["configById"]["Plot!thrust"]["paths"]] == ["/sat1.u", "/sat2.u"]
