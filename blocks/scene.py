"""The formation in a log: the paper's scene decorator (entry point ``quadform.scene`` ``formation``).

It binds to a run whose ``meta["formation"]`` lists leader-follower links, or whose blocks are
typed ``leader*`` or ``quadrotor`` (``meta["blocks"]``):

* leader: a block whose type starts with ``leader`` or that a formation entry names as leader,
  with a 3-vector output ``p``: a *reference* body, turning by its yaw ``psi`` if it has one;
* formation link (``meta["formation"]``, ``quadform_blocks.links``): ``name``, ``leader``, the
  follower's plant (a vehicle body), ``r_a``, ``r_c`` and the thrust signal;
* ``/formation/<name>`` (``quadform.FormationSafety``), one message per logged row: the
  distance l, the avoidance margin l - r_a and the measurement margin r_c - l;
* ``/scene/dynamic``: a line leader -> follower per link (green inside r_a < l < r_c, red
  outside) and an arrow along the body z axis per follower with a thrust signal (its length
  ``thrust_scale`` m per N);
* ``/scene/models``: quadrotors (a '+' of arms, rotors, body) for the blocks typed quadrotor and
  the followers; the avoidance (r_a) and measurement (r_c) spheres around each leader;
* the Foxglove layout's formation panels (``quadform_blocks.layout``) and, for ``replay --plot``,
  ``formation_distances.png`` (``quadform_blocks.plots``).

Problems (a link naming no vehicle, a thrust that is no scalar output) become warnings.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from foxglove.messages import CubePrimitive, CylinderPrimitive, SpherePrimitive, Vector3

from quadform.mcaplog.cast import REFERENCE, Body, Decoration, RowTopic, Scene
from quadform.mcaplog.scene import color, pose
from quadform.mcaplog.schemas import doubles_descriptor_set, fixed_fields
from quadform.mcaplog.wire import WORLD, arrow_entity, line_entity

from .layout import formation_panels
from .links import entries, link_ends

SAFETY = "quadform.FormationSafety"  # the message name of logs written before the paper package had it
SAFETY_FIELDS = ("distance", "margin_avoidance", "margin_measurement")
_ARROW_UP_XYZW = (0.0, -math.sqrt(0.5), 0.0, math.sqrt(0.5))  # +x -> +z
_LINK_OK, _LINK_BAD, _THRUST = (0.2, 0.85, 0.3, 1.0), (1.0, 0.1, 0.1, 1.0), (1.0, 0.6, 0.0, 1.0)  # rgba


@dataclass
class Link:
    name: str
    follower: Body
    leader: Body
    r_a: float
    r_c: float


@dataclass
class Formation:
    """The formation of one run, resolved to the scene's bodies and row columns."""

    leaders: list[Body] = field(default_factory=list)
    links: list[Link] = field(default_factory=list)
    thrust: dict[str, int] = field(default_factory=dict)  # vehicle path -> column of its thrust [N]
    quadrotors: set[str] = field(default_factory=set)  # the vehicles drawn as quadrotors


