"""Figures of a result (from a run or from a log): 3D trajectories, every signal group, and
the figures of the scene decorations (``cast.Decoration.plots``).

Uses matplotlib's object API with the Agg canvas, so it never touches pyplot's global state
or needs a display.
"""
from __future__ import annotations

import os
import re
from typing import Any, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..result import Result
from .cast import bind_scene

_COMPONENTS = {3: ("x", "y", "z")}


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", name).strip("_") or "signal"


def save(fig: Figure, path: str) -> str:
    """Write a matplotlib ``Figure`` as a PNG without pyplot (the decorations' figures too)."""
    FigureCanvasAgg(fig)
    try:
        fig.savefig(path, dpi=110, metadata={"Software": None})
    except OSError as e:  # name the figure (disk full, ...)
        raise OSError(e.errno, e.strerror or str(e), path) from None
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
    return save(fig, path)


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
    return save(fig, path)


def plot_result(result: Result, outdir: str | os.PathLike[str], decorators: Sequence[Any] | None = None) -> list[str]:
    """Write PNG figures of ``result`` into ``outdir``; returns their paths.

    ``trajectories_3d.png`` (every position output ``p`` [m]), the decorations' figures (of
    ``decorators``, default the registered ones) and ``signals_<block>.png`` for every block.
    """
    outdir = os.fspath(outdir)
    os.makedirs(outdir, exist_ok=True)
    out = []
    p = plot_trajectories(result, os.path.join(outdir, "trajectories_3d.png"))
    if p:
        out.append(p)
    for d in bind_scene(result.signals, result.meta, decorators).decorations:
        if d.plots is not None:
            out += d.plots(result, outdir)
    if result.t.size:
        for block in dict.fromkeys(s.block for s in result.signals):
            out.append(plot_block(result, block, os.path.join(outdir, f"signals_{_safe(block)}.png")))
    return out
