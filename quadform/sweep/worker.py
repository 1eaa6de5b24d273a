"""One case of a sweep: ``run_case``, the plain top-level function every executor runs."""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from .. import sections
from ..errors import QuadformError, SimulationError
from .table import entity_column
from .values import _one_line, _strict


def run_case(scenario: str, overrides: list[str], case: int, seed: int, mcap: str | None = None, solo: bool = False) -> dict:
    """Run one case; never raises. Returns a JSON-able dict (non-finite metrics as None).

    ``solo``: each follower of the scenario's formation runs on its own (``solo.py``).

    ``{"case", "seed", "status": "ok"|"failed", "error", "wall_s", "tables": {column: {entity:
    metrics}}, "metrics": {"t_end", "samples"}, "mcap"}``: ``tables`` holds, for each section
    with a ``table`` hook, its rows of this case; a failed run keeps the metrics of its partial
    result where there is one.
    """
    from ..scenario import run
    from .patch import load_case

    t0 = time.perf_counter()
    out: dict[str, Any] = {"case": case, "seed": seed, "status": "ok", "error": ""}
    summary: dict[str, Any] = {}
    sc = None
    try:
        sc = load_case(scenario, overrides)
        if solo:
            summary = _run_solo(scenario, overrides, sc, mcap, out)
        else:
            summary = run(sc, out=mcap).summary or {}
    except SimulationError as e:
        summary = getattr(getattr(e, "result", None), "summary", None) or {}
        out.update(status="failed", error=f"SimulationError: {_one_line(e)}")
    except QuadformError as e:
        out.update(status="failed", error=f"{type(e).__name__}: {_one_line(e)}")
    except Exception as e:  # a user's block or an FMU: recorded, never lost
        out.update(status="failed", error=f"{type(e).__name__}: {_one_line(e)}")
    if "summary_error" in summary and out["status"] == "ok":
        out.update(status="failed", error=f"summary failed: {summary['summary_error']}")
    try:
        out["tables"] = tables(sc.sections if sc is not None else None, summary)
    except Exception as e:  # a section's table hook that fails: recorded like a failed run
        out["tables"] = {}
        if out["status"] == "ok":
            out.update(status="failed", error=f"table failed: {type(e).__name__}: {_one_line(e)}")
    out["metrics"] = {k: summary[k] for k in ("t_end", "samples") if k in summary}
    out["mcap"] = mcap if mcap and (Path(mcap).exists() or solo) else None
    out["wall_s"] = round(time.perf_counter() - t0, 4)
    return _strict(out)


def _run_solo(scenario: str, overrides: list[str], full: Any, mcap: str | None, out: dict) -> dict[str, Any]:
    """The summary of one solo run per follower, merged: ``followers`` from each follower's own run;
    a follower's failure marks the case failed (its error prefixed with the follower's name)."""
    from ..scenario import parse_override, run
    from .patch import load_case
    from .solo import solo_layers

    merged: dict[str, Any] = {"followers": {}, "safety": {}, "t_end": 0.0, "samples": 0}
    errors = []
    for name, layer in solo_layers(full.sections.get("formation") or [], [parse_override(o) for o in overrides]):
        sc = load_case(scenario, layer)
        path = None if not mcap else str(Path(mcap).with_name(f"{Path(mcap).stem}_{name}.mcap"))
        try:
            s = run(sc, out=path).summary or {}
        except SimulationError as e:
            s = getattr(getattr(e, "result", None), "summary", None) or {}
            errors.append(f"{name}: SimulationError: {_one_line(e)}")
        for key in ("followers", "safety"):  # a section's per-follower parts
            merged[key].update(s.get(key) or {})
        merged["t_end"] = max(merged["t_end"], s.get("t_end") or 0.0)
        merged["samples"] += s.get("samples") or 0
        if "summary_error" in s:
            merged["summary_error"] = s["summary_error"]
    if errors:
        out.update(status="failed", error="; ".join(errors))
    return merged


def tables(loaded: dict[str, Any] | None, summary: dict[str, Any]) -> dict[str, dict[str, dict]]:
    """``{column: {entity: scalar metrics}}`` from each section's ``table`` hook (``loaded``:
    the scenario's loaded sections, None when it did not load)."""
    out: dict[str, dict[str, dict]] = {}
    for sec in sections.with_hook("table"):
        rows = sec.table(None if loaded is None else loaded.get(sec.key), summary) or {}
        out.setdefault(entity_column(sec), {}).update({str(name): _scalars(m) for name, m in rows.items()})
    return out


def _scalars(m: dict) -> dict:
    return {k: v for k, v in m.items()
            if isinstance(v, (int, float, bool, np.number, np.bool_)) or v is None or (k == "cause" and isinstance(v, str))}


def _failure(task: tuple, error: str) -> dict:
    return {"case": task[2], "seed": task[3], "status": "failed", "error": error, "tables": {}, "metrics": {},
            "mcap": None, "wall_s": None}

