"""Figures of a result (from a run or from a log): 3D trajectories and every signal group.

Uses matplotlib's object API with the Agg canvas, so it never touches pyplot's global state
or needs a display.
"""
from __future__ import annotations

import math
import os
import re
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..result import Result
from .scene import link_ends

_COMPONENTS = {3: ("x", "y", "z")}


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_") or "signal"


def _save(fig: Figure, path: str) -> str:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110, metadata={"Software": None})
    return path


def _positions(result: Result) -> list[str]:
    """Signals that are positions: 3-vector outputs named p in metres."""
    return [s.path for s in result.signals if s.port.name == "p" and s.port.shape == (3,) and s.port.unit == "m"]


def plot_trajectories(result: Result, path: str) -> str | None:
    paths = _positions(result)
    if not paths or result.t.size == 0:
        return None
    fig = Figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    for p in paths:
        xyz = result[p]
        (line,) = ax.plot(xyz[:, 0], xyz[:, 1], xyz[:, 2], label=p.rsplit(".", 1)[0])
        ax.scatter(*xyz[0], color=line.get_color(), marker="o", s=18)
        ax.scatter(*xyz[-1], color=line.get_color(), marker="^", s=30)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("trajectories (o start, ^ end)")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


def plot_block(result: Result, block: str, path: str) -> str:
    sigs = [s for s in result.signals if s.block == block]
    fig = Figure(figsize=(8.0, 1.0 + 2.0 * len(sigs)))
    axes = fig.subplots(len(sigs), 1, sharex=True, squeeze=False)[:, 0]
    for ax, s in zip(axes, sigs):
        y = result[s.path]
        if y.ndim == 1:
            ax.plot(result.t, y, label=s.port.name)
        else:
            names = _COMPONENTS.get(y.shape[1], tuple(f"[{i}]" for i in range(y.shape[1])))
            for i in range(y.shape[1]):
                ax.plot(result.t, y[:, i], label=f"{s.port.name}.{names[i]}" if y.shape[1] == 3 else f"{s.port.name}{names[i]}")
        ax.set_ylabel(f"{s.port.name} [{s.port.unit or '1'}]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=7, ncol=min(4, 1 if y.ndim == 1 else y.shape[1]))
    axes[0].set_title(block)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


def plot_formation(result: Result, formation: list[dict[str, Any]], path: str) -> str | None:
    """Distance leader-follower of each formation link with its r_a and r_c."""
    links = []
    for f in formation:
        if isinstance(f, dict):
            fol, lead, _ = link_ends(f)
            if f"{fol}.p" in result and f"{lead}.p" in result:
                links.append((f, fol, lead))
    if not links or result.t.size == 0:
        return None
    fig = Figure(figsize=(8.0, 4.5))
    ax = fig.add_subplot()
    for i, (f, fol, lead) in enumerate(links):
        d = np.linalg.norm(result[f"{fol}.p"] - result[f"{lead}.p"], axis=1)
        (line,) = ax.plot(result.t, d, label=str(f.get("name") or f"F{i + 1}"))
        for key, style in (("r_a", "--"), ("r_c", ":")):
            r = f.get(key)
            if isinstance(r, (int, float)) and math.isfinite(r):
                ax.axhline(r, color=line.get_color(), linestyle=style, linewidth=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("distance to leader [m]")
    ax.set_title("formation distances (-- r_a, : r_c)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_result(result: Result, outdir: str | os.PathLike[str]) -> list[str]:
    """Write PNG figures of ``result`` into ``outdir``; returns their paths.

    ``trajectories_3d.png`` (every position output ``p`` [m]), ``formation_distances.png``
    (when ``result.meta["formation"]`` is given) and ``signals_<block>.png`` for every block.
    """
    outdir = os.fspath(outdir)
    os.makedirs(outdir, exist_ok=True)
    out = []
    p = plot_trajectories(result, os.path.join(outdir, "trajectories_3d.png"))
    if p:
        out.append(p)
    p = plot_formation(result, list(result.meta.get("formation") or []), os.path.join(outdir, "formation_distances.png"))
    if p:
        out.append(p)
    if result.t.size:
        for block in dict.fromkeys(s.block for s in result.signals):
            out.append(plot_block(result, block, os.path.join(outdir, f"signals_{_safe(block)}.png")))
    return out
