"""``LiveSink``: the topics of a log served live over the Foxglove WebSocket protocol.

Open Foxglove, "Open connection", ``ws://127.0.0.1:8765``. The server binds to loopback only.
With ``realtime=True`` the run is paced so that simulation time advances with the wall clock
(times ``speed``); otherwise it runs as fast as it can and the viewer may drop messages.
"""
from __future__ import annotations

import time
from typing import Any, Sequence

import foxglove
import numpy as np
from foxglove.websocket import Capability

from ..result import SignalInfo
from .cast import SceneOptions
from .errors import McapLogError
from .topics import Publisher


class LiveSink:
    """A Sink publishing every logged row to a local Foxglove WebSocket server."""

    def __init__(
        self,
        *,
        port: int = 8765,
        host: str = "127.0.0.1",
        realtime: bool = True,
        speed: float = 1.0,
        ports: Sequence[str] | None = None,
        scene_rate: float = 30.0,
        scene_options: SceneOptions | None = None,
        decorators: Sequence[Any] | None = None,
        name: str = "quadform",
        keep_open: bool = False,
    ) -> None:
        if not speed > 0:
            raise McapLogError(f"LiveSink: speed must be > 0, got {speed}")
        self.host, self._port, self.realtime, self.speed, self.name = host, port, realtime, speed, name
        self.keep_open = keep_open
        self._opts: dict[str, Any] = dict(ports=ports, scene_rate=scene_rate, scene_options=scene_options,
                                          decorators=decorators)
        self.server: Any = None
        self._pub: Publisher | None = None

    @property
    def port(self) -> int:
        """The bound port (useful with ``port=0``)."""
        return self.server.port if self.server is not None else self._port

    def open(self, signals: Sequence[SignalInfo], meta: dict[str, Any]) -> None:
        ctx = foxglove.Context()
        self._pub = Publisher(ctx, signals, meta, batch_rows=1, **self._opts)
        self.server = foxglove.start_server(name=self.name, host=self.host, port=self._port, context=ctx,
                                            capabilities=[Capability.Time])
        self._ctx = ctx
        self._wall0: float | None = None
        self._t0 = 0.0

    def write(self, t: float, values: np.ndarray) -> None:
        pub = self._pub
        assert pub is not None, "LiveSink.write before open"
        if self.realtime:
            now = time.perf_counter()
            if self._wall0 is None:
                self._wall0, self._t0 = now, t
            delay = self._wall0 + (t - self._t0) / self.speed - now
            if delay > 0:
                time.sleep(delay)
        pub.write(t, values)  # batch of one row: logged at once
        self.server.broadcast_time(pub.ns(t))

    def close(self, summary: dict[str, Any] | None, error: str | None) -> None:
        if self._pub is None:
            return
        pub, self._pub = self._pub, None
        pub.flush()
        if not self.keep_open:
            pub.close()
            self.stop()

    def stop(self) -> None:
        """Stop the server (after ``close`` with ``keep_open=True``)."""
        if self.server is not None:
            self.server.stop()
            self.server = None
