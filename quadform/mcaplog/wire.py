"""Foxglove scene messages in fixed layouts, encoded for many rows in one numpy pass.

A *layout* (``schemas.Layout``) is a list of constant bytes and column numbers of float64
values; the pieces here build the layouts of ``foxglove.SceneEntity`` fields (strings,
submessages, doubles, lines, arrows), and ``Entities`` encodes a message of repeated entities,
each stamped with its time, for every row of a number matrix at once. Scene decorators build
their ``/scene/dynamic`` entities with ``line_entity`` and ``arrow_entity``.
"""
from __future__ import annotations

import struct
from functools import lru_cache
from typing import Sequence

import numpy as np

from .schemas import Layout, RowEncoder, _tag, _varint, fixed_fields

WORLD = "world"
Rgba = tuple[float, float, float, float]


def size(items: Layout) -> int:
    """Encoded size of a layout: 8 bytes per column, the constants' own lengths."""
    return sum(8 if isinstance(it, int) else len(it) for it in items)


def submessage(field: int, items: Layout) -> Layout:
    """A submessage field with fixed-layout content."""
    return [_tag(field, 2) + _varint(size(items)), *items]


def string(field: int, text: str) -> bytes:
    """A constant ``string`` field."""
    data = text.encode()
    return _tag(field, 2) + _varint(len(data)) + data


def doubles(field0: int, values: Sequence[float]) -> bytes:
    """Constant ``double`` fields field0, field0 + 1, ..."""
    return b"".join(_tag(field0 + i, 1) + struct.pack("<d", v) for i, v in enumerate(values))


def line_entity(entity_id: str, frame_id: str, thickness: float, points: Sequence[Sequence[int]],
                color: Sequence[int]) -> Layout:
    """A ``SceneEntity`` (without its timestamp) holding one line through ``points`` (each the
    columns of x, y, z), of a constant thickness [m] and the colour in columns r, g, b, a."""
    line = [doubles(3, [thickness])]
    for pt in points:
        line += submessage(5, fixed_fields(list(pt)))
    line += submessage(6, fixed_fields(list(color)))
    return [string(2, frame_id), string(3, entity_id), *submessage(11, line)]


def arrow_entity(entity_id: str, frame_id: str, shaft_length: int, *, orientation: Sequence[float],
                 shaft_diameter: float, head_length: float, head_diameter: float, color: Rgba,
                 frame_locked: bool = True) -> Layout:
    """A ``SceneEntity`` (without its timestamp) holding one arrow at the frame's origin, turned
    by the quaternion ``orientation`` (x, y, z, w) from +x, its shaft length in a column."""
    pose = submessage(1, [*submessage(1, []), *submessage(2, [doubles(1, orientation)])])
    arrow = [*pose, _tag(2, 1), shaft_length, doubles(3, [shaft_diameter, head_length, head_diameter]),
             *submessage(6, [doubles(1, color)])]
    locked = [_tag(5, 0) + b"\x01"] if frame_locked else []
    return [string(2, frame_id), string(3, entity_id), *locked, *submessage(7, arrow)]


@lru_cache(maxsize=256)  # /tf and /scene/dynamic of a row share it
def timestamp_field(ns: int) -> bytes:
    """Field 1, a ``google.protobuf.Timestamp`` (seconds, nanos varints), of ns >= 0."""
    sec, nanos = divmod(ns, 1_000_000_000)
    body = (b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nanos) if nanos else b"")
    return b"\x0a" + _varint(len(body)) + body


class Entities:
    """A message of repeated entities (``FrameTransforms.transforms`` = 1, ``SceneUpdate.entities``
    = 2), each its timestamp (field 1) and then a fixed layout over the columns of a number
    matrix with one row per message. The timestamp is a few varint bytes, so the messages are
    encoded in groups of one timestamp length: one numpy pass fills the layouts and the
    timestamps of a group, and each message is then one slice of its group's bytes."""

    def __init__(self, field: int, entities: list[Layout]) -> None:
        self._field, self.entities = field, entities
        self._by_length: dict[int, tuple[RowEncoder, np.ndarray]] = {}

    def _layout(self, k: int) -> tuple[RowEncoder, np.ndarray]:
        """Encoder of the messages with a k-byte timestamp field, and where those bytes go."""
        got = self._by_length.get(k)
        if got is None:
            heads = [_tag(self._field, 2) + _varint(k + size(items)) for items in self.entities]
            enc = RowEncoder([[h, bytes(k), *items] for h, items in zip(heads, self.entities)])
            where = np.array([a + len(h) + j for (a, _), h in zip(enc.bounds, heads) for j in range(k)], np.intp)
            got = self._by_length[k] = (enc, where)
        return got

    def encode(self, numbers: np.ndarray, ns: Sequence[int]) -> list[bytes]:
        stamps = [timestamp_field(t) for t in ns]
        groups: dict[int, list[int]] = {}
        for r, ts in enumerate(stamps):
            groups.setdefault(len(ts), []).append(r)
        out = [b""] * len(stamps)
        for k, rows in groups.items():
            enc, where = self._layout(k)
            a = enc.encode_array(numbers[rows])
            ts = np.frombuffer(b"".join([stamps[r] for r in rows]), np.uint8).reshape(len(rows), k)
            a[:, where] = np.tile(ts, len(self.entities))
            blob, row_size = a.tobytes(), enc.row_size
            for j, r in enumerate(rows):
                out[r] = blob[j * row_size:(j + 1) * row_size]
        return out
