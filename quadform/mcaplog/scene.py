"""Which blocks are vehicles and leaders, and the Foxglove transforms and 3D scene drawn for them.

Everything here works on one *row*: ``row[0]`` is the simulation time, ``row[1 + offset]`` the
entries of the signal buffer (see ``SignalInfo.offset``).

* vehicle: a block of type ``quadrotor`` (``meta["blocks"]``) or any block with 3-vector
  outputs ``p`` [m] and ``q`` [rad] (an FMU plant, say), not typed as a leader;
* leader: a block whose type starts with ``leader`` or that a ``meta["formation"]`` entry
  names as leader, with a 3-vector output ``p`` (yaw from ``psi`` if it has one);
* formation link (optional, ``meta["formation"]``): ``name``, ``leader``, the follower's plant
  (``follower`` or ``plant``), ``r_a``, ``r_c`` and the thrust signal (``thrust``, or
  ``<saturation>.u`` when a ``saturation`` block is named).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np
from foxglove.messages import (
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms,
    LinePrimitive, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3,
)

from ..result import SignalInfo

WORLD = "world"
PALETTE = [(0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
           (0.58, 0.4, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5)]
_ARROW_UP = Quaternion(x=0.0, y=-math.sqrt(0.5), z=0.0, w=math.sqrt(0.5))  # +x -> +z
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def euler_zyx_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(psi) Ry(theta) Rx(phi), the rotation of the plant's R(q)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


@dataclass
class Vehicle:
    path: str
    p: list[int]  # row columns
    q: list[int]
    color: tuple[float, float, float]
    thrust: int | None = None


@dataclass
class Leader:
    path: str
    p: list[int]
    psi: int | None


@dataclass
class Link:
    name: str
    follower: Vehicle
    leader: Leader
    r_a: float
    r_c: float


@dataclass
class SceneOptions:
    """Sizes of the drawing: arm length [m], thrust arrow length per newton [m/N], trails."""

    arm: float = 0.5
    thrust_scale: float = 0.02
    trail_rate: float = 10.0  # trail points per second of simulation time
    max_trail_points: int = 2000  # beyond this, trails are thinned by two (deterministically)


@dataclass
class Cast:
    """Vehicles, leaders and links of a run, resolved to row columns."""

    vehicles: list[Vehicle] = field(default_factory=list)
    leaders: list[Leader] = field(default_factory=list)
    links: list[Link] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def empty(self) -> bool:
        return not (self.vehicles or self.leaders)


def _cols(index: dict[str, SignalInfo], path: str, size: int, units: tuple[str, ...] = ()) -> list[int] | None:
    s = index.get(path)
    if s is None or s.port.size != size or (units and s.port.unit not in units):
        return None
    return [1 + s.offset + i for i in range(size)]


def link_ends(f: dict[str, Any]) -> tuple[str | None, str | None, str | None]:
    """(follower plant, leader, thrust signal) of a formation entry, in either spelling."""
    follower = f.get("follower") or f.get("plant")
    thrust = f.get("thrust") or (f"{f['saturation']}.u" if f.get("saturation") else None)
    return (None if follower is None else str(follower), None if f.get("leader") is None else str(f["leader"]),
            None if thrust is None else str(thrust))


def find_cast(signals: Sequence[SignalInfo], meta: dict[str, Any]) -> Cast:
    """Vehicles, leaders and formation links (see module docstring); problems become notes."""
    index = {s.path: s for s in signals}
    types: dict[str, str] = dict(meta.get("blocks") or {})
    blocks = list(dict.fromkeys(s.block for s in signals))
    cast = Cast()
    formation = meta.get("formation") or []
    named_leaders = {f.get("leader") for f in formation if isinstance(f, dict)}
    for b in blocks:
        kind = str(types.get(b, ""))
        is_leader = kind.startswith("leader") or b in named_leaders
        p = _cols(index, f"{b}.p", 3)
        if p is None:
            continue
        if is_leader:
            psi = _cols(index, f"{b}.psi", 1)
            cast.leaders.append(Leader(b, p, psi[0] if psi else None))
            continue
        q = _cols(index, f"{b}.q", 3)
        if kind == "quadrotor" or (q is not None and index[f"{b}.p"].port.unit == "m" and index[f"{b}.q"].port.unit == "rad"):
            if q is None:
                cast.notes.append(f"vehicle {b!r} has no 3-vector output q; drawn without attitude")
            cast.vehicles.append(Vehicle(b, p, q or [], PALETTE[len(cast.vehicles) % len(PALETTE)]))
    vehicles = {v.path: v for v in cast.vehicles}
    leaders = {ld.path: ld for ld in cast.leaders}
    for i, f in enumerate(formation):
        if not isinstance(f, dict):
            cast.notes.append(f"formation entry {i + 1} is not a mapping; ignored")
            continue
        name = str(f.get("name") or f"F{i + 1}")
        fpath, lpath, thrust = link_ends(f)
        fol, lead = vehicles.get(fpath or ""), leaders.get(lpath or "")
        if fol is None or lead is None:
            cast.notes.append(f"formation entry {name!r}: follower {fpath!r} or leader {lpath!r} "
                              "is not a vehicle/leader with output p; ignored")
            continue
        if thrust:
            tc = _cols(index, thrust, 1)
            if tc is None:
                cast.notes.append(f"formation entry {name!r}: thrust signal {thrust!r} is not a scalar output; no thrust arrow")
            else:
                fol.thrust = tc[0]
        cast.links.append(Link(name, fol, lead, float(f.get("r_a", math.nan)), float(f.get("r_c", math.nan))))
    for n in cast.notes:
        warnings.warn(f"quadform.mcaplog: {n}", stacklevel=3)
    return cast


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


def _ts(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def _color(rgb: tuple[float, float, float], a: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def _pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, q: Quaternion = _IDENTITY) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=q)


def _v(row: np.ndarray, cols: list[int]) -> tuple[float, float, float]:
    return float(row[cols[0]]), float(row[cols[1]]), float(row[cols[2]])


class SceneBuilder:
    """Builds the ``/tf`` and ``/scene/*`` messages of one row."""

    def __init__(self, cast: Cast, options: SceneOptions | None = None) -> None:
        self.cast, self.opt = cast, options or SceneOptions()
        self._movers: list[Leader | Vehicle] = [*cast.leaders, *cast.vehicles]
        self.trails: dict[str, list[Point3]] = {x.path: [] for x in self._movers}
        self._trail_dt = 1.0 / self.opt.trail_rate
        self._next_trail = -math.inf

    def transforms(self, row: np.ndarray, ns: int) -> FrameTransforms:
        ts = _ts(ns)
        out = []
        for v in self.cast.vehicles:
            x, y, z = _v(row, v.p)
            qx, qy, qz, qw = euler_zyx_to_quaternion(*_v(row, v.q)) if v.q else (0.0, 0.0, 0.0, 1.0)
            out.append(FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=v.path,
                                      translation=Vector3(x=x, y=y, z=z), rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)))
        for ld in self.cast.leaders:
            x, y, z = _v(row, ld.p)
            psi = float(row[ld.psi]) if ld.psi is not None else 0.0
            out.append(FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=ld.path,
                                      translation=Vector3(x=x, y=y, z=z),
                                      rotation=Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * psi), w=math.cos(0.5 * psi))))
        return FrameTransforms(transforms=out)

    def models(self, ns: int) -> SceneUpdate:
        """Frame-locked models: quadrotors (a '+' of arms, rotors, body), leaders and the
        avoidance (r_a) and measurement (r_c) spheres around each leader."""
        ts, a = _ts(ns), self.opt.arm
        ents = []
        for v in self.cast.vehicles:
            c = v.color
            arms = [CubePrimitive(pose=_pose(), size=Vector3(x=2 * a, y=0.04 * a / 0.5, z=0.03), color=_color(c)),
                    CubePrimitive(pose=_pose(), size=Vector3(x=0.04 * a / 0.5, y=2 * a, z=0.03), color=_color(c)),
                    CubePrimitive(pose=_pose(), size=Vector3(x=0.3 * a, y=0.3 * a, z=0.12 * a), color=_color(c)),
                    CubePrimitive(pose=_pose(x=a), size=Vector3(x=0.12 * a, y=0.12 * a, z=0.06 * a), color=_color((1.0, 0.2, 0.2)))]
            rotors = [CylinderPrimitive(pose=_pose(x=x, y=y, z=0.03), size=Vector3(x=0.7 * a, y=0.7 * a, z=0.02),
                                        bottom_scale=1.0, top_scale=1.0, color=_color(c, 0.45))
                      for x, y in ((a, 0.0), (-a, 0.0), (0.0, a), (0.0, -a))]
            label = TextPrimitive(pose=_pose(z=0.6 * a), billboard=True, font_size=14.0, scale_invariant=True,
                                  color=_color((1.0, 1.0, 1.0)), text=v.path)
            ents.append(SceneEntity(timestamp=ts, frame_id=v.path, id=f"vehicle/{v.path}", frame_locked=True,
                                    cubes=arms, cylinders=rotors, texts=[label]))
        seen: set[tuple[str, float, float]] = set()
        for ld in self.cast.leaders:
            spheres = [SpherePrimitive(pose=_pose(), size=Vector3(x=0.3 * a, y=0.3 * a, z=0.3 * a), color=_color((1.0, 0.84, 0.0)))]
            for k in self.cast.links:
                key = (ld.path, k.r_a, k.r_c)
                if k.leader is not ld or key in seen:
                    continue
                seen.add(key)
                for r, rgb, alpha in ((k.r_a, (0.9, 0.1, 0.1), 0.18), (k.r_c, (0.2, 0.5, 1.0), 0.06)):
                    if math.isfinite(r) and r > 0:
                        spheres.append(SpherePrimitive(pose=_pose(), size=Vector3(x=2 * r, y=2 * r, z=2 * r), color=_color(rgb, alpha)))
            label = TextPrimitive(pose=_pose(z=0.6 * a), billboard=True, font_size=14.0, scale_invariant=True,
                                  color=_color((1.0, 0.84, 0.0)), text=ld.path)
            ents.append(SceneEntity(timestamp=ts, frame_id=ld.path, id=f"leader/{ld.path}", frame_locked=True,
                                    spheres=spheres, texts=[label]))
        return SceneUpdate(entities=ents)

    def dynamic(self, row: np.ndarray, ns: int) -> SceneUpdate:
        """Leader -> follower links (green inside r_a < l < r_c, red outside) and thrust arrows."""
        ts = _ts(ns)
        ents = []
        for k in self.cast.links:
            pf, pl = _v(row, k.follower.p), _v(row, k.leader.p)
            dist = math.dist(pf, pl)
            ok = not (dist <= k.r_a or dist >= k.r_c)
            line = LinePrimitive(thickness=0.04, points=[Point3(x=pl[0], y=pl[1], z=pl[2]), Point3(x=pf[0], y=pf[1], z=pf[2])],
                                 color=_color((0.2, 0.85, 0.3) if ok else (1.0, 0.1, 0.1)))
            ents.append(SceneEntity(timestamp=ts, frame_id=WORLD, id=f"link/{k.name}", lines=[line]))
        for v in self.cast.vehicles:
            if v.thrust is None:
                continue
            length = max(0.0, float(row[v.thrust])) * self.opt.thrust_scale
            arrow = ArrowPrimitive(pose=_pose(q=_ARROW_UP), shaft_length=length, shaft_diameter=0.05,
                                   head_length=0.15, head_diameter=0.12, color=_color((1.0, 0.6, 0.0)))
            ents.append(SceneEntity(timestamp=ts, frame_id=v.path, id=f"thrust/{v.path}", frame_locked=True, arrows=[arrow]))
        return SceneUpdate(entities=ents)

    def sample_trails(self, row: np.ndarray) -> None:
        """Append the current positions to the trails at ``trail_rate`` (simulation time)."""
        t = float(row[0])
        if t < self._next_trail:
            return
        self._next_trail = (self._next_trail if math.isfinite(self._next_trail) else t) + self._trail_dt
        for x in self._movers:
            px, py, pz = _v(row, x.p)
            self.trails[x.path].append(Point3(x=px, y=py, z=pz))
        if len(next(iter(self.trails.values()), [])) > self.opt.max_trail_points:
            for k in self.trails:
                self.trails[k] = self.trails[k][::2]
            self._trail_dt *= 2.0

    def paths(self, row: np.ndarray, ns: int) -> SceneUpdate:
        """The leader's path and the vehicles' trails so far (world frame)."""
        ts = _ts(ns)
        ents = []
        colors = {ld.path: (1.0, 0.84, 0.0) for ld in self.cast.leaders} | {v.path: v.color for v in self.cast.vehicles}
        for x in self._movers:
            name, pts = x.path, self.trails[x.path]
            px, py, pz = _v(row, x.p)
            line = LinePrimitive(thickness=0.03 if name in {ld.path for ld in self.cast.leaders} else 0.015,
                                 points=[*pts, Point3(x=px, y=py, z=pz)], color=_color(colors[name], 0.8))
            ents.append(SceneEntity(timestamp=ts, frame_id=WORLD, id=f"path/{name}", lines=[line]))
        return SceneUpdate(entities=ents)
