"""The topics of a quadform log and the publisher that writes them into a ``foxglove.Context``.

Topic convention (the same for an MCAP file and for the live WebSocket server):

========================  ===========================  =====================================
topic                     schema                       content, Plot message path
========================  ===========================  =====================================
``/<block>``              ``quadform.<Type>``          one message per logged row: ``t`` [s,
                                                       exact float64] and every logged port
                                                       of the block: ``/f1/ctrl.F`` (scalar),
                                                       ``/f1/plant.p.x`` ``.y`` ``.z``
                                                       (3-vector), ``/f1/ctrl.eta1[0]`` (other)
``/tf``                   ``foxglove.FrameTransforms`` world -> each body (``cast``)
``/scene/models``         ``foxglove.SceneUpdate``     frame-locked body models (1 Hz)
``/scene/dynamic``        ``foxglove.SceneUpdate``     the decorations' entities (30 Hz)
``/scene/paths``          ``foxglove.SceneUpdate``     the bodies' paths (1 Hz)
(a decoration's)          (its own)                    one message per logged row
========================  ===========================  =====================================

Scene decorators (``quadform.scene`` entry points, ``cast.Decoration``) add per-row topics of
their own (after the block topics) and draw in the scene.

A nested block path ``car1.plant`` becomes ``/car1/plant``. The message of a block
(``quadform.schemas``) is named after its type (``quadrotor`` -> ``quadform.Quadrotor``, with a
suffix ``_2``... when blocks of one type log different ports); its fields are ``t`` = 1 and the
ports = 2, 3, ... in port order: ``double`` (scalar), ``quadform.Vector3`` (3-vector, ``x, y,
z`` = entries 0, 1, 2; for Euler angles q: phi, theta, psi) or packed ``repeated double``.
The channel metadata holds the block path, its signals (JSON: path, shape, unit, description;
what ``load_mcap`` decodes with) and ``unit.<port>``. The log time of a message is the
simulation time in ns; ``t`` keeps it exactly.

Writing is batched: ``write`` copies the signal buffer into a preallocated block of rows;
every ``batch_rows`` rows one numpy pass encodes all block messages and the decorations'
per-row messages (another one the /tf and /scene/dynamic messages, ``scene``) and all are
handed to the context in one C-level loop (one call per message, no per-message Python
objects besides bytes).
"""
from __future__ import annotations

import fnmatch
import json
import math
from collections import deque
from itertools import repeat
from typing import Any, Sequence

import foxglove
import numpy as np
from foxglove.messages import FrameTransforms, SceneUpdate

from ..result import SignalInfo
from . import schemas
from .cast import Scene, SceneOptions, bind_scene
from .errors import McapLogError
from .scene import SceneBuilder


def topic_of(block: str) -> str:
    """``"car1.plant"`` -> ``"/car1/plant"``."""
    return "/" + block.replace(".", "/")


def select(signals: Sequence[SignalInfo], ports: Sequence[str] | None) -> list[SignalInfo]:
    """Signals matching any of the glob patterns (``plant*.p``); all when ``ports`` is None."""
    if ports is None:
        return list(signals)
    if isinstance(ports, str):
        ports = [ports]
    for pat in ports:
        if not any(fnmatch.fnmatchcase(s.path, pat) for s in signals):
            names = [s.path for s in signals]
            raise McapLogError(f"McapSink: port pattern {pat!r} matches no signal; signals are: "
                               + ", ".join(names[:30]) + (f", ... ({len(names)} in all)" if len(names) > 30 else ""))
    return [s for s in signals if any(fnmatch.fnmatchcase(s.path, pat) for pat in ports)]


def signal_record(s: SignalInfo) -> dict[str, Any]:
    rec = {"path": s.path, "shape": list(s.port.shape), "unit": s.port.unit, "description": s.port.description}
    if s.port.kind != "real":
        rec["kind"] = s.port.kind
        if s.port.enum:
            rec["enum"] = s.port.enum
    return rec


def _next_tick(t: float, rate: float) -> float:
    """Start of the tick (of ``rate`` per second of simulation time) after the one holding t."""
    return (math.floor(t * rate + 1e-9) + 1 - 1e-9) / rate


def message_names(blocks: dict[str, list[SignalInfo]], types: dict[str, Any]) -> dict[str, str]:
    """The message name of each block (without ``quadform.``): from its type in ``meta["blocks"]``
    (or its own name), ``_2``, ``_3``... added for another port layout under the same name."""
    taken: dict[str, Any] = {"Vector3": None, "RawRow": None}  # name -> ports
    out = {}
    for block, sigs in blocks.items():
        base = schemas.message_name(str(types.get(block) or block.rsplit(".", 1)[-1]))
        ports = tuple((s.port.name, s.port.shape) for s in sigs)
        name, i = base, 1
        while name in taken and taken[name] != ports:
            i += 1
            name = f"{base}_{i}"
        taken[name] = ports
        out[block] = name
    return out


