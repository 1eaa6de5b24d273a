"""The formation's Foxglove layout: its plot panels and the layout shipped with the package.

``formation_panels`` edits the engine's panels (``quadform.mcaplog.layout``) for a formation:
the errors of the sensors (not their copies in the controllers), the distances to the leader
and the safety margins of every link, the thrust of the links' saturations and the torques of
the controllers (never those of disturbance blocks). ``default_layout()`` is the layout shipped
as ``layout_file()`` (``python -m quadform_blocks.layout`` writes it again), for the naming of
``scenarios/paper_iv_a.yaml``: leader ``leader``; followers ``f1``, ``f2`` with blocks
``plant``, ``sensor`` (error ``e1``), ``ctrl`` (torque ``tau``), ``sat`` (thrust ``u``);
links ``R1``, ``R2``.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any, Sequence

from quadform.mcaplog.layout import Panel, build_layout, dumps, error_signals, series, torque_signals
from quadform.ports import Port
from quadform.result import SignalInfo

from .links import entries, link_ends
from .resources import layout_file

if TYPE_CHECKING:
    from quadform.mcaplog.cast import Scene

    from .scene import Link


def _series(topic: str, label: str) -> dict[str, Any]:
    return {"value": topic, "enabled": True, "timestampMethod": "receiveTime", "label": label}


def formation_panels(panels: list[Panel], scene: Scene, links: Sequence[Link]) -> list[Panel]:
    """The engine's ``panels`` with the formation's (see module docstring)."""
    form = [f for f in entries(scene.meta) if isinstance(f, dict)]
    types = scene.meta.get("blocks") or {}
    sensors = {str(f["sensor"]) for f in form if f.get("sensor")}
    controllers = {str(f["controller"]) for f in form if f.get("controller")}
    by_path = {s.path: s for s in scene.signals}
    out = list(panels)
    errors = error_signals(scene.signals)
    tq = [s for s in torque_signals(scene.signals) if types.get(s.block) != "disturbance"]
    if any(s.block in controllers for s in tq):  # the controllers' torques
        tq = [s for s in tq if s.block in controllers]
    thrust = [t for t in (link_ends(f)[2] for f in form) if t in by_path]
    for i, p in enumerate(out):
        if p.id == "Plot!errors" and any(s.block in sensors for s in errors):  # not the controllers' copies
            out[i] = Panel(p.id, p.title, [x for s in errors if s.block in sensors for x in series(s)])
        elif p.id == "Plot!torques":
            out[i] = Panel(p.id, p.title, [x for s in tq for x in series(s)])
        elif p.id == "Plot!forces" and thrust:
            out[i] = Panel("Plot!thrust", "Thrust [N]", [x for t in thrust for x in series(by_path[t])])
    dist = [_series(f"/formation/{k.name}.distance", f"{k.name} l") for k in links]
    margins = [_series(f"/formation/{k.name}.{f}", f"{k.name} {lab}")
               for k in links for f, lab in (("margin_avoidance", "l - r_a"), ("margin_measurement", "r_c - l"))]
    at = next((i + 1 for i, p in enumerate(out) if p.id == "Plot!errors"), 0)
    out[at:at] = [Panel("Plot!distances", "Distances to the leader [m]", dist),
                  Panel("Plot!margins", "Safety margins [m] (> 0 is safe)", margins)]
    return out


def example_signals() -> tuple[list[SignalInfo], dict[str, Any]]:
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
    """The layout of ``example_signals`` with the formation decorator alone."""
    from .scene import FormationScene

    return build_layout(*example_signals(), decorators=[FormationScene()])


if __name__ == "__main__":
    layout_file().write_text(dumps(default_layout()))
    print(f"wrote {layout_file()}")
