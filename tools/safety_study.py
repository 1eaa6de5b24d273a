"""Regenerate the README's safety-study tables (issue 17) from the fair Monte Carlo sweeps.

Run the sweeps first (each: ``quadform sweep scenarios/<name>.yaml --out out/sweeps/<name>``,
names below), then ``python tools/safety_study.py [--sweeps out/sweeps] [--out FILE | --readme README.md]
[--plot PNG]``. It
reads each sweep's journal (``cases.jsonl``, so a sweep still running is read as far as it
got) and prints Markdown: safe fractions per design x controller with 95 % Wilson score
intervals, the unsafe follower runs by cause (``blocks/safety.py``) with their figures, and the
design-parameter trade-off (safe fraction against Table 1's steady-state error).
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from blocks.safety import CAUSES, wilson  # noqa: E402

DESIGNS = (  # (label, proposed-controller sweep, RB-SMC sweep)
    ("rest, l(0) in (2, 15) m, 1000 draws", "montecarlo_fair_main", ""),
    ("rest, l(0) in (2, 15) m", "montecarlo_fair", "montecarlo_fair_rbsmc"),
    ("leader's velocity, l(0) in (2, 15) m", "montecarlo_fair_moving", "montecarlo_fair_moving_rbsmc"),
    ("rest, l(0) in (4, 10) m", "montecarlo_fair_interior", "montecarlo_fair_interior_rbsmc"),
    ("leader's velocity, l(0) in (4, 10) m", "montecarlo_fair_interior_moving", "montecarlo_fair_interior_moving_rbsmc"),
)
GAINS = (("montecarlo_fair_gains", "montecarlo_fair_gains_paper"), ("montecarlo_fair_lambda", "montecarlo_fair_lambda_paper"),
         ("montecarlo_fair_pick", ""))  # the pick checked on fresh draws (its Table 1 runs: the files above)
#: the paper's values of the settings a gains sweep may leave out
DEFAULTS = (1.5, 3, 3, 2, 100, 3, "off")
FOLLOWERS = ("R1", "R2")
BEGIN, END = "<!-- tools/safety_study.py: begin -->", "<!-- tools/safety_study.py: end -->"
FLAGS = ("thrust_saturated", "tilt_saturated", "guard", "network_filter")


def journal(root: Path, name: str) -> list[dict]:
    """The journal entries of sweep ``name`` (the last entry of each case), [] if it has not run."""
    path = root / name / "cases.jsonl"
    if not path.exists():
        return []
    entries: dict[int, dict] = {}
    for line in path.read_text().splitlines():
        try:
            e = json.loads(line)
        except json.JSONDecodeError:
            continue
        entries[e["case"]] = e
    return [entries[k] for k in sorted(entries)]


def variant(e: dict, rbsmc: bool = False) -> str:
    if rbsmc:
        return "RB-SMC"
    v = e.get("varied") or {}
    law = "literal" if v.get("f*.ctrl.guards") == "none" else "guarded"
    return law + (" + governor" if v.get("f*.ctrl.thrust_governor") == "scale" else "")


def rows(e: dict) -> dict[str, dict]:
    return (e.get("tables") or {}).get("follower") or {}


def pct(k: int, n: int) -> str:
    lo, hi = wilson(k, n)
    return f"{k}/{n} = {100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]" if n else "-"


def group(entries: list[dict], rbsmc: bool) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for e in entries:
        if rows(e):
            out.setdefault(variant(e, rbsmc), []).append(e)
    return out


def safe_table(root: Path) -> list[str]:
    lines = ["| design | controller | n | R1 safe | R2 safe | both safe | unsafe follower runs forced | safe but 'forced' (must be 0) |",
             "|---|---|---:|---|---|---|---:|---:|"]
    for label, prop, rb in DESIGNS:
        for name, is_rb in ((prop, False), (rb, True)):
            for var, es in group(journal(root, name), is_rb).items():
                n = len(es)
                k = {f: sum(bool(rows(e).get(f, {}).get("safe")) for e in es) for f in FOLLOWERS}
                both = sum(all(rows(e).get(f, {}).get("safe") for f in FOLLOWERS) for e in es)
                unsafe = [m for e in es for m in rows(e).values() if not m.get("safe")]
                forced = sum(m.get("cause") == "forced" for m in unsafe)
                wrong = sum(bool(m.get("safe") and m.get("flag_forced")) for e in es for m in rows(e).values())
                lines.append(f"| {label} | {var} | {n} | {pct(k['R1'], n)} | {pct(k['R2'], n)} | {pct(both, n)} | "
                             f"{forced}/{len(unsafe)} | {wrong} |")
    return lines


def _med(xs: list) -> str:
    xs = [x for x in xs if isinstance(x, (int, float))]
    return f"{statistics.median(xs):.3g}" if xs else "-"


def _max(xs: list) -> str:
    xs = [x for x in xs if isinstance(x, (int, float))]
    return f"{max(xs):.3g}" if xs else "-"


def cause_table(root: Path) -> list[str]:
    head = " | ".join(CAUSES)
    lines = [f"| design | controller | unsafe follower runs | {head} | F_peak / F_M median (max) | s above F_M median (safe runs) | "
             "peak tilt deg median | peak speed m/s median | flags: thrust / tilt / guard / net-filter | the same flags in the safe runs |",
             "|---|---|---:|" + "---:|" * len(CAUSES) + "---|---:|---:|---:|---|---|"]
    for label, prop, rb in DESIGNS:
        for name, is_rb in ((prop, False), (rb, True)):
            for var, es in group(journal(root, name), is_rb).items():
                unsafe = [m for e in es for m in rows(e).values() if not m.get("safe")]
                if not unsafe:
                    continue
                c = Counter(m.get("cause") for m in unsafe)
                ratio = [m["F_peak"] / m["F_max"] for m in unsafe if isinstance(m.get("F_peak"), (int, float)) and m.get("F_max")]
                safe = [m for e in es for m in rows(e).values() if m.get("safe")]
                flags, safe_flags = (f"{' / '.join(str(sum(bool(m.get(f'flag_{f}')) for m in ms)) for f in FLAGS)} of {len(ms)}"
                                     for ms in (unsafe, safe))
                lines.append(f"| {label} | {var} | {len(unsafe)} | " + " | ".join(str(c.get(k, 0)) for k in CAUSES)
                             + f" | {_med(ratio)} ({_max(ratio)}) | {_med([m.get('thrust_high_s') for m in unsafe])} "
                             f"({_med([m.get('thrust_high_s') for m in safe])}) | "
                             f"{_med([m.get('tilt_peak_deg') for m in unsafe])} | {_med([m.get('speed_peak') for m in unsafe])} | {flags} | "
                             f"{safe_flags} |")
    return lines


SETTING_KEYS = ("f*.ctrl.Lambda1", "f*.ctrl.k1_bar", "f*.ctrl.k2", "f*.ctrl.k3", "f*.ctrl.gamma1", "f*.ctrl.Gamma1",
                "f*.ctrl.thrust_governor")


def _setting(e: dict) -> tuple:
    v = e.get("varied") or {}
    return tuple(v.get(k, d) for k, d in zip(SETTING_KEYS, DEFAULTS))


def _label(s: tuple) -> str:
    lam, k1, k2, k3, g, G, gov = s
    return f"Lambda1 {lam:g}, (k1,k2,k3) ({k1:g},{k2:g},{k3:g}), gamma {g:g}, Gamma {G:g}" + (", governor" if gov == "scale" else "")


def gains_table(root: Path, name: str, _paper: str = "") -> list[str]:
    mc = journal(root, name)
    paper = {_setting(e): rows(e) for _, pn in GAINS for e in journal(root, pn)}  # every paper-start run, by setting
    by: dict[tuple, list[dict]] = {}
    for e in mc:
        if rows(e):
            by.setdefault(_setting(e), []).append(e)
    lines = ["| setting | n | R1 safe | R2 safe | both safe | Table 1 rms_e1_ss R1 / R2 (paper start) | "
             "mean rms_e1_ss of the safe Monte Carlo runs |", "|---|---:|---|---|---|---|---:|"]
    best = None
    if not by:
        return []
    ref = {_setting(e): rows(e) for e in journal(root, GAINS[0][1])}.get(DEFAULTS, {})  # the paper's setting, Table 1
    paper_err = max((ref.get(f, {}).get("rms_e1_ss") or 0.0) for f in FOLLOWERS) if ref else 0.0
    for s, es in by.items():
        n = len(es)
        k = {f: sum(bool(rows(e).get(f, {}).get("safe")) for e in es) for f in FOLLOWERS}
        both = sum(all(rows(e).get(f, {}).get("safe") for f in FOLLOWERS) for e in es)
        p = paper.get(s, {})
        t1 = " / ".join(f"{p[f]['rms_e1_ss']:.4f}" + ("" if p[f].get("safe") else " (unsafe)")
                        if isinstance(p.get(f, {}).get("rms_e1_ss"), (int, float)) else "-" for f in FOLLOWERS)
        ss = [m["rms_e1_ss"] for e in es for m in rows(e).values() if m.get("safe") and isinstance(m.get("rms_e1_ss"), (int, float))]
        lines.append(f"| {_label(s)} | {n} | {pct(k['R1'], n)} | {pct(k['R2'], n)} | {pct(both, n)} | {t1} | "
                     f"{statistics.mean(ss):.4f} |" if ss else f"| {_label(s)} | {n} | {pct(k['R1'], n)} | {pct(k['R2'], n)} | "
                     f"{pct(both, n)} | {t1} | - |")
        err = max((p.get(f, {}).get("rms_e1_ss") or 1e9) for f in FOLLOWERS)
        t1_ok = all(p.get(f, {}).get("safe") for f in FOLLOWERS) and err <= paper_err
        score = (wilson(both, n)[0], -err)
        if t1_ok and (best is None or score > best[0]):
            best = (score, s, both, n)
    if best:
        lines += ["", f"Pick (rule: the largest lower 95 % bound of the both-safe fraction among the settings whose "
                      f"paper-start run is safe with a Table 1 error no larger than the paper's setting's, "
                      f"{paper_err:.4f}; ties to the smaller error): **{_label(best[1])}** "
                      f"({pct(best[2], best[3])} both safe)."]
    return lines


def plot_causes(root: Path, path: Path) -> None:
    """Stacked bars: the unsafe follower runs of each design x controller by cause (share of all follower runs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    bars = []
    for label, prop, rb in DESIGNS:
        for name, is_rb in ((prop, False), (rb, True)):
            for var, es in group(journal(root, name), is_rb).items():
                ms = [m for e in es for m in rows(e).values()]
                c = Counter(m.get("cause") for m in ms if not m.get("safe"))
                bars.append((f"{label}\n{var}", [c.get(k, 0) / len(ms) for k in CAUSES]))
    if not bars:
        return
    fig, ax = plt.subplots(figsize=(8, 0.45 * len(bars) + 1.5))
    left = [0.0] * len(bars)
    for i, cause in enumerate(CAUSES):
        w = [b[1][i] for b in bars]
        ax.barh(range(len(bars)), w, left=left, label=cause)
        left = [x + y for x, y in zip(left, w)]
    ax.set_yticks(range(len(bars)), [b[0] for b in bars], fontsize=7)
    ax.invert_yaxis()
    ax.set_xlabel("share of follower runs that are unsafe, by cause")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps", default="out/sweeps", help="directory holding one output directory per sweep")
    ap.add_argument("--out", help="write the Markdown here (default: stdout)")
    ap.add_argument("--readme", metavar="MD", help="replace the tables between the safety-study markers of MD (README.md)")
    ap.add_argument("--plot", metavar="PNG", help="also draw the unsafe follower runs by cause into PNG")
    a = ap.parse_args(argv)
    root = Path(a.sweeps)
    text = "\n".join(["**Safe fractions** (95 % Wilson score intervals)", "", *safe_table(root), "",
                      "**Unsafe follower runs by cause** (blocks/safety.py; figures up to the first violation)", "",
                      *cause_table(root), ""]
                     + [line for name, paper in GAINS for line in [f"**Design parameters: {name}** (guarded law, design rest, "
                                                                   "the same draws)", "", *gains_table(root, name, paper), ""]])
    if a.plot:
        plot_causes(root, Path(a.plot))
    if a.readme:
        path = Path(a.readme)
        doc = path.read_text()
        i, j = doc.find(BEGIN), doc.find(END)
        if i < 0 or j < i:
            print(f"error: {path}: no {BEGIN} ... {END} block to replace", file=sys.stderr)
            return 2
        path.write_text(doc[:i + len(BEGIN)] + "\n" + text + doc[j:])
    elif a.out:
        Path(a.out).write_text(text)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
