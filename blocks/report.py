"""``quadform report``: Section IV of the paper reproduced — Figs. 3-7, Tables 1-2, literal run.

Runs ``scenarios/paper_iv_a.yaml`` (Figs. 3-6), its three Table 1 gain sets, the literal
controller (``guards=none``), ``scenarios/paper_iv_b.yaml`` (Fig. 7, Table 2 at default gains)
and the paper's "same errors" protocol: one RB-SMC gain per follower (the attitude stiffness
``k_att`` with the switching term off, see tools/rbsmc_gains.md) is tuned by bisection until the
RB-SMC's steady-state formation error equals the proposed controller's, then control efforts
are compared. Writes PNG figures, ``table1.{md,csv}``, ``table2.{md,csv}`` and ``report.md``
(with the paper's numbers beside ours) into ``--out``: ``make_report(out_dir)``, which the
``report`` verb calls.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

from quadform.errors import QuadformError, SimulationError
from quadform.result import Result

from .resources import scenario_file

TABLE1_GAINS = [(3, 3, 2), (5, 5, 5), (7, 7, 7)]
TABLE1_PAPER = {(3, 3, 2): (0.0431, 0.0472), (5, 5, 5): (0.026, 0.0287), (7, 7, 7): (0.0186, 0.0206)}
TABLE2_PAPER = {"proposed": {"e_R1": 0.68, "e_R2": 0.71, "u_R1": 1.75, "u_R2": 2.02},
                "rbsmc": {"e_R1": 0.68, "e_R2": 0.71, "u_R1": 19.33, "u_R2": 15.35}}
MATCH_GAIN = "k_att"
MATCH_FIXED = ["eta_att=0"]
MATCH_RANGE = (1.0, 400.0)
# an RB-SMC whose attitude switching term is nearly a sign function (boundary layer 1e-3):
# torque RMS ~ ||J * eta_att|| from chattering (tools/rbsmc_gains.md)
CHATTER = {"boundary_att": 0.001, "eta_att": 100.0}


# -- running ---------------------------------------------------------------------------
def _run(source: Any, overrides: list[str]) -> tuple[Result | None, str | None]:
    from quadform.scenario import run

    try:
        return run(source, overrides), None
    except SimulationError as e:
        return getattr(e, "result", None), str(e)


def subset(scenario: Path, keep: set[str]) -> dict:
    """The scenario document (its layers merged) with only the top-level blocks in ``keep``
    (and their wiring and formation links)."""
    from quadform.layering import format_resolved, load_layers
    from quadform.shipped import find_scenario

    doc = yaml.safe_load(format_resolved(load_layers(scenario, find_scenario), with_origins=False))
    doc["blocks"] = {k: v for k, v in doc["blocks"].items() if k in keep}
    conns = []
    for c in doc.get("connections", []):
        src, _, dst = c.partition("->")
        targets = [d.strip() for d in dst.split(",") if d.strip().split(".")[0] in keep]
        if src.strip().split(".")[0] in keep and targets:
            conns.append(f"{src.strip()} -> {', '.join(targets)}")
    doc["connections"] = conns
    doc["formation"] = [f for f in doc.get("formation", []) if f["plant"].split(".")[0] in keep]
    return doc


def match_gain(doc: dict, block: str, follower: str, target: float, base: list[str],
               lo: float = MATCH_RANGE[0], hi: float = MATCH_RANGE[1], iters: int = 12,
               log: Callable[[str], None] = print) -> dict:
    """Bisect ``block.k_att`` (log scale) until the follower's ``rms_e1_ss`` equals ``target``.

    The RB-SMC steady-state error decreases monotonically with k_att (tools/rbsmc_gains.md).
    Returns the gain, the reached metrics and whether the target lies inside the range.
    """
    def metrics(k: float) -> dict:
        res, err = _run(doc, [*base, *(f"{block}.{s}" for s in MATCH_FIXED), f"{block}.{MATCH_GAIN}={k}"])
        if err or res is None:
            return {"rms_e1_ss": math.inf, "error": err}
        return res.summary["followers"][follower]

    m_lo, m_hi = metrics(lo), metrics(hi)
    log(f"  match {block}.{MATCH_GAIN}: e({lo:g}) = {m_lo['rms_e1_ss']:.4f}, e({hi:g}) = {m_hi['rms_e1_ss']:.4f}, target {target:.4f}")
    if not (m_hi["rms_e1_ss"] <= target <= m_lo["rms_e1_ss"]):
        best_k, best = (hi, m_hi) if m_hi["rms_e1_ss"] > target else (lo, m_lo)
        return {"gain": best_k, "metrics": best, "reached": False}
    a, b = math.log(lo), math.log(hi)
    best_k, best = hi, m_hi
    for _ in range(iters):
        mid = 0.5 * (a + b)
        m = metrics(math.exp(mid))
        if abs(m["rms_e1_ss"] - target) < abs(best["rms_e1_ss"] - target):
            best_k, best = math.exp(mid), m
        if m["rms_e1_ss"] > target:
            a = mid
        else:
            b = mid
    return {"gain": best_k, "metrics": best, "reached": True}


# -- figures ---------------------------------------------------------------------------
def _fig(nrows: int, ncols: int, size: tuple[float, float]):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


def _followers(res: Result) -> list[dict]:
    return [f for f in res.meta.get("formation", [])]


def _param(res: Result, path: str, name: str) -> float:
    return float(res.meta["params"][path][name])


def fig_trajectories(res: Result, ax3d, followers: list[dict], title: str) -> None:
    leader = followers[0]["leader"]
    p = res[f"{leader}.p"]
    ax3d.plot(p[:, 0], p[:, 1], p[:, 2], "k-", lw=1.5, label="leader")
    for f in followers:
        q = res[f"{f['plant']}.p"]
        ax3d.plot(q[:, 0], q[:, 1], q[:, 2], lw=1.0, label=f["name"])
        ax3d.scatter(*q[0], marker="o", s=12)
    ax3d.set_xlabel("x [m]"), ax3d.set_ylabel("y [m]"), ax3d.set_zlabel("z [m]")
    ax3d.set_title(title, fontsize=9)
    ax3d.legend(fontsize=7)


def figures_iv_a(res: Result, out: Path) -> list[Path]:
    """Figs. 3-6 of Section IV-A."""
    fs = _followers(res)
    t = res.t
    paths = []
    fig, axes = _fig(2, 2, (11, 8))
    axes[0, 0].remove()
    ax3d = fig.add_subplot(2, 2, 1, projection="3d")
    fig_trajectories(res, ax3d, fs, "(a) trajectories")
    titles = ["(b) distance error l_d - l [m]", "(c) incidence error alpha_d - alpha [rad]", "(d) bearing error beta_d - beta [rad]"]
    for k, ax in enumerate([axes[0, 1], axes[1, 0], axes[1, 1]]):
        for f in fs:
            if k == 0:
                y = _param(res, f["sensor"], "l_d") - res[f"{f['sensor']}.l"]
            else:
                y = res[f"{f['sensor']}.e1"][:, k]
            ax.plot(t, y, label=f["name"])
        ax.set_title(titles[k], fontsize=9), ax.set_xlabel("t [s]"), ax.grid(alpha=0.3), ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(_save(fig, out / "fig3_trajectory_errors.png"))

    fig, axes = _fig(1, len(fs), (5 * len(fs), 3.5))
    for ax, f in zip(axes[0], fs):
        ax.plot(t, res[f"{f['sensor']}.l"], label="l")
        ax.axhline(f["r_a"], color="r", ls="--", label="r_a")
        ax.axhline(f["r_c"], color="m", ls="--", label="r_c")
        ax.set_title(f"relative distance, {f['name']}", fontsize=9), ax.set_xlabel("t [s]"), ax.set_ylabel("m")
        ax.grid(alpha=0.3), ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(_save(fig, out / "fig4_relative_distance.png"))

    fig, axes = _fig(1, len(fs), (5 * len(fs), 3.5))
    for ax, f in zip(axes[0], fs):
        q = np.degrees(res[f"{f['plant']}.q"])
        for i, name in enumerate(("phi", "theta", "psi")):
            ax.plot(t, q[:, i], label=name)
        ax.set_title(f"Euler angles, {f['name']} [deg]", fontsize=9), ax.set_xlabel("t [s]"), ax.grid(alpha=0.3), ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(_save(fig, out / "fig5_euler_angles.png"))

    paths.append(_save(_inputs_figure(res, fs, "control inputs"), out / "fig6_control_inputs.png"))
    return paths


def _inputs_figure(res: Result, fs: list[dict], title: str):
    t = res.t
    fig, axes = _fig(2, len(fs), (5 * len(fs), 6))
    for j, f in enumerate(fs):
        ax = axes[0, j]
        ax.plot(t, res[f"{f['controller']}.F"], lw=0.8, label="F (command)")
        if f.get("saturation"):
            ax.plot(t, res[f"{f['saturation']}.u"], lw=1.2, label="u(F)")
        ax.set_title(f"{title}: thrust, {f['name']} [N]", fontsize=9), ax.grid(alpha=0.3), ax.legend(fontsize=7)
        ax = axes[1, j]
        tau = res[f"{f['controller']}.tau"]
        for i in range(3):
            ax.plot(t, tau[:, i], lw=0.8, label=f"tau{i + 1}")
        ax.set_title(f"torques, {f['name']} [N*m]", fontsize=9), ax.set_xlabel("t [s]"), ax.grid(alpha=0.3), ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def figure_iv_b(res: Result, out: Path) -> Path:
    """Fig. 7: trajectories and control inputs, proposed vs RB-SMC."""
    fs = _followers(res)
    prop = [f for f in fs if "rbsmc" not in f["name"]]
    smc = [f for f in fs if "rbsmc" in f["name"]]
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 13))
    for k, (group, title) in enumerate(((prop, "(a) proposed"), (smc, "(b) RB-SMC"))):
        fig_trajectories(res, fig.add_subplot(4, 2, k + 1, projection="3d"), group, title)
    t = res.t
    letters = iter("cdef")
    for row, (fp, fsm) in enumerate(zip(prop, smc)):
        for col, (f, name) in enumerate(((fp, "proposed"), (fsm, "RB-SMC"))):
            ax = fig.add_subplot(4, 2, 3 + 2 * row + col)
            tau = res[f"{f['controller']}.tau"]
            for i in range(3):
                ax.plot(t, tau[:, i], lw=0.7, label=f"tau{i + 1}")
            ax.set_title(f"({next(letters)}) torques of follower {row + 1}, {name} [N*m]", fontsize=9)
            ax.grid(alpha=0.3), ax.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, out / "fig7_comparison.png")


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


# -- tables ----------------------------------------------------------------------------
def _write_table(out: Path, stem: str, header: list[str], rows: list[list[Any]]) -> str:
    with open(out / f"{stem}.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)
    md = "| " + " | ".join(header) + " |\n|" + "---|" * len(header) + "\n"
    md += "".join("| " + " | ".join(fmt(v) for v in r) + " |\n" for r in rows)
    (out / f"{stem}.md").write_text(md)
    return md


def make_report(out_dir: str | Path, quick: bool = False, match: bool = True,
                progress: Callable[[str], None] | None = print) -> dict:
    """Run everything and write the report into ``out_dir``; returns the numbers.

    ``quick``: 6 s runs (t_ss = 4 s), not the paper's horizon; ``match``: the same-errors tuning
    of the RB-SMC gain; ``progress``: called with each progress line (None: quiet).
    """
    out = Path(out_dir)
    log: Callable[[str], None] = progress or (lambda s: None)
    out.mkdir(parents=True, exist_ok=True)
    base = ["time.stop=6", "summary.t_ss=4"] if quick else []
    numbers: dict[str, Any] = {"quick": quick}
    a_path, b_path = scenario_file("paper_iv_a.yaml"), scenario_file("paper_iv_b.yaml")

    log("Section IV-A (default controller) ...")
    res_a, err = _run(a_path, base)
    if res_a is None or err:
        raise QuadformError(f"report: Section IV-A failed: {err}")
    figs = figures_iv_a(res_a, out)
    numbers["iv_a"] = res_a.summary["followers"]
    numbers["guards"] = res_a.summary["guards"]

    log("Table 1 ...")
    rows = []
    for gains in TABLE1_GAINS:
        ov = [f"f*.ctrl.k1_bar={gains[0]}", f"f*.ctrl.k2={gains[1]}", f"f*.ctrl.k3={gains[2]}"]
        res, err = (res_a, None) if gains == (3, 3, 2) else _run(a_path, base + ov)
        m = res.summary["followers"] if res is not None and not err else None
        r1 = m["R1"]["rms_e1_ss"] if m else float("nan")
        r2 = m["R2"]["rms_e1_ss"] if m else float("nan")
        safe = bool(m and m["R1"]["safe"] and m["R2"]["safe"])
        rows.append([f"k1={gains[0]}, k2={gains[1]}, k3={gains[2]}", TABLE1_PAPER[gains][0], r1, TABLE1_PAPER[gains][1], r2, safe, err or ""])
    numbers["table1"] = rows
    t1 = _write_table(out, "table1", ["design parameters", "paper R1", "ours R1", "paper R2", "ours R2", "safe", "error"], rows)

    log("Literal controller (guards=none) in IV-A ...")
    res_l, err_l = _run(a_path, base + ["f*.ctrl.guards=none"])
    numbers["literal"] = {"error": err_l, "t_end": float(res_l.t[-1]) if res_l is not None and res_l.t.size else None,
                          "followers": res_l.summary.get("followers") if res_l is not None else None}

    log("Section IV-B (proposed and RB-SMC at default gains) ...")
    res_b, err = _run(b_path, base)
    if res_b is None or err:
        raise QuadformError(f"report: Section IV-B failed: {err}")
    figs.append(figure_iv_b(res_b, out))
    fb = res_b.summary["followers"]
    numbers["iv_b"] = fb
    rows2 = []
    for key, label in (("rms_e1", "formation errors (RMS e1, whole run)"), ("rms_e1_ss", "formation errors (RMS e1, t >= t_ss)"),
                       ("rms_tau", "control inputs (RMS ||tau||, N*m)")):
        for n in ("R1", "R2"):
            paper = TABLE2_PAPER["proposed"][("u_" if key == "rms_tau" else "e_") + n] if key != "rms_e1_ss" else ""
            paper_s = TABLE2_PAPER["rbsmc"][("u_" if key == "rms_tau" else "e_") + n] if key != "rms_e1_ss" else ""
            rows2.append([f"{label} of {n}", paper, fb[n][key], paper_s, fb[f"{n}_rbsmc"][key], "default gains"])

    if match:
        log("Same-errors protocol: tuning the RB-SMC attitude gain per follower ...")
        numbers["match"] = {}
        for n, blk in (("R1", "s1"), ("R2", "s2")):
            doc = subset(b_path, {"leader", blk})
            target = fb[n]["rms_e1_ss"]
            mres = match_gain(doc, f"{blk}.ctrl", f"{n}_rbsmc", target, base, log=log)
            numbers["match"][n] = mres
            mm = mres["metrics"]
            note = f"{blk}.ctrl.{MATCH_GAIN}={mres['gain']:.3g}, eta_att=0" + ("" if mres["reached"] else " (target not reachable in range)")
            rows2.append([f"matched: formation errors (RMS e1, t >= t_ss) of {n}", "", target, "", mm["rms_e1_ss"], note])
            rows2.append([f"matched: formation errors (RMS e1, whole run) of {n}", TABLE2_PAPER['proposed']['e_' + n], fb[n]["rms_e1"], TABLE2_PAPER['rbsmc']['e_' + n], mm.get("rms_e1", float("nan")), note])
            rows2.append([f"matched: control inputs (RMS ||tau||) of {n}", TABLE2_PAPER['proposed']['u_' + n], fb[n]["rms_tau"], TABLE2_PAPER['rbsmc']['u_' + n], mm.get("rms_tau", float("nan")), note])
        log("RB-SMC with a sharp switching term (what the paper's torque figures suggest) ...")
        for n, blk in (("R1", "s1"), ("R2", "s2")):
            ov = [f"{blk}.ctrl.boundary_att={CHATTER['boundary_att']}", f"{blk}.ctrl.eta_att={CHATTER['eta_att']}"]
            res_c, err_c = _run(subset(b_path, {"leader", blk}), base + ov)
            mc = res_c.summary["followers"][f"{n}_rbsmc"] if res_c is not None and not err_c else {}
            note = f"{blk}.ctrl.boundary_att={CHATTER['boundary_att']}, eta_att={CHATTER['eta_att']} (near-sign switching)"
            rows2.append([f"sharp SMC: formation errors (RMS e1, t >= t_ss) of {n}", "", fb[n]["rms_e1_ss"], "", mc.get("rms_e1_ss", float("nan")), note])
            rows2.append([f"sharp SMC: control inputs (RMS ||tau||) of {n}", TABLE2_PAPER['proposed']['u_' + n], fb[n]["rms_tau"], TABLE2_PAPER['rbsmc']['u_' + n], mc.get("rms_tau", float("nan")), note])
    numbers["table2"] = rows2
    t2 = _write_table(out, "table2", ["quantity", "paper proposed", "ours proposed", "paper RB-SMC", "ours RB-SMC", "RB-SMC gains"], rows2)

    lit = numbers["literal"]
    lit_line = f"failed: {lit['error']}" if lit["error"] else "completed"
    md = ["# quadform report: Section IV of the paper", "",
          f"{'Quick run (6 s, t_ss = 4 s): not the paper horizon.' if quick else 'Full horizon (20 s, t_ss = 8 s).'}", "",
          "## Table 1 (RMS of e1 at steady state)", "", t1,
          "## Table 2 (proposed vs RB-SMC)", "", t2,
          "## The literal controller (guards=none) in Section IV-A", "", lit_line, "",
          "## Guards of the default run", "", "```", json.dumps(numbers["guards"], indent=1), "```", "",
          "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figs]
    (out / "report.md").write_text("\n".join(md) + "\n")
    (out / "report.json").write_text(json.dumps(numbers, indent=1, default=str) + "\n")
    log(f"wrote {out / 'report.md'}")
    return numbers
