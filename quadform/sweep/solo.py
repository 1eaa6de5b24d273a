"""``solo: true`` sweeps: each follower of a case runs on its own, so nothing is censored.

The followers of a formation do not interact (each one only reads the leader), but one run of
the whole formation stops when any follower's controller leaves its domain (e.g. (12) is
undefined for l >= r_c), which censors the others. A solo run of follower F is the case's
scenario with the top-level blocks of the *other* followers deleted (``$delete``, their wires
go along), their overrides dropped and ``formation:`` reduced to F's entry; the leader and
everything F's entry names stay. The case's row of F is the summary of F's solo run.
"""
from __future__ import annotations

from typing import Any

ROLES = ("plant", "sensor", "controller", "saturation")


def _top(path: str) -> str:
    return path.split(".", 1)[0]


def solo_layers(formation: list[dict], overrides: list[tuple[str, Any]]) -> list[tuple[str, dict]]:
    """``[(follower name, override dict)]``: one solo scenario per entry of ``formation``."""
    out = []
    for entry in formation:
        keep = {_top(entry[r]) for r in ("leader", *ROLES) if entry.get(r)}
        gone = sorted({_top(e[r]) for e in formation for r in ROLES if e.get(r)} - keep)
        layer: dict[str, Any] = {k: v for k, v in overrides if _top(k) not in gone}
        for b in gone:
            layer[f"blocks.{b}"] = {"$delete": True}
        layer["formation"] = {"$replace": [entry]}
        out.append((str(entry["name"]), layer))
    return out
