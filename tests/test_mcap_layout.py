"""The Foxglove layouts refer to topics and fields the writer really produces."""
from __future__ import annotations

import json
import os
import re

import pytest

from quadform.mcaplog import McapSink, read_mcap
from quadform.mcaplog.layout import build_layout, default_layout
from test_mcap_support import ROOT, formation, run

FIELDS = {"quadform.Scalar": {"value"}, "quadform.Vector3": {"x", "y", "z"}, "quadform.Vector": {"data"},
          "quadform.FormationSafety": {"distance", "margin_avoidance", "margin_measurement"}}


def _paths(layout: dict) -> list[str]:
    return [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]


def _panels_in_tree(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels_in_tree(node["first"]) + _panels_in_tree(node["second"])


def test_shipped_layout_is_the_default_layout():
    with open(os.path.join(ROOT, "quadform", "data", "foxglove_layout.json")) as f:
        shipped = json.load(f)
    assert shipped == default_layout()
    assert sorted(_panels_in_tree(shipped["layout"])) == sorted(shipped["configById"])
    assert shipped["configById"]["3D!scene"]["followTf"] == "world"
    paths = _paths(shipped)
    for expected in ("/f1/plant/q.x", "/f2/plant/q.z", "/formation/R2.distance", "/formation/R1.margin_avoidance",
                     "/f2/sat/u.value", "/f2/ctrl/tau.y", "/f1/sensor/e1.x"):
        assert expected in paths
    assert not any(p.startswith("/f1/ctrl/e1") for p in paths)  # errors from the sensors only


def test_shipped_layout_fits_the_paper_scenario(tmp_path):
    """Every message path of the shipped layout exists in a log of scenarios/paper_iv_a.yaml."""
    scen = os.path.join(ROOT, "scenarios", "paper_iv_a.yaml")
    if not os.path.exists(scen):
        pytest.skip("scenarios/paper_iv_a.yaml is not there")
    from quadform.scenario import load_scenario, run as run_scenario

    path = str(tmp_path / "iva.mcap")
    run_scenario(load_scenario(scen, ["time.stop=0.05"]), out=path)
    log = read_mcap(path)
    for p in _paths(default_layout()):
        topic, field = re.fullmatch(r"(/[^.]+)\.([a-z_]+)(?:\[\d+\])?", p).groups()
        assert topic in log.topics and field in FIELDS[log.topics[topic].schema], p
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
    for p in paths:
        m = re.fullmatch(r"(/[^.]+)\.([a-z_]+)(\[\d+\])?", p)
        assert m, p
        topic, field = m.group(1), m.group(2)
        assert topic in log.topics, p
        assert field in FIELDS[log.topics[topic].schema], p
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
