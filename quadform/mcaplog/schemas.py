"""The quadform protobuf messages of a log, and how one row of them is encoded at once.

All quadform messages consist of ``double`` fields only, so each one has a fixed layout and
is encoded without a protobuf runtime: constant tag bytes and little-endian float64 values
(protobuf's wire format for ``double``). Every field is written, zeros included, which is
valid protobuf. Messages (package ``quadform``)::

    Scalar          { double value = 1; }                      scalar port
    Vector3         { double x = 1; double y = 2; double z = 3; }   3-vector port
    Vector          { repeated double data = 1; }              other vector ports (packed)
    RawRow          { double t = 1; repeated double data = 2; }     all logged outputs of a block
    FormationSafety { double distance = 1; double margin_avoidance = 2;
                      double margin_measurement = 3; }         l, l - r_a, r_c - l

The schema of every channel is the serialized ``FileDescriptorSet`` of this one file, as
Foxglove expects for ``protobuf`` channels.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

PACKAGE = "quadform"
SCALAR, VECTOR3, VECTOR, RAW_ROW, SAFETY = (f"{PACKAGE}.{n}" for n in ("Scalar", "Vector3", "Vector", "RawRow", "FormationSafety"))

_FIELDS: dict[str, list[tuple[str, bool]]] = {  # message -> [(field, repeated)], numbered from 1
    "Scalar": [("value", False)],
    "Vector3": [("x", False), ("y", False), ("z", False)],
    "Vector": [("data", True)],
    "RawRow": [("t", False), ("data", True)],
    "FormationSafety": [("distance", False), ("margin_avoidance", False), ("margin_measurement", False)],
}


@lru_cache(maxsize=1)
def descriptor_set() -> bytes:
    """Serialized ``google.protobuf.FileDescriptorSet`` describing the messages above."""
    from google.protobuf import descriptor_pb2 as d

    fds = d.FileDescriptorSet()
    f = fds.file.add(name="quadform/log.proto", package=PACKAGE, syntax="proto3")
    for msg, fields in _FIELDS.items():
        m = f.message_type.add(name=msg)
        for i, (name, repeated) in enumerate(fields, 1):
            m.field.add(name=name, number=i, type=d.FieldDescriptorProto.TYPE_DOUBLE,
                        label=d.FieldDescriptorProto.LABEL_REPEATED if repeated else d.FieldDescriptorProto.LABEL_OPTIONAL,
                        json_name=name)
    return fds.SerializeToString(deterministic=True)


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _tag(field: int, wire: int) -> bytes:
    return _varint(field << 3 | wire)


Item = bytes | int  # constant bytes, or the column of a float64 value
Layout = list[Item]


def fixed_fields(cols: list[int]) -> Layout:
    """``double`` fields 1..n holding the given columns (Scalar, Vector3, FormationSafety)."""
    out: Layout = []
    for i, c in enumerate(cols, 1):
        out += [_tag(i, 1), c]
    return out


def packed(field: int, cols: list[int]) -> Layout:
    """A packed ``repeated double`` field holding the given columns."""
    return [_tag(field, 2) + _varint(8 * len(cols)), *cols]


def signal_layout(cols: list[int]) -> tuple[str, Layout]:
    """Schema name and layout of the plot message of a port with these columns."""
    if len(cols) == 1:
        return SCALAR, fixed_fields(cols)
    if len(cols) == 3:
        return VECTOR3, fixed_fields(cols)
    return VECTOR, packed(1, cols)


def raw_layout(t_col: int, cols: list[int]) -> Layout:
    return [_tag(1, 1), t_col, *packed(2, cols)]


def raw_header(n: int) -> bytes:
    """Bytes of a RawRow message of n values before t, and between t and the values."""
    return _tag(1, 1) + b"\0" * 8 + _tag(2, 2) + _varint(8 * n)


class RowEncoder:
    """Encodes a fixed list of messages for many rows of a value matrix in one numpy pass.

    ``encode(V)`` returns one bytes object: row r's messages are at
    ``r * row_size + bounds[j][0] : r * row_size + bounds[j][1]``.
    """

    def __init__(self, messages: list[Layout]) -> None:
        template = bytearray()
        pos: list[int] = []
        cols: list[int] = []
        self.bounds: list[tuple[int, int]] = []
        for items in messages:
            a = len(template)
            for it in items:
                if isinstance(it, bytes):
                    template += it
                else:
                    pos.extend(range(len(template), len(template) + 8))
                    cols.append(it)
                    template += bytes(8)
            self.bounds.append((a, len(template)))
        self.row_size = len(template)
        self._template = np.frombuffer(bytes(template), np.uint8)
        self._pos = np.array(pos, dtype=np.intp)
        self._cols = np.array(cols, dtype=np.intp)

    def encode(self, V: np.ndarray) -> bytes:
        n = V.shape[0]
        out = np.empty((n, self.row_size), np.uint8)
        out[:] = self._template
        if self._cols.size:
            vals = np.ascontiguousarray(V[:, self._cols], dtype="<f8")
            out[:, self._pos] = vals.view(np.uint8).reshape(n, -1)
        return out.tobytes()
