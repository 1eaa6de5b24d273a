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
from typing import Any, Sequence

import foxglove
import numpy as np
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

from ..result import SignalInfo
from . import schemas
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
            raise ValueError(f"McapSink: port pattern {pat!r} matches no signal; signals are: "
                             + ", ".join(s.path for s in signals))
    return [s for s in signals if any(fnmatch.fnmatchcase(s.path, pat) for pat in ports)]


def signal_record(s: SignalInfo) -> dict[str, Any]:
    return {"path": s.path, "shape": list(s.port.shape), "unit": s.port.unit, "description": s.port.description}


def _rate_tick(t: float, rate: float) -> int:
    return math.floor(t * rate + 1e-9)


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
    ) -> None:
        self.signals = list(signals)
        self.selected = select(self.signals, ports)
        width = 1 + sum(s.port.size for s in self.signals)
        self._buf = np.zeros((max(1, batch_rows), width))
        self._n = 0
        self._origin: float | None = None
        self.rows = 0
        self.t_last: float | None = None
        fds = schemas.descriptor_set()
        sch = {name: foxglove.Schema(name=name, encoding="protobuf", data=fds)
               for name in (schemas.SCALAR, schemas.VECTOR3, schemas.VECTOR, schemas.RAW_ROW, schemas.SAFETY)}
        self.channels: list[Any] = []
        layouts: list[schemas.Layout] = []
        topics: dict[str, str] = {}

        def channel(topic: str, schema: str, what: str, metadata: dict[str, str]) -> foxglove.Channel:
            if topic in topics:
                raise ValueError(f"McapSink: topic {topic} of {what} is also the topic of {topics[topic]}; rename a block")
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
        self.groups: dict[str, list[SignalInfo]] = {}
        for s in self.selected:
            self.groups.setdefault(s.block, []).append(s)
        for block, sigs in self.groups.items():
            cols = [1 + s.offset + i for s in sigs for i in range(s.port.size)]
            logs.append(channel(raw_topic(block), schemas.RAW_ROW, f"raw block {block}",
                                {"block": block, "signals": json.dumps([signal_record(s) for s in sigs])}))
            layouts.append(schemas.raw_layout(0, cols))
        self.cast: Cast = find_cast(self.signals, meta) if scene else Cast()
        self._links = self.cast.links
        for j, k in enumerate(self._links):
            logs.append(channel(f"/formation/{k.name}", schemas.SAFETY, f"formation link {k.name}",
                                {"follower": k.follower.path, "leader": k.leader.path, "r_a": repr(k.r_a), "r_c": repr(k.r_c),
                                 "unit": "m", "fields": "distance l; margin_avoidance l - r_a; margin_measurement r_c - l"}))
            layouts.append(schemas.fixed_fields([width + 3 * j, width + 3 * j + 1, width + 3 * j + 2]))
        self._enc = schemas.RowEncoder(layouts)
        self._logs = [(ch.base.log, a, b) for ch, (a, b) in zip(logs, self._enc.bounds)]
        # scene
        self._scene: SceneBuilder | None = None
        self._pending: list[tuple[int, Any, Any]] = []  # (row in batch, channel, message)
        if scene and not self.cast.empty:
            for topic in ("/tf", "/scene/models", "/scene/dynamic", "/scene/paths"):
                channel_guard = topics.setdefault(topic, "scene")
                if channel_guard != "scene":
                    raise ValueError(f"McapSink: topic {topic} is taken by {channel_guard}; rename a block")
            self._scene = SceneBuilder(self.cast, scene_options)
            self._tf = FrameTransformsChannel("/tf", context=ctx)
            self._models = SceneUpdateChannel("/scene/models", context=ctx)
            self._dyn = SceneUpdateChannel("/scene/dynamic", context=ctx)
            self._paths = SceneUpdateChannel("/scene/paths", context=ctx)
            self.channels += [self._tf, self._models, self._dyn, self._paths]
            self._rates = (scene_rate, static_rate)
            self._last_tick = [-1 << 62, -1 << 62]

    # -- writing ----------------------------------------------------------------------------
    def ns(self, t: float) -> int:
        assert self._origin is not None
        return int(round((t - self._origin) * 1e9))

    def write(self, t: float, values: np.ndarray) -> None:
        if self._origin is None:
            self._origin = min(0.0, t)  # log times are >= 0 (MCAP times are unsigned)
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
        sc = self._scene
        assert sc is not None
        sc.sample_trails(row)
        fast, slow = _rate_tick(t, self._rates[0]), _rate_tick(t, self._rates[1])
        if fast > self._last_tick[0]:
            self._last_tick[0] = fast
            ns = self.ns(t)
            self._pending.append((i, self._tf, sc.transforms(row, ns)))
            if self.cast.links or any(v.thrust is not None for v in self.cast.vehicles):
                self._pending.append((i, self._dyn, sc.dynamic(row, ns)))
        if slow > self._last_tick[1]:
            self._last_tick[1] = slow
            ns = self.ns(t)
            self._pending.append((i, self._models, sc.models(ns)))
            self._pending.append((i, self._paths, sc.paths(row, ns)))

    def flush(self) -> None:
        """Encode and log the buffered rows (in row order, scene messages after their row)."""
        n = self._n
        if n == 0:
            return
        V = self._buf[:n]
        if self._links:
            V = np.hstack([V, safety_columns(V, self._links)])
        blob = self._enc.encode(V)
        assert self._origin is not None
        lts = np.rint((V[:, 0] - self._origin) * 1e9).astype(np.int64).tolist()
        size = self._enc.row_size
        logs = self._logs
        pending = self._pending
        j = 0
        for r in range(n):
            lt = lts[r]
            o = r * size
            for log, a, b in logs:
                log(blob[o + a:o + b], lt, None)
            while j < len(pending) and pending[j][0] == r:
                pending[j][1].log(pending[j][2], log_time=lt)
                j += 1
        pending.clear()
        self._n = 0

    def close(self) -> None:
        self.flush()
        for ch in self.channels:
            ch.close()
