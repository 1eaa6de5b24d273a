"""The Foxglove transforms and 3D scene of a run's bodies (``cast.Scene``), with its decorations.

Everything here works on *rows* (``row[0]`` the time, ``row[1 + offset]`` the signal buffer).

* ``/tf``: world -> every body: its position, and its attitude from ZYX Euler angles ``q``, or
  a rotation about z by ``yaw`` (references), or none;
* ``/scene/models`` (1 Hz): a frame-locked model per body (a box with a nose along +x for a
  vehicle, a gold sphere for a reference, each labelled), as the decorations reshape it;
* ``/scene/dynamic`` (30 Hz): the decorations' entities (none without decorations);
* ``/scene/paths`` (1 Hz): each body's path so far (references first, thicker).

``/tf`` and ``/scene/dynamic`` are encoded for a whole batch of rows at once, like the block
messages: numpy computes their numbers and fills a fixed-layout template, and only the
timestamp and the length prefixes around it are joined per message (``wire.Entities``); the
1 Hz ``/scene/models`` and ``/scene/paths`` are built from foxglove-sdk message objects.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    LinePrimitive,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from .cast import GOLD, Body, Scene, SceneOptions
from .schemas import Layout, fixed_fields
from .wire import WORLD, Entities, string, submessage

__all__ = ["SceneBuilder", "SceneOptions", "color", "default_parts", "euler_zyx_to_quaternion", "label", "pose"]

_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def euler_zyx_to_quaternion(phi: Any, theta: Any, psi: Any) -> tuple[Any, Any, Any, Any]:
    """(x, y, z, w) of R = Rz(psi) Ry(theta) Rx(phi); for numbers or, element by element, for arrays."""
    cr, sr = np.cos(0.5 * phi), np.sin(0.5 * phi)
    cp, sp = np.cos(0.5 * theta), np.sin(0.5 * theta)
    cy, sy = np.cos(0.5 * psi), np.sin(0.5 * psi)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def _ts(ns: int) -> Timestamp:
    return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)


def color(rgb: tuple[float, float, float], a: float = 1.0) -> Color:
    return Color(r=rgb[0], g=rgb[1], b=rgb[2], a=a)


def pose(x: float = 0.0, y: float = 0.0, z: float = 0.0, q: Quaternion = _IDENTITY) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=q)


def label(body: Body, opt: SceneOptions, rgb: tuple[float, float, float]) -> TextPrimitive:
    """The body's name above it, facing the camera."""
    return TextPrimitive(pose=pose(z=0.6 * opt.size), billboard=True, font_size=14.0, scale_invariant=True,
                         color=color(rgb), text=body.path)


def default_parts(body: Body, opt: SceneOptions) -> dict[str, Any]:
    """``SceneEntity`` keyword arguments of a body's model, before the decorations."""
    a, c = opt.size, body.color or GOLD
    if body.is_reference:
        return {"frame_id": body.path, "id": f"reference/{body.path}", "frame_locked": True,
                "spheres": [SpherePrimitive(pose=pose(), size=Vector3(x=0.3 * a, y=0.3 * a, z=0.3 * a), color=color(GOLD))],
                "texts": [label(body, opt, GOLD)]}
    cubes = [CubePrimitive(pose=pose(), size=Vector3(x=0.6 * a, y=0.3 * a, z=0.12 * a), color=color(c)),
             CubePrimitive(pose=pose(x=0.35 * a), size=Vector3(x=0.12 * a, y=0.12 * a, z=0.06 * a), color=color((1.0, 0.2, 0.2)))]
    return {"frame_id": body.path, "id": f"vehicle/{body.path}", "frame_locked": True, "cubes": cubes,
            "texts": [label(body, opt, (1.0, 1.0, 1.0))]}


def _v(row: np.ndarray, cols: list[int]) -> tuple[float, float, float]:
    return float(row[cols[0]]), float(row[cols[1]]), float(row[cols[2]])


def _shift(layout: Layout, by: int) -> Layout:
    return [it + by if isinstance(it, int) else it for it in layout]


