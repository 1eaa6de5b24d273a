"""The results of a sweep: the journal and the table.

Files in the output directory: ``cases.jsonl`` (journal, one JSON line per finished case,
appended as it finishes -- what ``--resume`` reads), the table ``results.csv`` and
``results.jsonl`` (also ``results.parquet`` if pyarrow is installed), sorted by case, one row
per case and per entity of a section's ``table`` hook (``quadform.plugins.Section``), columns
``case, seed, <varied keys>, <entity columns>, <metrics>, status, error, wall_s, overrides``
(non-finite metrics are empty/null; a case without entities gives one row with the entity
columns empty and the run's ``t_end``, ``samples``), and ``sweep.json`` (what ran, timings).
"""
from __future__ import annotations

import csv
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from .. import sections

HEAD = ("case", "seed")
TAIL = ("status", "error", "wall_s", "overrides")
#: the engine's own metrics, after the sections' ``metric_order``
ENGINE_METRICS = ("t_end", "samples")
JOURNAL, TABLE_CSV, TABLE_JSONL, TABLE_PARQUET, MANIFEST = "cases.jsonl", "results.csv", "results.jsonl", "results.parquet", "sweep.json"


def entity_column(section: Any) -> str:
    """The column that names a section's sweep rows: its ``column``, else its key."""
    return getattr(section, "column", None) or section.key


def entity_columns() -> list[str]:
    """The entity columns of the registered sections with a ``table`` hook."""
    return list(dict.fromkeys(entity_column(s) for s in sections.with_hook("table")))


def metric_order() -> tuple[str, ...]:
    """Preferred order of the metric columns: the sections' ``metric_order``, then the engine's."""
    order = [m for s in sections.with_hook("metric_order") for m in s.metric_order]
    return tuple(dict.fromkeys([*order, *ENGINE_METRICS]))


def table_rows(entry: dict, varied_keys: Sequence[str]) -> list[dict]:
    """The table rows (one per entity of the sections' tables, or one) of one journal entry."""
    head = {"case": entry["case"], "seed": entry["seed"], **{k: entry.get("varied", {}).get(k) for k in varied_keys}}
    tail = {"status": entry["status"], "error": entry.get("error", ""), "wall_s": entry.get("wall_s"),
            "overrides": entry.get("overrides", [])}
    rows = [{**head, column: name, **m, **tail}
            for column, entities in (entry.get("tables") or {}).items() for name, m in entities.items()]
    if rows:
        return rows
    return [{**head, **{c: "" for c in entity_columns()}, **(entry.get("metrics") or {}), **tail}]


def columns(rows: Sequence[dict]) -> list[str]:
    """Column order: case, seed, varied keys, entity columns, metrics (``metric_order`` first), status, ... ."""
    seen = list(dict.fromkeys(k for r in rows for k in r))
    entities = entity_columns()
    fixed = {*HEAD, *entities, *TAIL}
    varied = [k for k in seen if "." in k and k not in fixed]
    metrics = [k for k in seen if k not in fixed and k not in varied]
    order = metric_order()
    metrics.sort(key=lambda k: (order.index(k) if k in order else len(order), seen.index(k)))
    return [*HEAD, *varied, *entities, *metrics, *TAIL]


def write_table(rows: Sequence[dict], out_dir: Path) -> list[Path]:
    """Write results.csv, results.jsonl (and results.parquet with pyarrow); atomic replaces."""
    cols = columns(rows)
    paths = [out_dir / TABLE_CSV, out_dir / TABLE_JSONL]
    _atomic(paths[0], lambda f: _write_csv(f, rows, cols))
    _atomic(paths[1], lambda f: f.writelines(json.dumps({c: r.get(c) for c in cols}, allow_nan=False) + "\n" for r in rows))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return paths
    try:
        text = [c for c in cols if c == "overrides" or ("." in c and not all(_is_number(r.get(c)) for r in rows))]
        flat = [{c: _cell(r.get(c)) if c in text else r.get(c) for c in cols} for r in rows]
        pq.write_table(pa.Table.from_pylist(flat), str(out_dir / TABLE_PARQUET))
        paths.append(out_dir / TABLE_PARQUET)
    except Exception as e:  # mixed column types: the CSV/JSONL tables are complete anyway
        print(f"note: results.parquet not written ({type(e).__name__}: {e})", file=sys.stderr)
    return paths


def _is_number(v: Any) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, float):
        return repr(v)
    return json.dumps(v)


def _write_csv(f: Any, rows: Sequence[dict], cols: list[str]) -> None:
    w = csv.writer(f, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])


def _atomic(path: Path, write: Callable[[Any], None]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8", newline="") as f:
        write(f)
    os.replace(tmp, path)


def read_table(path: str | Path) -> list[dict]:
    """Rows of a results.jsonl table (or of DIR/results.jsonl)."""
    p = Path(path)
    if p.is_dir():
        p = p / TABLE_JSONL
    with p.open(encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def read_journal(path: Path) -> dict[int, dict]:
    """Journal entries by case (the last entry of a case wins; a torn last line is ignored)."""
    out: dict[int, dict] = {}
    if not path.exists():
        return out
    with path.open(encoding="utf-8") as f:
        for line in f:
            try:
                e = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line being written when the sweep was stopped
            if isinstance(e, dict) and isinstance(e.get("case"), int):
                out[e["case"]] = e
    return out

