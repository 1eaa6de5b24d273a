"""Foxglove layouts (the app's JSON: ``configById`` + ``layout`` tree) for quadform logs.

``build_layout(signals, meta)`` picks the message paths of one run: a 3D panel in the world
frame with the scene, and plots of tracking errors, formation distances and margins, Euler
angles, thrust and torques. ``default_layout()`` is the one the paper package ships
(``quadform_blocks.layout_file()``), for the naming of ``scenarios/paper_iv_a.yaml``
(leader ``leader``; followers ``f1``, ``f2`` with blocks ``plant``, ``sensor`` (error ``e1``),
``ctrl`` (torque ``tau``), ``sat`` (thrust ``u``); links ``R1``, ``R2``).
"""
from __future__ import annotations

import json
import re
from typing import Any, Sequence

from ..ports import Port, canonical_unit
from ..result import SignalInfo
from .scene import find_cast, link_ends
from .topics import topic_of

_ERR = re.compile(r"^e(\d*|_.*|rr.*|rror.*)$")


def _components(s: SignalInfo) -> list[tuple[str, str]]:
    """(message path suffix, label suffix) of each entry of a port, in its block's message."""
    name = s.port.name
    if s.port.shape == ():
        return [(f".{name}", "")]
    if s.port.shape == (3,):
        return [(f".{name}.{c}", f".{c}") for c in "xyz"]
    return [(f".{name}[{i}]", f"[{i}]") for i in range(s.port.size)]


def _series(s: SignalInfo, names: Sequence[str] | None = None) -> list[dict[str, Any]]:
    out = []
    for i, (suffix, lab) in enumerate(_components(s)):
        label = f"{s.path}{'.' + names[i] if names else lab}"
        out.append({"value": topic_of(s.block) + suffix, "enabled": True, "timestampMethod": "receiveTime", "label": label})
    return out


def _plot(title: str, paths: list[dict[str, Any]]) -> dict[str, Any]:
    return {"title": title, "paths": paths, "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True,
            "legendDisplay": "floating", "showPlotValuesInLegend": False, "isSynced": True, "xAxisVal": "timestamp",
            "sidebarDimension": 240}


def _three_d(follow: str = "world") -> dict[str, Any]:
    return {
        "cameraState": {"perspective": True, "distance": 40.0, "phi": 55.0, "thetaOffset": 45.0, "targetOffset": [0, 0, 0],
                        "target": [0, 0, 0], "targetOrientation": [0, 0, 0, 1], "fovy": 45, "near": 0.5, "far": 5000},
        "followMode": "follow-position",
        "followTf": follow,
        "scene": {"transforms": {"showLabel": False, "axisScale": 0.5}},
        "transforms": {},
        "topics": {"/scene/models": {"visible": True}, "/scene/dynamic": {"visible": True}, "/scene/paths": {"visible": True}},
        "layers": {"grid": {"visible": True, "frameLocked": True, "label": "Grid", "instanceId": "grid", "layerId": "foxglove.Grid",
                            "size": 100, "divisions": 50, "lineWidth": 1, "color": "#248eff66", "position": [0, 0, 0],
                            "rotation": [0, 0, 0], "order": 1}},
        "publish": {"type": "point", "poseTopic": "/move_base_simple/goal", "pointTopic": "/clicked_point",
                    "poseEstimateTopic": "/initialpose", "poseEstimateXDeviation": 0.5, "poseEstimateYDeviation": 0.5,
                    "poseEstimateThetaDeviation": 0.26179939},
        "imageMode": {},
    }


def _stack(ids: list[str], direction: str) -> Any:
    """A split tree giving each panel the same share."""
    if len(ids) == 1:
        return ids[0]
    return {"first": ids[0], "second": _stack(ids[1:], direction), "direction": direction,
            "splitPercentage": round(100.0 / len(ids), 2)}