class SceneBuilder:
    """Builds the encoded ``/tf`` and ``/scene/*`` messages of a bound scene: ``transforms`` and
    ``dynamic`` for many rows at once (see ``wire.Entities``), ``models`` and ``paths`` for one."""

    def __init__(self, scene: Scene) -> None:
        self.scene, self.opt = scene, scene.options
        self._frames = scene.frames
        self._movers = [*scene.references, *scene.vehicles]
        self.trails: dict[str, list[Point3]] = {b.path: [] for b in self._movers}
        self._trail_dt = 1.0 / self.opt.trail_rate
        self._next_trail = -math.inf
        # FrameTransform {timestamp 1, parent 2, child 3, translation 4, rotation 5}: 7 numbers each
        self._tf = Entities(1, [[string(2, WORLD), string(3, b.path), *submessage(4, fixed_fields([7 * i, 7 * i + 1, 7 * i + 2])),
                                 *submessage(5, fixed_fields([7 * i + 3, 7 * i + 4, 7 * i + 5, 7 * i + 6]))]
                                for i, b in enumerate(self._frames)])
        ents: list[Layout] = []
        self._dyn_values = []
        for d in scene.decorations:
            if d.entities:
                if d.entity_values is None:
                    raise ValueError(f"scene decoration {d.name!r} has entities but no entity_values")
                width = sum(w for _, w in self._dyn_values)
                ents += [_shift(e, width) for e in d.entities]
                used = 1 + max((it for e in d.entities for it in e if isinstance(it, int)), default=-1)
                self._dyn_values.append((d, used))
        self._dyn = Entities(2, ents)
        self.dynamic(np.zeros((0, 1 + sum(s.port.size for s in scene.signals))), [])  # a wrong shape fails now
        self._models: Entities | None = None

    @property
    def has_dynamic(self) -> bool:
        """Whether the decorations draw anything in ``/scene/dynamic``."""
        return bool(self._dyn.entities)

    def transforms(self, rows: np.ndarray, ns: Sequence[int]) -> list[bytes]:
        """``foxglove.FrameTransforms`` of each row: world -> every body (see module docstring)."""
        zero, one = np.zeros(rows.shape[0]), np.ones(rows.shape[0])
        cols: list[Any] = []
        for b in self._frames:
            cols += [rows[:, c] for c in b.p]
            if b.q:
                cols += euler_zyx_to_quaternion(*(rows[:, c] for c in b.q))
            elif b.yaw is not None:
                half = 0.5 * rows[:, b.yaw]
                cols += [zero, zero, np.sin(half), np.cos(half)]
            else:
                cols += [zero, zero, zero, one]
        return self._tf.encode(np.column_stack(cols) if cols else np.zeros((rows.shape[0], 0)), ns)

    def dynamic(self, rows: np.ndarray, ns: Sequence[int]) -> list[bytes]:
        """``foxglove.SceneUpdate`` of each row: the decorations' entities."""
        parts = []
        for d, used in self._dyn_values:
            got = np.asarray(d.entity_values(rows))  # type: ignore[misc]
            if got.shape != (rows.shape[0], used):
                raise ValueError(f"scene decoration {d.name!r}: entity_values gave shape {got.shape}, "
                                 f"its entities need ({rows.shape[0]}, {used})")
            parts.append(got)
        numbers = parts[0] if len(parts) == 1 else (np.hstack(parts) if parts else np.zeros((rows.shape[0], 0)))
        return self._dyn.encode(numbers, ns)

    def models(self, ns: int) -> bytes:
        """``foxglove.SceneUpdate``: frame-locked models (the same every time but for the time)."""
        if self._models is None:  # each entity without its timestamp, as foxglove encodes it
            ents = []
            for e in self.model_entities():
                data = SceneUpdate(entities=[e]).encode()  # field 2: tag, varint length, entity
                i = 1 + next(j for j, b in enumerate(data[1:]) if b < 0x80) + 1
                ents.append([data[i:]])
            self._models = Entities(2, ents)
        return self._models.encode(np.zeros((1, 0)), [ns])[0]

    def model_entities(self) -> list[SceneEntity]:
        """The model of each body (``default_parts``, then each decoration's ``model``)."""
        ents = []
        for b in self._frames:
            parts = default_parts(b, self.opt)
            for d in self.scene.decorations:
                if d.model is not None:
                    parts = d.model(b, parts) or parts
            ents.append(SceneEntity(**parts))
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
        for b in self._movers:
            px, py, pz = _v(row, b.p)
            self.trails[b.path].append(Point3(x=px, y=py, z=pz))
        if len(next(iter(self.trails.values()), [])) > self.opt.max_trail_points:
            for k in self.trails:
                self.trails[k] = self.trails[k][::2]
            self._trail_dt *= 2.0

    def paths(self, row: np.ndarray, ns: int) -> bytes:
        """``foxglove.SceneUpdate``: every body's path so far (world frame), references first."""
        ts = _ts(ns)
        ents = []
        for b in self._movers:
            px, py, pz = _v(row, b.p)
            line = LinePrimitive(thickness=0.03 if b.is_reference else 0.015,
                                 points=[*self.trails[b.path], Point3(x=px, y=py, z=pz)], color=color(b.color or GOLD, 0.8))
            ents.append(SceneEntity(timestamp=ts, frame_id=WORLD, id=f"path/{b.path}", lines=[line]))
        return SceneUpdate(entities=ents).encode()
