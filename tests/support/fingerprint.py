"""Fingerprints of runs and logs, to show that a refactoring changed no bit of a trajectory.

``tests/data/reference/`` holds the fingerprints of the shipped scenarios as computed by the
engine before the redesign (commit d305ddc): sha256 of every logged signal, and of every MCAP
topic's messages (log time + data).
"""
from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np


def run_fingerprint(res: Any) -> dict[str, str]:
    """sha256 of the time vector and of each signal's array (C order, float64 bytes)."""
    out = {"t": hashlib.sha256(np.ascontiguousarray(res.t).tobytes()).hexdigest()}
    for s in res.signals:
        out[s.path] = hashlib.sha256(np.ascontiguousarray(res[s.path]).tobytes()).hexdigest()
    return out


def mcap_digest(path: str) -> dict[str, Any]:
    """Per-topic sha256 over (log time, data) of every message, and of each metadata record."""
    from mcap.reader import make_reader

    topics: dict[str, Any] = {}
    with open(path, "rb") as f:
        r = make_reader(f)
        for _schema, channel, msg in r.iter_messages(log_time_order=False):
            h = topics.setdefault(channel.topic, hashlib.sha256())
            h.update(msg.log_time.to_bytes(8, "little"))
            h.update(msg.data)
        meta = {m.name: hashlib.sha256(json.dumps(m.metadata, sort_keys=True).encode()).hexdigest()
                for m in r.iter_metadata()}
    return {"topics": {k: v.hexdigest() for k, v in sorted(topics.items())}, "metadata": meta}
