"""The topics of a quadform log and the publisher that writes them into a ``foxglove.Context``.

Topic convention (the same for an MCAP file and for the live WebSocket server):

========================  ===========================  =====================================
topic                     schema                       content, Plot message path
========================  ===========================  =====================================
``/<block>/<port>``       ``quadform.Scalar``          scalar port: ``/plant1/u.value``
                          ``quadform.Vector3``         3-vector: ``/plant1/p.x`` ``.y`` ``.z``
                          ``quadform.Vector``          other sizes: ``/ctrl/k.data[0]``
``/raw/<block>``          ``quadform.RawRow``          ``t`` [s, float64] and ``data``: every
                                                       logged output of the block, in order
                                                       (``/raw``: all of them, ``raw_groups="run"``)
``/formation/<name>``     ``quadform.FormationSafety`` ``.distance`` l, ``.margin_avoidance``
                                                       l - r_a, ``.margin_measurement`` r_c - l
``/tf``                   ``foxglove.FrameTransforms`` world -> each vehicle and leader
``/scene/models``         ``foxglove.SceneUpdate``     frame-locked quadrotors, leaders,
                                                       r_a / r_c spheres (1 Hz)
``/scene/dynamic``        ``foxglove.SceneUpdate``     links leader -> follower, thrust arrows
``/scene/paths``          ``foxglove.SceneUpdate``     leader path and vehicle trails (1 Hz)
========================  ===========================  =====================================

A nested block path ``follower1.plant`` becomes ``/follower1/plant``. 3-vectors are always
``x, y, z`` = entries 0, 1, 2 (for Euler angles q: phi, theta, psi). Every channel carries the
unit and description of its port in its metadata. The log time of a message is the simulation
time in ns; the raw rows keep the exact float64 time and values.

Writing is batched: ``write`` copies the signal buffer into a preallocated block of rows;
every ``batch_rows`` rows one numpy pass encodes all signal messages of the block and each is
handed to the context (one call per message, no per-message Python objects besides bytes).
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
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

from ..result import SignalInfo
from . import schemas
from .errors import McapLogError
from .scene import Cast, SceneBuilder, SceneOptions, find_cast, safety_columns


def topic_of(path: str) -> str:
    """``"follower1.plant.p"`` -> ``"/follower1/plant/p"``."""
    return "/" + path.replace(".", "/")


def raw_topic(block: str) -> str:
    return "/raw/" + block.replace(".", "/")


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
    return {"path": s.path, "shape": list(s.port.shape), "unit": s.port.unit, "description": s.port.description}


def _next_tick(t: float, rate: float) -> float:
    """Start of the tick (of ``rate`` per second of simulation time) after the one holding t."""
    return (math.floor(t * rate + 1e-9) + 1 - 1e-9) / rate


class Publisher:
    """Creates the channels of a run in ``ctx`` and logs rows to them (see module docstring)."""

    def __init__(
        self,
        ctx: foxglove.Context,
        signals: Sequence[SignalInfo],
        meta: dict[str, Any],
        *,
        ports: Sequence[str] | None = None,
        batch_rows: int = 256,
        scene_rate: float = 30.0,
        static_rate: float = 1.0,
        scene: bool = True,
        scene_options: SceneOptions | None = None,
        raw_groups: str = "block",
    ) -> None:
        if raw_groups not in ("block", "run"):
            raise McapLogError(f"McapSink: raw_groups must be 'block' or 'run', got {raw_groups!r}")
        self.signals = list(signals)
        self.selected = select(self.signals, ports)
        width = 1 + sum(s.port.size for s in self.signals)
        self._buf = np.zeros((max(1, batch_rows), width))
        self._n = 0  # rows in the buffer
        self._done_rows = self._done_pending = 0  # progress of an interrupted flush
        self._origin: float | None = None
        self.rows = 0
        self.t_first: float | None = None
        self.t_last: float | None = None
        fds = schemas.descriptor_set()
        sch = {name: foxglove.Schema(name=name, encoding="protobuf", data=fds)
               for name in (schemas.SCALAR, schemas.VECTOR3, schemas.VECTOR, schemas.RAW_ROW, schemas.SAFETY)}
        self.channels: list[Any] = []
        layouts: list[schemas.Layout] = []
        topics: dict[str, str] = {}

        def channel(topic: str, schema: str, what: str, metadata: dict[str, str]) -> foxglove.Channel:
            if topic in topics:
                raise McapLogError(f"McapSink: topic {topic} of {what} is also the topic of {topics[topic]}; rename a block")
            topics[topic] = what
            ch = foxglove.Channel(topic, schema=sch[schema], message_encoding="protobuf", context=ctx, metadata=metadata)
            self.channels.append(ch)
            return ch

        logs: list[foxglove.Channel] = []
        for s in self.selected:
            cols = [1 + s.offset + i for i in range(s.port.size)]
            name, lay = schemas.signal_layout(cols)
            logs.append(channel(topic_of(s.path), name, f"signal {s.path}",
                                {"signal": s.path, "unit": s.port.unit, "description": s.port.description,
                                 "shape": json.dumps(list(s.port.shape))}))
            layouts.append(lay)
        self.groups: dict[str, list[SignalInfo]] = {}  # raw topic -> its signals
        for s in self.selected:
            self.groups.setdefault(raw_topic(s.block) if raw_groups == "block" else "/raw", []).append(s)
        for topic, sigs in self.groups.items():
            cols = [1 + s.offset + i for s in sigs for i in range(s.port.size)]
            block = sigs[0].block if raw_groups == "block" else ""
            logs.append(channel(topic, schemas.RAW_ROW, f"raw rows {topic}",
                                {"block": block, "signals": json.dumps([signal_record(s) for s in sigs])}))
            layouts.append(schemas.raw_layout(0, cols))
        self.cast: Cast = find_cast(self.signals, meta)  # also without the scene: the formation topics
        self._links = self.cast.links
        for j, k in enumerate(self._links):
            logs.append(channel(f"/formation/{k.name}", schemas.SAFETY, f"formation link {k.name}",
                                {"follower": k.follower.path, "leader": k.leader.path, "r_a": repr(k.r_a), "r_c": repr(k.r_c),
                                 "unit": "m", "fields": "distance l; margin_avoidance l - r_a; margin_measurement r_c - l"}))
            layouts.append(schemas.fixed_fields([width + 3 * j, width + 3 * j + 1, width + 3 * j + 2]))
        self._enc = schemas.RowEncoder(layouts)
        self._bases = [ch.base for ch in logs]
        self._log: Any = type(self._bases[0]).log if self._bases else None
        # message boundaries in the encoded blob of a full batch (messages are contiguous)
        starts = [a for a, _ in self._enc.bounds]
        size = self._enc.row_size
        self._edges: list[int] = [r * size + a for r in range(self._buf.shape[0]) for a in starts] + [self._buf.shape[0] * size]
        # scene
        self._scene: SceneBuilder | None = None
        self._pending: list[tuple[int, Any, Any]] = []  # (row in batch, channel, message)
        if scene and not self.cast.empty:
            for topic in ("/tf", "/scene/models", "/scene/dynamic", "/scene/paths"):
                channel_guard = topics.setdefault(topic, "scene")
                if channel_guard != "scene":
                    raise McapLogError(f"McapSink: topic {topic} is taken by {channel_guard}; rename a block")
            self._scene = SceneBuilder(self.cast, scene_options)
            self._tf = FrameTransformsChannel("/tf", context=ctx)
            self._models = SceneUpdateChannel("/scene/models", context=ctx)
            self._dyn = SceneUpdateChannel("/scene/dynamic", context=ctx)
            self._paths = SceneUpdateChannel("/scene/paths", context=ctx)
            self.channels += [self._tf, self._models, self._dyn, self._paths]
            self._rates = (scene_rate, static_rate)
            self._next_t = [-math.inf, -math.inf]  # no tick before these times

    # -- writing ----------------------------------------------------------------------------
    def ns(self, t: float) -> int:
        assert self._origin is not None
        return int(round((t - self._origin) * 1e9))

    def write(self, t: float, values: np.ndarray) -> None:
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
        if self._scene is not None:
            self._queue_scene(i, row, t)
        if self._n == self._buf.shape[0]:
            self.flush()

    def _queue_scene(self, i: int, row: np.ndarray, t: float) -> None:
        """Build the scene messages due at this row (at most one per tick of each rate)."""
        sc = self._scene
        assert sc is not None
        sc.sample_trails(row)
        nxt = self._next_t
        if t >= nxt[0]:
            nxt[0] = _next_tick(t, self._rates[0])
            ns = self.ns(t)
            self._pending.append((i, self._tf, sc.transforms(row, ns)))
            if self.cast.links or any(v.thrust is not None for v in self.cast.vehicles):
                self._pending.append((i, self._dyn, sc.dynamic(row, ns)))
        if t >= nxt[1]:
            nxt[1] = _next_tick(t, self._rates[1])
            ns = self.ns(t)
            self._pending.append((i, self._models, sc.models(ns)))
            self._pending.append((i, self._paths, sc.paths(row, ns)))

    def flush(self) -> None:
        """Encode and log the buffered rows (in row order, scene messages after their row).

        Resumable: if an exception (KeyboardInterrupt) stops it half-way, the next call goes on
        from the first row not yet logged, so no row is logged twice or lost.
        """
        n = self._n
        if n == 0:
            return
        V = self._buf[:n]
        if self._links:
            V = np.hstack([V, safety_columns(V, self._links)])
        blob = self._enc.encode(V)
        assert self._origin is not None
        lts = np.rint((V[:, 0] - self._origin) * 1e9).astype(np.int64)
        pending = self._pending
        while self._done_pending < len(pending):
            r, ch, msg = pending[self._done_pending]
            if self._done_rows <= r:
                self._log_rows(blob, lts, self._done_rows, r + 1)
                self._done_rows = r + 1
            self._done_pending += 1
            ch.log(msg, log_time=int(lts[r]))
        self._log_rows(blob, lts, self._done_rows, n)
        self._done_rows = self._done_pending = 0
        pending.clear()
        self._n = 0

    def _log_rows(self, blob: bytes, lts: np.ndarray, r0: int, r1: int) -> None:
        """Log the signal messages of rows r0..r1-1: one C-level map over all of them."""
        if r1 <= r0 or self._log is None:
            return
        k, e = len(self._bases), self._edges
        i0, i1 = r0 * k, r1 * k
        msgs = [blob[a:b] for a, b in zip(e[i0:i1], e[i0 + 1:i1 + 1])]
        deque(map(self._log, self._bases * (r1 - r0), msgs, np.repeat(lts[r0:r1], k).tolist(), repeat(None)), maxlen=0)

    def close(self) -> None:
        self.flush()
        registry = getattr(foxglove.channel, "_channels_by_id", {})  # foxglove keeps every Channel
        for ch in self.channels:
            ch.close()
            registry.pop(ch.id(), None)  # let a long sweep of runs free them
