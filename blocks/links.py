"""The links of a run's formation, as ``meta["formation"]`` lists them.

An entry is a mapping: ``name``, ``leader``, the follower's plant (``follower`` or ``plant``),
``r_a``, ``r_c``, and the thrust signal (``thrust``, or ``<saturation>.u`` when a
``saturation`` block is named); ``sensor`` and ``controller`` name the follower's blocks.
"""
from __future__ import annotations

from typing import Any


def entries(meta: dict[str, Any]) -> list[Any]:
    """The formation entries of a run's ``meta`` (none: [])."""
    return list(meta.get("formation") or [])


def link_ends(f: dict[str, Any]) -> tuple[str | None, str | None, str | None]:
    """(follower plant, leader, thrust signal) of a formation entry, in either spelling."""
    follower = f.get("follower") or f.get("plant")
    thrust = f.get("thrust") or (f"{f['saturation']}.u" if f.get("saturation") else None)
    return (None if follower is None else str(follower), None if f.get("leader") is None else str(f["leader"]),
            None if thrust is None else str(thrust))