def find_formation(scene: Scene) -> Formation:
    """Make the leaders reference bodies, add the quadrotors the engine did not find, resolve
    the links (see module docstring); problems become ``scene.note``s."""
    types: dict[str, Any] = dict(scene.meta.get("blocks") or {})
    formation = entries(scene.meta)
    named = {f.get("leader") for f in formation if isinstance(f, dict)}
    out = Formation()
    for b in scene.blocks:
        kind = str(types.get(b, ""))
        if not (kind.startswith("leader") or b in named or kind == "quadrotor"):
            continue
        p = scene.columns(f"{b}.p", 3)
        if p is None:
            continue
        body = scene.body(b) or scene.add_body(b, p)
        if kind.startswith("leader") or b in named:
            psi = scene.columns(f"{b}.psi", 1)
            body.role, body.q, body.yaw = REFERENCE, None, psi[0] if psi else None
            out.leaders.append(body)
            continue
        out.quadrotors.add(b)
        body.q = body.q or scene.columns(f"{b}.q", 3)
        if body.q is None:
            scene.note(f"vehicle {b!r} has no 3-vector output q; drawn without attitude")
    vehicles = {v.path: v for v in scene.vehicles}
    leaders = {ld.path: ld for ld in out.leaders}
    for i, f in enumerate(formation):
        if not isinstance(f, dict):
            scene.note(f"formation entry {i + 1} is not a mapping; ignored")
            continue
        name = str(f.get("name") or f"F{i + 1}")
        fpath, lpath, thrust = link_ends(f)
        fol, lead = vehicles.get(fpath or ""), leaders.get(lpath or "")
        if fol is None or lead is None:
            scene.note(f"formation entry {name!r}: follower {fpath!r} or leader {lpath!r} "
                       "is not a vehicle/leader with output p; ignored")
            continue
        if thrust:
            tc = scene.columns(thrust, 1)
            if tc is None:
                scene.note(f"formation entry {name!r}: thrust signal {thrust!r} is not a scalar output; no thrust arrow")
            else:
                out.thrust[fol.path] = tc[0]
        out.quadrotors.add(fol.path)
        out.links.append(Link(name, fol, lead, float(f.get("r_a", math.nan)), float(f.get("r_c", math.nan))))
    return out


def safety_columns(rows: np.ndarray, links: Sequence[Link]) -> np.ndarray:
    """(n, 3 * len(links)): per link the distance l, l - r_a and r_c - l, for each row."""
    out = np.empty((rows.shape[0], 3 * len(links)))
    for j, k in enumerate(links):
        d = rows[:, k.follower.p] - rows[:, k.leader.p]
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        out[:, 3 * j] = dist
        out[:, 3 * j + 1] = dist - k.r_a
        out[:, 3 * j + 2] = k.r_c - dist
    return out


def quadrotor_parts(body: Body, size: float, parts: dict[str, Any]) -> dict[str, Any]:
    """The body of a vehicle's model made a quadrotor: a '+' of arms of length ``size``, a hub,
    a red marker on the +x arm and four translucent rotors (its label kept)."""
    a, c = size, body.color or (0.5, 0.5, 0.5)
    arms = [CubePrimitive(pose=pose(), size=Vector3(x=2 * a, y=0.04 * a / 0.5, z=0.03), color=color(c)),
            CubePrimitive(pose=pose(), size=Vector3(x=0.04 * a / 0.5, y=2 * a, z=0.03), color=color(c)),
            CubePrimitive(pose=pose(), size=Vector3(x=0.3 * a, y=0.3 * a, z=0.12 * a), color=color(c)),
            CubePrimitive(pose=pose(x=a), size=Vector3(x=0.12 * a, y=0.12 * a, z=0.06 * a), color=color((1.0, 0.2, 0.2)))]
    rotors = [CylinderPrimitive(pose=pose(x=x, y=y, z=0.03), size=Vector3(x=0.7 * a, y=0.7 * a, z=0.02),
                                bottom_scale=1.0, top_scale=1.0, color=color(c, 0.45))
              for x, y in ((a, 0.0), (-a, 0.0), (0.0, a), (0.0, -a))]
    return {**parts, "cubes": arms, "cylinders": rotors}


def safety_spheres(leader: Body, links: Sequence[Link]) -> list[SpherePrimitive]:
    """The avoidance (r_a, red) and measurement (r_c, blue) spheres around a leader, once per
    distinct (r_a, r_c) of its links."""
    seen: set[tuple[float, float]] = set()
    out = []
    for k in links:
        if k.leader is not leader or (k.r_a, k.r_c) in seen:
            continue
        seen.add((k.r_a, k.r_c))
        for r, rgb, alpha in ((k.r_a, (0.9, 0.1, 0.1), 0.18), (k.r_c, (0.2, 0.5, 1.0), 0.06)):
            if math.isfinite(r) and r > 0:
                out.append(SpherePrimitive(pose=pose(), size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=color(rgb, alpha)))
    return out


