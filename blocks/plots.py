"""The formation's figure for ``quadform replay --plot``: distances to the leader with r_a, r_c."""
from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from quadform.mcaplog.plot import save
from quadform.result import Result

from .links import link_ends


def plot_formation(result: Result, formation: list[Any], path: str) -> str | None:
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
    return save(fig, path)


def formation_plots(result: Result, formation: list[Any], outdir: str) -> list[str]:
    """``formation_distances.png`` in ``outdir`` when the formation has a link with both ends logged."""
    p = plot_formation(result, formation, os.path.join(outdir, "formation_distances.png"))
    return [p] if p else []