def build_layout(signals: Sequence[SignalInfo], meta: dict[str, Any]) -> dict[str, Any]:
    """A layout for a run with these (logged) signals and this ``meta``."""
    cast = find_cast(signals, meta)
    by_path = {s.path: s for s in signals}
    nm = canonical_unit("N*m")
    form = [f for f in meta.get("formation") or [] if isinstance(f, dict)]
    types = meta.get("blocks") or {}
    sensors = {str(f["sensor"]) for f in form if f.get("sensor")}
    controllers = {str(f["controller"]) for f in form if f.get("controller")}
    err_sigs = [s for s in signals if _ERR.match(s.port.name)]
    if any(s.block in sensors for s in err_sigs):  # the sensors' errors, not their copies in the controllers
        err_sigs = [s for s in err_sigs if s.block in sensors]
    errors = [x for s in err_sigs for x in _series(s)]
    dist = [{"value": f"/formation/{k.name}.distance", "enabled": True, "timestampMethod": "receiveTime", "label": f"{k.name} l"}
            for k in cast.links]
    margins = [{"value": f"/formation/{k.name}.{f}", "enabled": True, "timestampMethod": "receiveTime", "label": f"{k.name} {lab}"}
               for k in cast.links for f, lab in (("margin_avoidance", "l - r_a"), ("margin_measurement", "r_c - l"))]
    euler = [x for v in cast.vehicles if v.q for x in _series(by_path[f"{v.path}.q"], ("phi", "theta", "psi"))]
    thrust_paths = [t for t in (link_ends(f)[2] for f in form) if t in by_path]
    if not thrust_paths:  # scalar forces [N]
        thrust_paths = [s.path for s in signals if s.port.shape == () and canonical_unit(s.port.unit) == "N"]
    thrust = [x for p in thrust_paths for x in _series(by_path[p])]
    tq = [s for s in signals if s.port.size == 3 and canonical_unit(s.port.unit) == nm and types.get(s.block) != "disturbance"]
    if any(s.block in controllers for s in tq):  # the controllers' torques
        tq = [s for s in tq if s.block in controllers]
    torques = [x for s in tq for x in _series(s)]
    plots = [("Plot!errors", "Tracking errors", errors), ("Plot!distances", "Distances to the leader [m]", dist),
             ("Plot!margins", "Safety margins [m] (> 0 is safe)", margins), ("Plot!euler", "Euler angles [rad]", euler),
             ("Plot!thrust", "Thrust [N]", thrust), ("Plot!torques", "Torques [N*m]", torques)]
    config: dict[str, Any] = {"3D!scene": _three_d()}
    ids = []
    for pid, title, paths in plots:
        if paths:
            config[pid] = _plot(title, paths)
            ids.append(pid)
    if len(ids) > 3:  # plots in two columns beside the 3D view
        half = (len(ids) + 1) // 2
        plots_tree: Any = {"first": _stack(ids[:half], "column"), "second": _stack(ids[half:], "column"),
                           "direction": "row", "splitPercentage": 50}
    else:
        plots_tree = _stack(ids, "column") if ids else None
    tree: Any = "3D!scene" if plots_tree is None else {"first": "3D!scene", "second": plots_tree,
                                                        "direction": "row", "splitPercentage": 45}
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "linkedGlobalVariables": [],
            "playbackConfig": {"speed": 1.0}, "layout": tree}


def default_signals() -> tuple[list[SignalInfo], dict[str, Any]]:
    """Signals and meta of the example formation the shipped layout is made for (the naming of
    ``scenarios/paper_iv_a.yaml``: followers ``f<i>`` with blocks plant, sensor, ctrl, sat)."""
    ports: list[tuple[str, Port]] = [("leader", Port("p", (3,), "m")), ("leader", Port("psi", (), "rad"))]
    formation = []
    blocks = {"leader": "leader_iv_a"}
    for i in (1, 2):
        f = f"f{i}"
        ports += [(f"{f}.plant", Port("p", (3,), "m")), (f"{f}.plant", Port("v", (3,), "m/s")),
                  (f"{f}.plant", Port("q", (3,), "rad")), (f"{f}.plant", Port("dq", (3,), "rad/s")),
                  (f"{f}.sensor", Port("e1", (3,), "1", "unified formation error e1")),
                  (f"{f}.ctrl", Port("F", (), "N")), (f"{f}.ctrl", Port("tau", (3,), "N*m")),
                  (f"{f}.ctrl", Port("e1", (3,), "1")), (f"{f}.sat", Port("u", (), "N"))]
        blocks |= {f"{f}.plant": "quadrotor", f"{f}.sensor": "formation_sensor", f"{f}.ctrl": "proposed",
                   f"{f}.sat": "thrust_saturation"}
        formation.append({"name": f"R{i}", "leader": "leader", "plant": f"{f}.plant", "sensor": f"{f}.sensor",
                          "controller": f"{f}.ctrl", "saturation": f"{f}.sat", "r_a": 2.0, "r_c": 15.0})
    signals, off = [], 0
    for block, port in ports:
        signals.append(SignalInfo(f"{block}.{port.name}", off, port))
        off += port.size
    return signals, {"blocks": blocks, "formation": formation}


def default_layout() -> dict[str, Any]:
    return build_layout(*default_signals())


def dumps(layout: dict[str, Any]) -> str:
    return json.dumps(layout, indent=2) + "\n"