class FormationScene:
    """The paper's scene decorator (a ``quadform.plugins.SceneDecorator``)."""

    name = "formation"

    def __init__(self, thrust_scale: float = 0.02) -> None:
        self.thrust_scale = thrust_scale  # thrust arrow length per newton [m/N]

    def bind(self, scene: Scene) -> Decoration | None:
        form = find_formation(scene)
        if not (form.leaders or form.links or form.quadrotors):
            return None
        return _Bound(scene, form, self.thrust_scale).decoration()


class _Bound:
    """The formation decorator bound to one run: the callables of its ``Decoration``."""

    def __init__(self, scene: Scene, form: Formation, thrust_scale: float) -> None:
        self.scene, self.form, self.thrust_scale = scene, form, thrust_scale
        self.thrusters = [v for v in scene.vehicles if v.path in form.thrust]
        self.leaders = {ld.path for ld in form.leaders}

    def decoration(self) -> Decoration:
        links = self.form.links
        data = doubles_descriptor_set(SAFETY, SAFETY_FIELDS)
        topics = [RowTopic(f"/formation/{k.name}", SAFETY, data, fixed_fields([3 * j, 3 * j + 1, 3 * j + 2]),
                           {"follower": k.follower.path, "leader": k.leader.path, "r_a": repr(k.r_a), "r_c": repr(k.r_c),
                            "unit": "m", "fields": "distance l; margin_avoidance l - r_a; margin_measurement r_c - l"},
                           f"formation link {k.name}")
                  for j, k in enumerate(links)]
        ents = [line_entity(f"link/{k.name}", WORLD, 0.04, [[c, c + 1, c + 2], [c + 3, c + 4, c + 5]],
                            [c + 6, c + 7, c + 8, c + 9])
                for k, c in zip(links, range(0, 10 * len(links), 10))]  # 10 numbers: leader p, follower p, rgba
        ents += [arrow_entity(f"thrust/{v.path}", v.path, 10 * len(links) + i, orientation=_ARROW_UP_XYZW,
                              shaft_diameter=0.05, head_length=0.15, head_diameter=0.12, color=_THRUST)
                 for i, v in enumerate(self.thrusters)]  # 1 number: the shaft length
        return Decoration(
            name=FormationScene.name, topics=topics, values=self.values if links else None, entities=ents,
            entity_values=self.entity_values if ents else None, model=self.model,
            panels=lambda panels: formation_panels(panels, self.scene, links),
            plots=self.plots)

    def values(self, rows: np.ndarray) -> np.ndarray:
        return safety_columns(rows, self.form.links)

    def entity_values(self, rows: np.ndarray) -> np.ndarray:
        """Per link: leader p, follower p, the link's rgba; per thruster: the arrow's length."""
        cols: list[Any] = []
        for k in self.form.links:
            pl, pf = rows[:, k.leader.p], rows[:, k.follower.p]
            dist = np.sqrt(np.einsum("ij,ij->i", pf - pl, pf - pl))
            ok = ~((dist <= k.r_a) | (dist >= k.r_c))
            cols += [*pl.T, *pf.T, *np.where(ok[None, :], np.array(_LINK_OK)[:, None], np.array(_LINK_BAD)[:, None])]
        for v in self.thrusters:
            u = rows[:, self.form.thrust[v.path]]
            cols.append(np.where(u > 0.0, u, 0.0) * self.thrust_scale)
        return np.column_stack(cols)

    def plots(self, result: Any, outdir: str) -> list[str]:
        from .plots import formation_plots  # matplotlib only when figures are asked for

        return formation_plots(result, entries(self.scene.meta), outdir)

    def model(self, body: Body, parts: dict[str, Any]) -> dict[str, Any] | None:
        if body.path in self.leaders:
            spheres = safety_spheres(body, self.form.links)
            return {**parts, "id": f"leader/{body.path}", "spheres": [*parts.get("spheres", []), *spheres]}
        if body.path in self.form.quadrotors and not body.is_reference:
            return quadrotor_parts(body, self.scene.options.size, parts)
        return None
