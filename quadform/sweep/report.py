"""The report of a sweep: figures aggregated per group (parameter values) and entity, and a plot.

The engine gives the counts of cases, ok and failed runs, the runs per group and entity, and
the first failures; the registered sections add the rest (``sweep_counts``,
``sweep_aggregate``, ``sweep_notes``, ``sweep_plot`` of ``quadform.plugins.Section``).
``figure`` and ``plot_groups`` are for a section's plot.
"""
from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import sections
from .table import columns, entity_columns, read_table
from .values import format_value


def sweep_report(table: Sequence[dict] | str | Path, group_by: Sequence[str] | None = None) -> str:
    """Aggregated figures of a sweep table: cases, ok and failed runs; per group (parameter
    values) and entity the runs and the sections' aggregates; the first failures.

    ``group_by``: the keys to group by (default: varied-key columns -- names with a dot -- whose
    values are scalars taking at most 20 distinct values).
    """
    rows = read_table(table) if isinstance(table, (str, Path)) else list(table)
    if not rows:
        return "sweep: empty table"
    keys = list(group_by) if group_by is not None else _discrete_keys(rows)
    cases = {r["case"] for r in rows}
    failed = {r["case"] for r in rows if r.get("status") != "ok"}
    counts = [c for s in sections.with_hook("sweep_counts") for c in s.sweep_counts(rows)]
    lines = [", ".join([f"sweep: {len(cases)} cases", f"{len(cases) - len(failed)} ok", f"{len(failed)} failed", *counts])]
    entities = entity_columns()
    aggregates = sections.with_hook("sweep_aggregate")
    body: list[list[str]] = []
    headers: list[str] = []
    for label, group in _groups(rows, keys):
        for entity in dict.fromkeys(_entity(r, entities) for r in group):
            mine = [r for r in group if _entity(r, entities) == entity]
            figures = {k: v for s in aggregates for k, v in s.sweep_aggregate(mine).items()}
            headers = headers or list(figures)
            body.append([label, entity or "-", str(len(mine)), *(figures.get(h, "-") for h in headers),
                         str(sum(r.get("status") != "ok" for r in mine))])
    lines += _align([["group", "/".join(entities) or "entity", "runs", *headers, "failed"], *body])
    lines += [n for s in sections.with_hook("sweep_notes") for n in s.sweep_notes(rows)]
    errors = {r["case"]: r.get("error") for r in rows if r.get("status") != "ok"}
    for case, error in list(errors.items())[:5]:
        lines.append(f"failed case {case}: {error}")
    if len(failed) > 5:
        lines.append(f"... and {len(failed) - 5} more failed cases")
    return "\n".join(lines)


def _entity(row: dict, entities: Sequence[str]) -> str:
    return next((str(row[c]) for c in entities if row.get(c)), "")


def _discrete_keys(rows: Sequence[dict]) -> list[str]:
    keys = [k for k in columns(rows) if "." in k]
    return [k for k in keys if all(not isinstance(r.get(k), (list, dict)) for r in rows)
            and len({json.dumps(r.get(k)) for r in rows}) <= 20]


def _groups(rows: Sequence[dict], keys: Sequence[str]) -> list[tuple[str, list[dict]]]:
    if not keys:
        return [("all", list(rows))]
    groups: dict[str, list[dict]] = {}
    for r in rows:
        label = ", ".join(f"{k}={format_value(r.get(k))}" for k in keys)
        groups.setdefault(label, []).append(r)
    return list(groups.items())


def _align(table: list[list[str]]) -> list[str]:
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return ["  " + "  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))) for row in table]


def write_sweep_plot(table: Sequence[dict] | str | Path, out_dir: str | Path, group_by: Sequence[str] | None = None) -> Path | None:
    """A PNG of the sweep in ``out_dir`` from the first section whose ``sweep_plot`` makes one;
    returns its path, or None if nothing to plot."""
    rows = read_table(table) if isinstance(table, (str, Path)) else list(table)
    keys = list(group_by) if group_by is not None else _discrete_keys(rows)
    for s in sections.with_hook("sweep_plot"):
        path = s.sweep_plot(rows, out_dir, keys)
        if path is not None:
            return Path(path)
    return None


def figure() -> tuple[Any, Any]:
    """A (figure, axes) pair for a sweep plot, drawn off-screen (Agg); save with ``fig.savefig``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4.5), dpi=110)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def plot_groups(ax: Any, rows: Sequence[dict], keys: Sequence[str], metric: str, column: str) -> None:
    """``metric`` per group of ``keys`` (x: the first key's value, or the group's index), one
    line (the mean) per entity of ``column`` and a dot per run."""
    groups = _groups(rows, keys)
    first = [g[0].get(keys[0]) for _, g in groups]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in first) and len(set(first)) == len(first)
    xs = [float(v) for v in first if v is not None] if numeric else [float(i) for i in range(len(groups))]
    for entity in dict.fromkeys(r.get(column, "") for r in rows):
        ys = [[r[metric] for r in g if r.get(column, "") == entity and isinstance(r.get(metric), (int, float))]
              for _, g in groups]
        mean = [float(np.mean(y)) if y else np.nan for y in ys]
        ax.plot(xs, mean, "o-", label=entity or "run")
        for x, y in zip(xs, ys):
            ax.plot([x] * len(y), y, ".", color="0.6")
    if numeric:
        ax.set_xlabel(keys[0] if len(keys) == 1 else f"{keys[0]} (with {', '.join(keys[1:])})")
    else:
        ticks = ["\n".join(format_value(g[0].get(k)) for k in keys) for _, g in groups]
        ax.set_xticks(xs, ticks, fontsize=7)
        ax.set_xlabel(" / ".join(keys), fontsize=8)
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    ax.legend()