def _merge(pending: list[tuple[int, Any, Any]], k: int, lts: list[int], bases: list[Any], msgs: list[bytes],
           times: list[int]) -> tuple[list[Any], list[bytes], list[int]]:
    """The k-per-row message lists with the pending (row, base, message)s, in row order, put
    after the messages of their row."""
    out_b: list[Any] = []
    out_m: list[bytes] = []
    out_t: list[int] = []
    done = 0
    for r, base, m in pending:
        j = (r + 1) * k
        out_b += bases[done:j]
        out_m += msgs[done:j]
        out_t += times[done:j]
        out_b.append(base)
        out_m.append(m)
        out_t.append(lts[r])
        done = max(done, j)
    return out_b + bases[done:], out_m + msgs[done:], out_t + times[done:]


class Publisher:
    """Creates the channels of a run in ``ctx`` and logs rows to them (see module docstring)."""

    def __init__(
        self,
        ctx: foxglove.Context,
        signals: Sequence[SignalInfo],
        meta: dict[str, Any],
        *,
        ports: Sequence[str] | None = None,
        batch_rows: int = 64,
        scene_rate: float = 30.0,
        static_rate: float = 1.0,
        scene: bool = True,
        scene_options: SceneOptions | None = None,
        decorators: Sequence[Any] | None = None,
    ) -> None:
        self.signals = list(signals)
        self.selected = select(self.signals, ports)
        width = 1 + sum(s.port.size for s in self.signals)
        self._buf = np.zeros((max(1, batch_rows), width))
        self._n = 0  # rows in the buffer
        self._origin: float | None = None
        self.rows = 0
        self.t_first: float | None = None
        self.t_last: float | None = None
        self.channels: list[Any] = []
        layouts: list[schemas.Layout] = []
        topics: dict[str, str] = {}

        def channel(topic: str, schema: foxglove.Schema, what: str, metadata: dict[str, str]) -> foxglove.Channel:
            if topic in topics:
                raise McapLogError(f"McapSink: topic {topic} of {what} is also the topic of {topics[topic]}; rename a block")
            topics[topic] = what
            ch = foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=ctx, metadata=metadata)
            self.channels.append(ch)
            return ch

        logs: list[foxglove.Channel] = []
        self.blocks: dict[str, list[SignalInfo]] = {}  # block path -> its logged signals, in order
        for s in self.selected:
            self.blocks.setdefault(s.block, []).append(s)
        names = message_names(self.blocks, dict(meta.get("blocks") or {}))
        block_schemas: dict[str, foxglove.Schema] = {}
        for block, sigs in self.blocks.items():
            bad = next((s for s in sigs if s.port.name == "t"), None)
            if bad is not None:
                raise McapLogError(f"McapSink: output port {bad.path} is named 't', the time field of the block's "
                                   "message; rename the port or leave it out of the log (ports=[...])")
            name = names[block]
            if name not in block_schemas:
                fds = schemas.block_descriptor_set(name, [(s.port.name, s.port.shape) for s in sigs])
                block_schemas[name] = foxglove.Schema(name=f"{schemas.PACKAGE}.{name}", encoding="protobuf", data=fds)
            md = {"block": block, "signals": json.dumps([signal_record(s) for s in sigs])}
            md.update({f"unit.{s.port.name}": s.port.unit for s in sigs})
            logs.append(channel(topic_of(block), block_schemas[name], f"block {block}", md))
            layouts.append(schemas.block_layout(0, [(s.port.shape, [1 + s.offset + i for i in range(s.port.size)])
                                                    for s in sigs]))
        # the decorations (also without the scene: their per-row topics)
        self.cast: Scene = bind_scene(self.signals, meta, decorators, scene_options)
        self._extra: list[tuple[Any, int]] = []  # (decoration, its number of value columns)
        shared: dict[tuple[str, bytes], foxglove.Schema] = {}
        col = width
        for d in self.cast.decorations:
            if not d.topics:
                continue
            if d.values is None:
                raise McapLogError(f"McapSink: scene decoration {d.name!r} has topics but no values(rows)")
            for rt in d.topics:
                key = (rt.schema, rt.schema_data)
                if key not in shared:
                    shared[key] = foxglove.Schema(name=rt.schema, encoding="protobuf", data=rt.schema_data)
                logs.append(channel(rt.topic, shared[key], rt.what or f"scene decoration {d.name}", rt.metadata))
                layouts.append([it + col if isinstance(it, int) else it for it in rt.layout])
            self._extra.append((d, d.width))
            self._values(d, d.width, np.zeros((0, width)))  # a wrong shape is an error before the run
            col += d.width
        self._enc = schemas.RowEncoder(layouts)
        self._bases = [ch.base for ch in logs]
        # message boundaries in the encoded blob of a full batch (messages are contiguous)
        starts = [a for a, _ in self._enc.bounds]
        size = self._enc.row_size
        self._edges: list[int] = [r * size + a for r in range(self._buf.shape[0]) for a in starts] + [self._buf.shape[0] * size]
        # scene: raw channels with foxglove's schemas, fed with encoded messages like the rest
        self._scene: SceneBuilder | None = None
        self._next_scene = math.inf  # no scene message or trail point due before this time
        self._pending: list[tuple[int, Any, bytes | None]] = []  # (row in batch, channel base, message)
        if scene and self.cast.bodies:
            tf, update = FrameTransforms.get_schema(), SceneUpdate.get_schema()
            self._tf, self._models, self._dyn, self._paths = (
                channel(topic, sch, "the scene", {}).base for topic, sch in
                (("/tf", tf), ("/scene/models", update), ("/scene/dynamic", update), ("/scene/paths", update)))
            self._scene = SceneBuilder(self.cast)
            self._rates = (scene_rate, static_rate)
            self._next_t = [-math.inf, -math.inf]  # no tick before these times
            self._next_scene = -math.inf
        self._log: Any = type(self.channels[0].base).log if self.channels else None

    # -- writing ----------------------------------------------------------------------------
    def ns(self, t: float) -> int:
        assert self._origin is not None
        return int(round((t - self._origin) * 1e9))

    def write(self, t: float, values: np.ndarray) -> None:
        """Buffer one row (the time, then the signal buffer); flush when the batch is full."""
        if self._origin is None:
            self._origin = min(0.0, t)  # log times are >= 0 (MCAP times are unsigned)
            self.t_first = t
        i = self._n
        row = self._buf[i]
        row[0] = t
        row[1:] = values
        self._n = i + 1
        self.rows += 1
        self.t_last = t
        if t >= self._next_scene:
            self._queue_scene(i, row, t)
        if i + 1 == len(self._buf):
            self.flush()

    def _queue_scene(self, i: int, row: np.ndarray, t: float) -> None:
        """Note the scene messages due at this row (at most one per tick of each rate): /tf and
        /scene/dynamic are encoded at the flush, for all rows at once; the 1 Hz ones now."""
        sc = self._scene
        assert sc is not None
        sc.sample_trails(row)
        nxt = self._next_t
        if t >= nxt[0]:
            nxt[0] = _next_tick(t, self._rates[0])
            self._pending.append((i, self._tf, None))
            if sc.has_dynamic:
                self._pending.append((i, self._dyn, None))
        if t >= nxt[1]:
            nxt[1] = _next_tick(t, self._rates[1])
            ns = self.ns(t)
            self._pending.append((i, self._models, sc.models(ns)))
            self._pending.append((i, self._paths, sc.paths(row, ns)))
        self._next_scene = min(nxt[0], nxt[1], sc.next_trail)

    def flush(self) -> None:
        """Encode and log the buffered rows, in row order, scene messages after their row.

        All messages of the batch go to the context in one C-level loop (no Python code runs
        between them, so SIGINT is handled before or after it, not half-way). An interrupt while
        encoding leaves the batch for the next call; the buffer is emptied just before the send,
        so an interrupt arriving during the send (raised right after it) does not log it twice.
        """
        n = self._n
        if n == 0:
            return
        V = self._buf[:n]
        if self._extra:
            V = np.hstack([V, *(self._values(d, w, V) for d, w in self._extra)])
        blob = self._enc.encode(V)
        assert self._origin is not None
        lts = np.rint((V[:, 0] - self._origin) * 1e9).astype(np.int64)
        k, e = len(self._bases), self._edges
        bases = self._bases * n
        msgs = [blob[a:b] for a, b in zip(e[:n * k], e[1:n * k + 1])]
        times = np.repeat(lts, k).tolist()
        pending = self._pending
        if pending:
            if self._scene is not None:
                self._encode_scene(V, lts)
            bases, msgs, times = _merge(pending, k, lts.tolist(), bases, msgs, times)
        # emptied before the send: a SIGINT during it is raised after it, with the batch done
        self._n = 0
        pending.clear()
        self._send(bases, msgs, times)

    @staticmethod
    def _values(d: Any, w: int, V: np.ndarray) -> np.ndarray:
        got = np.asarray(d.values(V))
        if got.shape != (V.shape[0], w):
            raise McapLogError(f"McapSink: scene decoration {d.name!r}: values gave shape {got.shape}, its topics need "
                               f"({V.shape[0]}, {w})")
        return got

    def _encode_scene(self, V: np.ndarray, lts: np.ndarray) -> None:
        """Fill in the /tf and /scene/dynamic messages of the batch, each kind in one pass."""
        sc, pending = self._scene, self._pending
        assert sc is not None
        for base, encode in ((self._tf, sc.transforms), (self._dyn, sc.dynamic)):
            idx = [j for j, (_, b, m) in enumerate(pending) if b is base and m is None]
            if idx:
                rows = [pending[j][0] for j in idx]
                for j, m in zip(idx, encode(V[rows], lts[rows].tolist())):
                    pending[j] = (pending[j][0], base, m)

    def _send(self, bases: list[Any], msgs: list[bytes], times: list[int]) -> None:
        """``base.log(msg, time)`` for each message: one C-level map, no Python per message."""
        if bases:
            deque(map(self._log, bases, msgs, times, repeat(None)), maxlen=0)

    def close(self) -> None:
        self.flush()
        registry = getattr(foxglove.channel, "_channels_by_id", {})  # foxglove keeps every Channel
        for ch in self.channels:
            ch.close()
            registry.pop(ch.id(), None)  # let a long sweep of runs free them
