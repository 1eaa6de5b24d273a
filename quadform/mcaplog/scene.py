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

``/tf`` and ``/scene/dynamic`` (30 Hz) are encoded for a whole batch of rows at once, like the
block messages: numpy computes their numbers and fills a fixed-layout template, and only the
timestamp and the length prefixes around it are joined per message (``_Entities``); the 1 Hz
``/scene/models`` and ``/scene/paths`` are built from foxglove-sdk message objects.
"""
from __future__ import annotations

import math
import struct
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Sequence

import numpy as np
from foxglove.messages import (
    Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Point3, Pose, Quaternion, SceneEntity,
    SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3,
)

from ..result import SignalInfo
from .schemas import Layout, RowEncoder, _tag, _varint, fixed_fields

WORLD = "world"
PALETTE = [(0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
           (0.58, 0.4, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5)]
_ARROW_UP_XYZW = (0.0, -math.sqrt(0.5), 0.0, math.sqrt(0.5))  # +x -> +z
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
_LINK_OK, _LINK_BAD, _THRUST = (0.2, 0.85, 0.3, 1.0), (1.0, 0.1, 0.1, 1.0), (1.0, 0.6, 0.0, 1.0)  # rgba


def euler_zyx_to_quaternion(phi: Any, theta: Any, psi: Any) -> tuple[Any, Any, Any, Any]:
    """(x, y, z, w) of R = Rz(psi) Ry(theta) Rx(phi), the rotation of the plant's R(q);
    for numbers or, element by element, for arrays."""
    cr, sr = np.cos(0.5 * phi), np.sin(0.5 * phi)
    cp, sp = np.cos(0.5 * theta), np.sin(0.5 * theta)
    cy, sy = np.cos(0.5 * psi), np.sin(0.5 * psi)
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


def _size(items: Layout) -> int:
    return sum(8 if isinstance(it, int) else len(it) for it in items)


def _sub(field: int, items: Layout) -> Layout:
    """A submessage field with fixed-layout content."""
    return [_tag(field, 2) + _varint(_size(items)), *items]


def _string(field: int, text: str) -> bytes:
    data = text.encode()
    return _tag(field, 2) + _varint(len(data)) + data


def _doubles(field0: int, values: Sequence[float]) -> bytes:
    """Constant ``double`` fields field0, field0 + 1, ..."""
    return b"".join(_tag(field0 + i, 1) + struct.pack("<d", v) for i, v in enumerate(values))


@lru_cache(maxsize=256)  # /tf and /scene/dynamic of a row share it
def _timestamp_field(ns: int) -> bytes:
    """Field 1, a ``google.protobuf.Timestamp`` (seconds, nanos varints), of ns >= 0."""
    sec, nanos = divmod(ns, 1_000_000_000)
    body = (b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nanos) if nanos else b"")
    return b"\x0a" + _varint(len(body)) + body


class _Entities:
    """A message of repeated entities (``FrameTransforms.transforms`` = 1, ``SceneUpdate.entities``
    = 2), each its timestamp (field 1) and then a fixed layout over the columns of a number
    matrix with one row per message. The timestamp is a few varint bytes, so the messages are
    encoded in groups of one timestamp length: one numpy pass fills the layouts and the
    timestamps of a group, and each message is then one slice of its group's bytes."""

    def __init__(self, field: int, entities: list[Layout]) -> None:
        self._field, self._entities = field, entities
        self._by_length: dict[int, tuple[RowEncoder, np.ndarray]] = {}

    def _layout(self, k: int) -> tuple[RowEncoder, np.ndarray]:
        """Encoder of the messages with a k-byte timestamp field, and where those bytes go."""
        got = self._by_length.get(k)
        if got is None:
            heads = [_tag(self._field, 2) + _varint(k + _size(items)) for items in self._entities]
            enc = RowEncoder([[h, bytes(k), *items] for h, items in zip(heads, self._entities)])
            where = np.array([a + len(h) + j for (a, _), h in zip(enc.bounds, heads) for j in range(k)], np.intp)
            got = self._by_length[k] = (enc, where)
        return got

    def encode(self, numbers: np.ndarray, ns: Sequence[int]) -> list[bytes]:
        stamps = [_timestamp_field(t) for t in ns]
        groups: dict[int, list[int]] = {}
        for r, ts in enumerate(stamps):
            groups.setdefault(len(ts), []).append(r)
        out = [b""] * len(stamps)
        for k, rows in groups.items():
            enc, where = self._layout(k)
            a = enc.encode_array(numbers[rows])
            ts = np.frombuffer(b"".join([stamps[r] for r in rows]), np.uint8).reshape(len(rows), k)
            a[:, where] = np.tile(ts, len(self._entities))
            blob, size = a.tobytes(), enc.row_size
            for j, r in enumerate(rows):
                out[r] = blob[j * size:(j + 1) * size]
        return out


