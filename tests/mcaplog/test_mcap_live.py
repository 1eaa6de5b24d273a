"""LiveSink: the log's topics over the Foxglove WebSocket protocol on 127.0.0.1, and its pacing.

The client is a minimal RFC 6455 one written here (no extra dependency).
"""
from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time

import numpy as np
import pytest

from quadform import Simulator, SolverOptions
from quadform.mcaplog import LiveSink
from tests.support.mcap import DT, formation


class WsClient:
    def __init__(self, port: int, protocol: str = "foxglove.sdk.v1") -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                           f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {protocol}\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            assert chunk, "connection closed during the handshake"
            head += chunk
        assert head.startswith(b"HTTP/1.1 101"), head
        self.protocol_line = [ln for ln in head.decode().split("\r\n") if ln.lower().startswith("sec-websocket-protocol")]

    def _exact(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = self.sock.recv(n - len(buf))
            if not chunk:
                raise ConnectionError("closed")
            buf += chunk
        return buf

    def recv(self) -> tuple[int, bytes]:
        b0, b1 = self._exact(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._exact(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._exact(8))[0]
        mask = self._exact(4) if b1 & 0x80 else None
        data = self._exact(n)
        if mask:
            data = bytes(c ^ mask[i % 4] for i, c in enumerate(data))
        return b0 & 0x0F, data

    def send_text(self, text: str) -> None:
        data = text.encode()
        mask = os.urandom(4)
        n = len(data)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n))
        self.sock.sendall(head + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(data)))

    def close(self) -> None:
        self.sock.close()


def test_live_sink_serves_the_topics_on_loopback():
    built, meta = formation()
    sim = Simulator(built, SolverOptions(t_stop=1.0, dt=DT))
    sink = LiveSink(port=0, realtime=False)
    sink.open(sim.signals, meta)
    client = None
    port = sink.port
    try:
        assert port > 0
        client = WsClient(port)
        channels: dict[str, dict] = {}
        while "/tf" not in channels:  # serverInfo, then the channel advertisements
            op, data = client.recv()
            if op == 1:
                msg = json.loads(data)
                if msg.get("op") == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
        for topic, schema in (("/plant1", "quadform.Quadrotor"), ("/sat1", "quadform.ThrustSaturation"),
                              ("/formation/R1", "quadform.FormationSafety"), ("/tf", "foxglove.FrameTransforms"),
                              ("/scene/models", "foxglove.SceneUpdate")):
            assert channels[topic]["schemaName"] == schema and channels[topic]["encoding"] == "protobuf"
        client.send_text(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": channels["/plant1"]["id"]}, {"id": 8, "channelId": channels["/tf"]["id"]}]}))
        S = np.arange(sim.S.size, dtype=float) * 0.5
        p_off = next(s.offset for s in sim.signals if s.path == "plant1.p")
        got: dict[int, tuple[int, bytes]] = {}
        k = 0
        deadline = time.monotonic() + 20
        client.sock.settimeout(0.05)
        while len(got) < 2 and time.monotonic() < deadline:
            sink.write(k * DT, S)  # keep writing until the subscription is in place
            k += 1
            try:
                while True:
                    op, data = client.recv()
                    if op == 2 and data[0] == 1:
                        sub, ts = struct.unpack_from("<IQ", data, 1)
                        got.setdefault(sub, (ts, data[13:]))
            except (socket.timeout, TimeoutError):
                pass
        assert set(got) == {7, 8}, "no message data received"
        ts, payload = got[7]
        assert ts % 1_000_000 == 0  # simulation time in ns of one of the rows
        vec3 = b"".join(bytes([tag]) + struct.pack("<d", x) for tag, x in zip(b"\x09\x11\x19", S[p_off:p_off + 3]))
        assert payload[0] == 0x09 and round(struct.unpack_from("<d", payload, 1)[0] * 1e9) == ts  # t, then p, v, q, dq
        assert payload[9:38] == b"\x12\x1b" + vec3 and payload[38:40] == b"\x1a\x1b" and len(payload) == 9 + 4 * 29
        assert b"world" in got[8][1] and b"plant1" in got[8][1]
    finally:
        sink.close(None, None)
        if client is not None:
            client.close()
    assert sink.server is None
    with pytest.raises(OSError):  # the server is gone
        WsClient(port)


class FakeClock:
    def __init__(self) -> None:
        self.now, self.slept = 100.0, []

    def perf_counter(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.now += s


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_realtime_pacing_sleeps_to_simulation_time(monkeypatch, speed):
    import quadform.mcaplog.live as live

    clock = FakeClock()
    monkeypatch.setattr(live, "time", clock)
    built, meta = formation()
    sink = LiveSink(port=0, realtime=True, speed=speed)
    Simulator(built, SolverOptions(t_stop=0.5, dt=DT, log_every=10), [sink]).run(meta=meta)
    assert len(clock.slept) == 50  # every row after the first waits for its time
    assert sum(clock.slept) == pytest.approx(0.5 / speed)
    assert clock.now == pytest.approx(100.0 + 0.5 / speed)


def test_fast_mode_never_sleeps(monkeypatch):
    import quadform.mcaplog.live as live

    clock = FakeClock()
    monkeypatch.setattr(live, "time", clock)
    built, meta = formation()
    Simulator(built, SolverOptions(t_stop=0.2, dt=DT), [LiveSink(port=0, realtime=False)]).run(meta=meta)
    assert clock.slept == []
