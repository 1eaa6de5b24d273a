"""The quadform protobuf messages of a log, and how rows of them are encoded and decoded at once.

Every quadform message has a fixed layout, so it is encoded without a protobuf runtime: constant
tag and length bytes and little-endian float64 values (protobuf's wire format for ``double``).
Every field is written, zeros included, which is valid protobuf. Messages (package ``quadform``)::

    Vector3         { double x = 1; double y = 2; double z = 3; }         (types.proto)
    <Block>         { double t = 1; <port 1> = 2; <port 2> = 3; ... }     one per block layout

A block message has the exact simulation time ``t`` and one field per logged port, named after
it: ``double`` (scalar), ``quadform.Vector3`` (3-vector, a 27-byte submessage) or packed
``repeated double`` (any other size). The schema of a channel is a serialized
``FileDescriptorSet`` (types.proto, plus the block's own file), as Foxglove expects.
``RawRow`` is the time-and-values row of the first log format; only the reader still uses it.
A scene decorator describes the flat messages of its own topics with ``doubles_descriptor_set``
and lays them out with ``fixed_fields``.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import Sequence

import numpy as np

PACKAGE = "quadform"
VECTOR3, RAW_ROW = f"{PACKAGE}.Vector3", f"{PACKAGE}.RawRow"
TYPES_PROTO = "quadform/types.proto"
_TYPES = {"Vector3": ("x", "y", "z")}

Shape = tuple[int, ...]


def _d():  # the descriptor protos, imported late (protobuf is only needed to build schemas)
    from google.protobuf import descriptor_pb2

    return descriptor_pb2


def _double(m, name: str, number: int, repeated: bool = False) -> None:
    d = _d().FieldDescriptorProto
    m.field.add(name=name, number=number, type=d.TYPE_DOUBLE, json_name=name,
                label=d.LABEL_REPEATED if repeated else d.LABEL_OPTIONAL)


def _types_file():
    f = _d().FileDescriptorProto(name=TYPES_PROTO, package=PACKAGE, syntax="proto3")
    for msg, fields in _TYPES.items():
        m = f.message_type.add(name=msg)
        for i, name in enumerate(fields, 1):
            _double(m, name, i)
    return f


@lru_cache(maxsize=1)
def types_descriptor_set() -> bytes:
    """Serialized ``FileDescriptorSet`` of types.proto (``quadform.Vector3``)."""
    fds = _d().FileDescriptorSet()
    fds.file.append(_types_file())
    return fds.SerializeToString(deterministic=True)


@lru_cache(maxsize=64)
def doubles_descriptor_set(full_name: str, fields: tuple[str, ...]) -> bytes:
    """Serialized ``FileDescriptorSet`` of one message ``package.Name`` whose fields are the
    ``double``s ``fields`` (numbers 1, 2, ...), in the file ``package/Name.proto``; the schema
    of a flat topic laid out by ``fixed_fields``."""
    package, _, name = full_name.rpartition(".")
    if not package or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise ValueError(f"message name must be 'package.Name', got {full_name!r}")
    fds = _d().FileDescriptorSet()
    f = fds.file.add(name=f"{package.replace('.', '/')}/{name}.proto", package=package, syntax="proto3")
    m = f.message_type.add(name=name)
    for i, fld in enumerate(fields, 1):
        _double(m, fld, i)
    return fds.SerializeToString(deterministic=True)


def block_descriptor_set(name: str, ports: Sequence[tuple[str, Shape]]) -> bytes:
    """Serialized ``FileDescriptorSet`` of the block message ``quadform.<name>`` with these ports."""
    d = _d()
    fds = d.FileDescriptorSet()
    fds.file.append(_types_file())
    f = fds.file.add(name=f"quadform/{name}.proto", package=PACKAGE, syntax="proto3", dependency=[TYPES_PROTO])
    m = f.message_type.add(name=name)
    _double(m, "t", 1)
    for number, (port, shape) in enumerate(ports, 2):
        if shape == (3,):
            m.field.add(name=port, number=number, type=d.FieldDescriptorProto.TYPE_MESSAGE, type_name=f".{VECTOR3}",
                        label=d.FieldDescriptorProto.LABEL_OPTIONAL, json_name=port)
        else:
            _double(m, port, number, repeated=shape != ())
    return fds.SerializeToString(deterministic=True)


def message_name(kind: str) -> str:
    """A protobuf message name from a block type: ``thrust_saturation`` -> ``ThrustSaturation``."""
    name = "".join(w[:1].upper() + w[1:] for w in re.split(r"[^A-Za-z0-9]+", kind))
    return name if re.match(r"[A-Za-z]", name) else "Block" + name


_SMALL = [bytes((i,)) for i in range(128)]


def _varint(n: int) -> bytes:
    if n < 128:
        return _SMALL[n]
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
    """``double`` fields 1..n holding the given columns (a Vector3, a flat message)."""
    out: Layout = []
    for i, c in enumerate(cols, 1):
        out += [_tag(i, 1), c]
    return out


def packed(field: int, cols: list[int]) -> Layout:
    """A packed ``repeated double`` field holding the given columns."""
    return [_tag(field, 2) + _varint(8 * len(cols)), *cols]


def block_layout(t_col: int, ports: Sequence[tuple[Shape, list[int]]]) -> Layout:
    """Layout of a block message: ``t`` from column t_col, then each port (shape, its columns)."""
    out: Layout = [_tag(1, 1), t_col]
    for number, (shape, cols) in enumerate(ports, 2):
        if shape == ():
            out += [_tag(number, 1), cols[0]]
        elif shape == (3,):
            out += [_tag(number, 2) + _varint(27), *fixed_fields(cols)]
        else:
            out += packed(number, cols)
    return out


def raw_layout(t_col: int, cols: list[int]) -> Layout:
    """Layout of a ``RawRow`` of the first log format (``t`` = 1, packed ``data`` = 2)."""
    return [_tag(1, 1), t_col, *packed(2, cols)]


class RowEncoder:
    """Encodes a fixed list of messages for many rows of a value matrix in one numpy pass.

    ``encode(V)`` returns one bytes object: row r's messages are at
    ``r * row_size + bounds[j][0] : r * row_size + bounds[j][1]``. ``decode`` is the inverse
    for one message whose layout names the columns 0..n-1.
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
        return self.encode_array(V).tobytes()

    def encode_array(self, V: np.ndarray) -> np.ndarray:
        """The (n, row_size) bytes of ``encode`` as an array."""
        n = V.shape[0]
        out = np.empty((n, self.row_size), np.uint8)
        out[:] = self._template
        if self._cols.size:
            vals = np.ascontiguousarray(V[:, self._cols], dtype="<f8")
            out[:, self._pos] = vals.view(np.uint8).reshape(n, -1)
        return out

    def decode(self, blob: bytes, what: str) -> np.ndarray:
        """(n, columns) float64 values of n messages of ``row_size`` bytes each, laid end to end.

        Raises ValueError naming ``what`` if a message is not of this layout.
        """
        if len(blob) % max(self.row_size, 1):
            raise ValueError(f"{what}: messages are not {self.row_size} bytes each")
        a = np.frombuffer(blob, np.uint8).reshape(-1, self.row_size)
        const = np.ones(self.row_size, bool)
        const[self._pos] = False
        if not (a[:, const] == self._template[const]).all():
            raise ValueError(f"{what}: a message does not have the layout of its channel")
        vals = np.ascontiguousarray(a[:, self._pos]).view("<f8").astype(float)
        out = np.empty((a.shape[0], int(self._cols.max(initial=-1)) + 1))
        out[:, self._cols] = vals
        return out