class SceneBuilder:
    """Builds the encoded ``/tf`` and ``/scene/*`` messages: ``transforms`` and ``dynamic`` for
    many rows at once (see ``_Entities``), ``models`` and ``paths`` for one."""

    def __init__(self, cast: Cast, options: SceneOptions | None = None) -> None:
        self.cast, self.opt = cast, options or SceneOptions()
        self._movers: list[Leader | Vehicle] = [*cast.leaders, *cast.vehicles]
        self.trails: dict[str, list[Point3]] = {x.path: [] for x in self._movers}
        self._trail_dt = 1.0 / self.opt.trail_rate
        self._next_trail = -math.inf
        # FrameTransform {timestamp 1, parent 2, child 3, translation 4, rotation 5}: 7 numbers each
        frames = [*cast.vehicles, *cast.leaders]
        self._tf = _Entities(1, [[_string(2, WORLD), _string(3, x.path), *_sub(4, fixed_fields([7 * i, 7 * i + 1, 7 * i + 2])),
                                  *_sub(5, fixed_fields([7 * i + 3, 7 * i + 4, 7 * i + 5, 7 * i + 6]))]
                                 for i, x in enumerate(frames)])
        # SceneEntity {timestamp 1, frame_id 2, id 3, frame_locked 5, arrows 7, lines 11}
        ents: list[Layout] = []
        for j, k in enumerate(cast.links):  # 10 numbers: leader p, follower p, rgba
            c = 10 * j
            line = [_doubles(3, [0.04]), *_sub(5, fixed_fields([c, c + 1, c + 2])), *_sub(5, fixed_fields([c + 3, c + 4, c + 5])),
                    *_sub(6, fixed_fields([c + 6, c + 7, c + 8, c + 9]))]  # thickness, points, color
            ents.append([_string(2, WORLD), _string(3, f"link/{k.name}"), *_sub(11, line)])
        self._thrusters = [v for v in cast.vehicles if v.thrust is not None]
        for i, v in enumerate(self._thrusters):  # 1 number: the shaft length
            pose = _sub(1, [*_sub(1, []), *_sub(2, [_doubles(1, _ARROW_UP_XYZW)])])
            arrow = [*pose, _tag(2, 1), 10 * len(cast.links) + i, _doubles(3, [0.05, 0.15, 0.12]), *_sub(6, [_doubles(1, _THRUST)])]
            ents.append([_string(2, v.path), _string(3, f"thrust/{v.path}"), _tag(5, 0) + b"\x01", *_sub(7, arrow)])
        self._dyn = _Entities(2, ents)
        self._models: _Entities | None = None

    def transforms(self, rows: np.ndarray, ns: Sequence[int]) -> list[bytes]:
        """``foxglove.FrameTransforms`` of each row: world -> every vehicle (position, ZYX
        attitude) and leader (position, yaw)."""
        zero, one = np.zeros(rows.shape[0]), np.ones(rows.shape[0])
        cols: list[Any] = []
        for v in self.cast.vehicles:
            cols += [rows[:, c] for c in v.p]
            cols += euler_zyx_to_quaternion(*(rows[:, c] for c in v.q)) if v.q else (zero, zero, zero, one)
        for ld in self.cast.leaders:
            half = 0.5 * rows[:, ld.psi] if ld.psi is not None else zero
            cols += [*(rows[:, c] for c in ld.p), zero, zero, np.sin(half), np.cos(half)]
        return self._tf.encode(np.column_stack(cols) if cols else np.zeros((rows.shape[0], 0)), ns)

    def dynamic(self, rows: np.ndarray, ns: Sequence[int]) -> list[bytes]:
        """``foxglove.SceneUpdate`` of each row: leader -> follower links (green inside
        r_a < l < r_c, red outside) and thrust arrows."""
        cols: list[Any] = []
        for k in self.cast.links:
            pl, pf = rows[:, k.leader.p], rows[:, k.follower.p]
            dist = np.sqrt(np.einsum("ij,ij->i", pf - pl, pf - pl))
            ok = ~((dist <= k.r_a) | (dist >= k.r_c))
            cols += [*pl.T, *pf.T, *np.where(ok[None, :], np.array(_LINK_OK)[:, None], np.array(_LINK_BAD)[:, None])]
        for v in self._thrusters:
            u = rows[:, v.thrust]
            cols.append(np.where(u > 0.0, u, 0.0) * self.opt.thrust_scale)
        return self._dyn.encode(np.column_stack(cols) if cols else np.zeros((rows.shape[0], 0)), ns)

    def models(self, ns: int) -> bytes:
        """``foxglove.SceneUpdate``: frame-locked models (the same every time but for the time)."""
        if self._models is None:  # each entity without its timestamp, as foxglove encodes it
            ents = []
            for e in self._model_entities():
                data = SceneUpdate(entities=[e]).encode()  # field 2: tag, varint length, entity
                i = 1 + next(j for j, b in enumerate(data[1:]) if b < 0x80) + 1
                ents.append([data[i:]])
            self._models = _Entities(2, ents)
        return self._models.encode(np.zeros((1, 0)), [ns])[0]

    def _model_entities(self) -> list[SceneEntity]:
        """Quadrotors (a '+' of arms, rotors, body), leaders and the avoidance (r_a) and
        measurement (r_c) spheres around each leader."""
        a = self.opt.arm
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
            ents.append(SceneEntity(frame_id=v.path, id=f"vehicle/{v.path}", frame_locked=True,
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
            ents.append(SceneEntity(frame_id=ld.path, id=f"leader/{ld.path}", frame_locked=True,
                                    spheres=spheres, texts=[label]))
        return ents

    @property
    def next_trail(self) -> float:
        """The simulation time of the next trail point (``sample_trails`` does nothing before)."""
        return self._next_trail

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

    def paths(self, row: np.ndarray, ns: int) -> bytes:
        """``foxglove.SceneUpdate``: the leader's path and the vehicles' trails so far (world frame)."""
        ts = _ts(ns)
        ents = []
        colors = {ld.path: (1.0, 0.84, 0.0) for ld in self.cast.leaders} | {v.path: v.color for v in self.cast.vehicles}
        for x in self._movers:
            name, pts = x.path, self.trails[x.path]
            px, py, pz = _v(row, x.p)
            line = LinePrimitive(thickness=0.03 if name in {ld.path for ld in self.cast.leaders} else 0.015,
                                 points=[*pts, Point3(x=px, y=py, z=pz)], color=_color(colors[name], 0.8))
            ents.append(SceneEntity(timestamp=ts, frame_id=WORLD, id=f"path/{name}", lines=[line]))
        return SceneUpdate(entities=ents).encode()
