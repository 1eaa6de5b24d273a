"""Foxglove layouts (the app's JSON: ``configById`` + ``layout`` tree) for quadform logs.

``build_layout(signals, meta)`` picks the message paths of one run: a 3D panel in the world
frame with the scene, and plots (``Panel``) of tracking errors (ports named ``e``, ``e1``,
``err``...), the Euler angles of the bodies, scalar forces [N] and 3-vector torques [N*m]. The
scene decorations edit that list of panels (``cast.Decoration.panels``) before it is laid out:
the 3D panel on the left, the plots beside it.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from typing import Any, Sequence

from ..ports import canonical_unit
from ..result import SignalInfo
from .cast import bind_scene
from .topics import topic_of

_ERR = re.compile(r"^e(\d*|_.*|rr.*|rror.*)$")


@dataclass
class Panel:
    """A plot panel: its id in ``configById`` (``"Plot!errors"``), title and series (``series``)."""

    id: str
    title: str
    paths: list[dict[str, Any]] = field(default_factory=list)


def _components(s: SignalInfo) -> list[tuple[str, str]]:
    """(message path suffix, label suffix) of each entry of a port, in its block's message."""
    name = s.port.name
    if s.port.shape == ():
        return [(f".{name}", "")]
    if s.port.shape == (3,):
        return [(f".{name}.{c}", f".{c}") for c in "xyz"]
    return [(f".{name}[{i}]", f"[{i}]") for i in range(s.port.size)]


def series(s: SignalInfo, names: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """The Plot series of every entry of a signal (its block's message path, a label)."""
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


def error_signals(signals: Sequence[SignalInfo]) -> list[SignalInfo]:
    """The tracking errors: ports named ``e``, ``e1``, ``e_x``, ``err``, ``error``..."""
    return [s for s in signals if _ERR.match(s.port.name)]


def torque_signals(signals: Sequence[SignalInfo]) -> list[SignalInfo]:
    """3-vector outputs in N*m."""
    nm = canonical_unit("N*m")
    return [s for s in signals if s.port.size == 3 and canonical_unit(s.port.unit) == nm]


def panels(signals: Sequence[SignalInfo], meta: dict[str, Any], decorators: Sequence[Any] | None = None) -> list[Panel]:
    """The plot panels of a run, as the decorations (default: the registered ones) edit them;
    panels without series are left out."""
    scene = bind_scene(signals, meta, decorators)
    by_path = {s.path: s for s in signals}
    euler = [x for b in scene.vehicles if b.q and f"{b.path}.q" in by_path
             for x in series(by_path[f"{b.path}.q"], ("phi", "theta", "psi"))]
    forces = [x for s in signals if s.port.shape == () and canonical_unit(s.port.unit) == "N" for x in series(s)]
    out = [Panel("Plot!errors", "Tracking errors", [x for s in error_signals(signals) for x in series(s)]),
           Panel("Plot!euler", "Euler angles [rad]", euler),
           Panel("Plot!forces", "Forces [N]", forces),
           Panel("Plot!torques", "Torques [N*m]", [x for s in torque_signals(signals) for x in series(s)])]
    for d in scene.decorations:
        if d.panels is not None:
            out = list(d.panels(out))
    return [p for p in out if p.paths]


def build_layout(signals: Sequence[SignalInfo], meta: dict[str, Any], decorators: Sequence[Any] | None = None) -> dict[str, Any]:
    """A layout for a run with these (logged) signals and this ``meta``: the 3D scene and ``panels``."""
    config: dict[str, Any] = {"3D!scene": _three_d()}
    ids = []
    for p in panels(signals, meta, decorators):
        if p.id in config:
            raise ValueError(f"layout: two panels have the id {p.id!r}")
        config[p.id] = _plot(p.title, p.paths)
        ids.append(p.id)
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


def dumps(layout: dict[str, Any]) -> str:
    return json.dumps(layout, indent=2) + "\n"
