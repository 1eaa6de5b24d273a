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


def run_case(scenario: str, overrides: list[str], case: int, seed: int, mcap: str | None = None) -> dict:
    """Run one case; never raises. Returns a JSON-able dict (non-finite metrics as None).

    ``{"case", "seed", "status": "ok"|"failed", "error", "wall_s", "tables": {column: {entity:
    metrics}}, "metrics": {"t_end", "samples"}, "mcap"}``: ``tables`` holds, for each section
    with a ``table`` hook, its rows of this case; a failed run keeps the metrics of its partial
    result where there is one.
    """
    from ..scenario import load_scenario, run

    t0 = time.perf_counter()
    out: dict[str, Any] = {"case": case, "seed": seed, "status": "ok", "error": ""}
    summary: dict[str, Any] = {}
    sc = None
    try:
        sc = load_scenario(scenario, overrides)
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
    out["mcap"] = mcap if mcap and Path(mcap).exists() else None
    out["wall_s"] = round(time.perf_counter() - t0, 4)
    return _strict(out)


def tables(loaded: dict[str, Any] | None, summary: dict[str, Any]) -> dict[str, dict[str, dict]]:
    """``{column: {entity: scalar metrics}}`` from each section's ``table`` hook (``loaded``:
    the scenario's loaded sections, None when it did not load)."""
    out: dict[str, dict[str, dict]] = {}
    for sec in sections.with_hook("table"):
        rows = sec.table(None if loaded is None else loaded.get(sec.key), summary) or {}
        out.setdefault(entity_column(sec), {}).update({str(name): _scalars(m) for name, m in rows.items()})
    return out


def _scalars(m: dict) -> dict:
    return {k: v for k, v in m.items() if isinstance(v, (int, float, bool, np.number, np.bool_)) or v is None}


def _failure(task: tuple, error: str) -> dict:
    return {"case": task[2], "seed": task[3], "status": "failed", "error": error, "tables": {}, "metrics": {},
            "mcap": None, "wall_s": None}

