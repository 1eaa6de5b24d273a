"""Drawing a scenario's block diagram (SVG/PNG/PDF) with matplotlib.

Leaf blocks are laid out in columns by their depth along the signal flow (feedback edges,
i.e. those into blocks without direct feedthrough, do not push a block to the right), one
colour per top-level subsystem, with every connection drawn from output port to input port.
"""
from __future__ import annotations

from pathlib import Path

from .ports import Port
from .scenario import Scenario


def _columns(sc: Scenario) -> dict[str, int]:
    """Column of each block: longest path from the sources along the signal flow, where the
    edges that close a cycle (found by a depth-first search from the sources) are ignored."""
    built = sc.built
    succ: dict[str, set[str]] = {p: set() for p, _ in built.blocks}
    for dst, src in built.drivers.items():
        succ[src.rsplit(".", 1)[0]].add(dst.rsplit(".", 1)[0])
    has_input = {dst.rsplit(".", 1)[0] for dst in built.drivers}
    roots = [p for p, _ in built.blocks if p not in has_input] + [p for p, _ in built.blocks]
    forward: dict[str, set[str]] = {p: set() for p in succ}
    state: dict[str, int] = {}

    def dfs(n: str) -> None:
        state[n] = 1
        for m in sorted(succ[n]):
            if state.get(m) == 1:
                continue  # back edge: feedback
            forward[n].add(m)
            if m not in state:
                dfs(m)
        state[n] = 2

    for r in roots:
        if r not in state:
            dfs(r)
    depth = {p: 0 for p in succ}
    for _ in range(len(succ)):  # longest path in the DAG of forward edges
        changed = False
        for n, ms in forward.items():
            for m in ms:
                if depth[m] < depth[n] + 1:
                    depth[m] = depth[n] + 1
                    changed = True
        if not changed:
            break
    return depth


def _kind(q: Port) -> str:
    """`` (integer)``, `` (enumeration Mode)``: a port's value kind unless real (quadform.ports)."""
    return "" if q.kind in ("real", "any") else f" ({q.kind_text()})"


def draw(sc: Scenario, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    built = sc.built
    col = _columns(sc)
    rows: dict[int, list[str]] = {}
    for path, _ in built.blocks:
        rows.setdefault(col[path], []).append(path)
    for c in rows:
        rows[c].sort()
    box_w, gap_x, port_h = 3.2, 2.6, 0.32
    geom: dict[str, tuple[float, float, float]] = {}  # path -> x, y_top, height
    height_max = 0.0
    for c, paths in rows.items():
        y = 0.0
        for path in paths:
            b = built.block(path)
            h = max(len(b.inputs), len(b.outputs), 1) * port_h + 0.7
            geom[path] = (c * (box_w + gap_x), -y, h)
            y += h + 0.6
        height_max = max(height_max, y)
    groups = sorted({p.split(".")[0] for p in geom if "." in p})
    cmap = plt.get_cmap("tab20")
    colour = {g: cmap(i % 20) for i, g in enumerate(groups)}
    width = (max(rows) + 1) * (box_w + gap_x)
    fig, ax = plt.subplots(figsize=(max(6.0, width * 0.9), max(4.0, height_max * 0.75)))
    port_xy: dict[str, tuple[float, float]] = {}
    for path, (x, ytop, h) in geom.items():
        b = built.block(path)
        face = colour.get(path.split(".")[0], (0.92, 0.92, 0.92, 1.0)) if "." in path else (0.92, 0.92, 0.92, 1.0)
        ax.add_patch(FancyBboxPatch((x, ytop - h), box_w, h, boxstyle="round,pad=0.02", fc=face, ec="black", lw=1.0, alpha=0.9))
        label = getattr(b, "type_label", b.type_name or type(b).__name__)
        ax.text(x + box_w / 2, ytop - 0.25, f"{path}\n[{label}]", ha="center", va="top", fontsize=7, weight="bold")
        for i, q in enumerate(b.inputs):
            yy = ytop - 0.75 - i * port_h
            ax.text(x + 0.05, yy, q.name + _kind(q), ha="left", va="center", fontsize=6)
            port_xy[f"in:{path}.{q.name}"] = (x, yy)
        for i, q in enumerate(b.outputs):
            yy = ytop - 0.75 - i * port_h
            ax.text(x + box_w - 0.05, yy, f"{q.name}{_kind(q)} [{q.unit}]", ha="right", va="center", fontsize=6)
            port_xy[f"out:{path}.{q.name}"] = (x + box_w, yy)
    for dst, src in built.drivers.items():
        (x0, y0), (x1, y1) = port_xy[f"out:{src}"], port_xy[f"in:{dst}"]
        back = x1 <= x0
        ax.annotate("", xy=(x1, y1), xytext=(x0, y0),
                    arrowprops=dict(arrowstyle="->", lw=0.6, color="tab:red" if back else "tab:blue", alpha=0.7,
                                    connectionstyle="arc3,rad=0.25" if back else "arc3,rad=0.0"))
    ax.set_xlim(-1, width)
    ax.set_ylim(-height_max - 1, 1.5)
    ax.set_title(f"{sc.name}: {len(built.blocks)} blocks, {len(built.drivers)} connections (red: feedback)", fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
