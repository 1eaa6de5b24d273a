"""The paper's scenario sections (entry points ``quadform.sections``): ``formation:`` and ``summary:``.

``formation:`` lists the leader-follower links of a scenario::

    formation:
      - {name: R1, leader: leader, plant: f1.plant, sensor: f1.sensor, controller: f1.ctrl,
         saturation: f1.sat}          # r_a, r_c: optional, default the sensor's parameters

It is written into the run's metadata as ``meta["formation"]`` (the MCAP formation topics and
the Foxglove scene read it), gives the summary ``followers`` (``metrics.formation_summary``),
one line per follower in ``quadform run`` and one row per follower in sweep tables.
``summary: {t_ss: 8}`` is the start [s] of the steady state of ``rms_e1_ss``.

The sections follow ``quadform.plugins.Section``; ``formation_of(sc)`` and ``t_ss_of(sc)`` are
the loaded values of a ``quadform.scenario.Scenario``.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from quadform.errors import show

FORMATION_KEYS = ("name", "leader", "plant", "sensor", "controller", "saturation", "r_a", "r_c")
SUMMARY_KEYS = ("t_ss",)
#: the outputs the summary reads from the blocks an entry names (``metrics.follower_summary``)
ROLE_OUTPUTS = {"sensor": ("e1", "l"), "controller": ("tau",), "plant": ("q",), "saturation": ("saturated",)}
T_SS = 8.0  # s, Section IV-A: "for t >= 8 s"
_NUMBER = {"anyOf": [{"type": "number"}, {"type": "string", "description": "arithmetic such as pi/3"}]}


def formation_of(sc: Any) -> list[dict]:
    """The formation links of a loaded scenario (``[]`` without a ``formation:`` key)."""
    return sc.sections.get(FORMATION.key) or []


def t_ss_of(sc: Any) -> float:
    """The steady-state start of a loaded scenario's summary [s]."""
    return (sc.sections.get(SUMMARY.key) or {}).get("t_ss", T_SS)


def _nums(r: dict, *keys: str) -> bool:
    return all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool) for k in keys)


def _margins(r: dict) -> tuple[float | None, float | None]:
    """(l_min - r_a, r_c - l_max) of a sweep row, None where a number is missing."""
    return (r["l_min"] - r["r_a"] if _nums(r, "l_min", "r_a") else None,
            r["r_c"] - r["l_max"] if _nums(r, "l_max", "r_c") else None)


def _f(x: Any) -> str:
    return "-" if x is None else f"{float(x):.4g}"


def _check_roles(entry: dict, node: dict, loc: Any, built: Any) -> None:
    """Each block an entry names has the outputs its role is read for (else a located error)."""
    for role, needs in ROLE_OUTPUTS.items():
        path = entry.get(role)
        if not path:
            continue
        block = built.block(path)
        have = {q.name for q in block.outputs}
        missing = [n for n in needs if n not in have]
        if missing:
            raise loc.err(f"formation.{role}: block {path!r} ({type(block).__name__}) has no output {missing[0]!r}; "
                          f"a follower's {role} must output {' and '.join(needs)} (read by the summary)", node, role)


def _causes(loaded: list[dict], result: Any, scenario: Any, followers: dict) -> dict[str, dict]:
    """``{name: cause record}`` of each follower (``safety.follower_safety``; ``cause``: safe or
    why not), the summary's ``safety``; sweep rows merge it into the follower's metrics."""
    from .safety import classify, follower_safety

    out = {}
    for entry in loaded:
        m = followers.get(entry["name"])
        if m is None or not entry.get("sensor") or not entry.get("leader"):
            continue
        rec = follower_safety(result, entry, scenario, m.get("t_violation"), m.get("failed", ""))
        rec["cause"] = classify({**m, **rec})
        out[entry["name"]] = rec
    return out


class FormationSection:
    """``formation:``: validated against the diagram, summarized per follower."""

    key = "formation"
    schema: dict = {
        "type": "array",
        "description": "leader-follower links: the followers' metrics, MCAP formation topics, Foxglove scene",
        "items": {
            "type": "object", "additionalProperties": False, "required": ["name", "leader", "plant"],
            "properties": {**{k: {"type": "string"} for k in FORMATION_KEYS[:6]}, "r_a": _NUMBER, "r_c": _NUMBER},
        },
    }
    column = "follower"
    metric_order = ("rms_e1_ss", "rms_e1", "l_min", "l_max", "safe", "rms_tau", "max_tilt_deg", "thrust_saturated_s",
                    "r_a", "r_c", "t_end", "n_ss", "samples")

    # -- the scenario ----------------------------------------------------------------------
    def load(self, value: Any, loc: Any, built: Any) -> list[dict]:
        entries = value or []
        if not isinstance(entries, list):
            raise loc.err("'formation' must be a list of {name, leader, plant, sensor, ...}")
        known = {p for p, _ in built.blocks}
        groups = {p.rsplit(".", 1)[0] for p in known if "." in p}
        out = []
        for i, e in enumerate(entries):
            if not isinstance(e, dict):
                raise loc.err("formation entries must be mappings", entries, i)
            for k in e:
                if k not in FORMATION_KEYS:
                    raise loc.err(f"formation: unknown key {k!r}; expected one of: {', '.join(FORMATION_KEYS)}", e, k)
            for k in ("name", "leader", "plant"):
                if k not in e:
                    raise loc.err(f"formation entry {i + 1}: missing {k!r}", e)
            entry = {}
            for k, v in e.items():
                if k in ("r_a", "r_c"):
                    entry[k] = loc.number(v, e, k, f"formation.{k}", positive=True)
                    continue
                if not isinstance(v, str):
                    raise loc.err(f"formation.{k}: expected a string, got {show(v)}", e, k)
                if k != "name" and v not in known:
                    hint = "" if v not in groups else " (that is a subsystem; name the block inside it)"
                    raise loc.err(f"formation.{k}: no block {v!r}{hint}", e, k)
                entry[k] = v
            _check_roles(entry, e, loc, built)
            sensor = entry.get("sensor")
            if sensor:
                sp = built.block(sensor).p
                for k in ("r_a", "r_c"):
                    if k not in entry and hasattr(sp, k):
                        entry[k] = float(getattr(sp, k))
            out.append(entry)
        return out

    def meta(self, loaded: list[dict]) -> dict:
        return {"formation": loaded}

    def summarize(self, loaded: list[dict], result: Any, scenario: Any) -> dict:
        if not loaded:
            return {}
        from .metrics import formation_summary

        out = formation_summary(result, loaded, t_ss=t_ss_of(scenario))
        # A run stopped by one of a follower's own blocks (its sensor or controller finding
        # l outside (r_a, r_c), its attitude lost, a non-finite state) did not keep
        # r_a < l < r_c "for all t": that follower is not safe, whatever the logged samples say.
        err = result.error
        failed_at = getattr(err, "block", None) or ""
        for entry in loaded:
            own = [entry.get(k) for k in ("sensor", "controller", "plant", "saturation") if entry.get(k)]
            if failed_at and any(failed_at == b or failed_at.startswith(b + ".") for b in own):
                out["followers"][entry["name"]]["safe"] = False
                out["followers"][entry["name"]]["failed"] = str(err)
        out["safety"] = _causes(loaded, result, scenario, out["followers"])
        return out

    def summary_lines(self, summary: dict) -> list[str]:
        followers = summary.get("followers") or {}
        if not followers:
            return []
        nan = float("nan")
        lines = [f"  {'follower':<10} {'rms_e1_ss':>10} {'rms_e1':>8} {'l_min':>7} {'l_max':>7} {'safe':>5} {'rms_tau':>8} {'tilt°':>6} {'sat s':>6}"]
        for name, m in followers.items():
            lines.append(f"  {name:<10} {m.get('rms_e1_ss', nan):>10.4f} {m.get('rms_e1', nan):>8.4f} "
                         f"{m.get('l_min', nan):>7.3f} {m.get('l_max', nan):>7.3f} {str(m.get('safe', '-')):>5} "
                         f"{m.get('rms_tau', nan):>8.4f} {m.get('max_tilt_deg', nan):>6.1f} {m.get('thrust_saturated_s', nan):>6.3f}")
        return lines

    # -- sweeps ----------------------------------------------------------------------------
    def table(self, loaded: list[dict] | None, summary: dict) -> dict[str, dict[str, Any]]:
        """Per follower: its summary metrics, its cause record (``safety``) and the r_a, r_c it was measured against."""
        limits = {f["name"]: {k: f[k] for k in ("r_a", "r_c") if k in f} for f in loaded or []}
        causes = summary.get("safety") or {}
        return {name: {**m, **causes.get(name, {}), **limits.get(name, {})} for name, m in (summary.get("followers") or {}).items()}

    def sweep_counts(self, rows: Sequence[dict]) -> list[str]:
        unsafe = {r["case"] for r in rows if r.get("safe") is False}
        return [f"{len(unsafe)} unsafe (a follower with l <= r_a or l >= r_c at a logged sample)"]

    def sweep_aggregate(self, rows: Sequence[dict]) -> dict[str, str]:
        rms = [r["rms_e1_ss"] for r in rows if isinstance(r.get("rms_e1_ss"), (int, float))]
        lo = [m for r in rows if (m := _margins(r)[0]) is not None]
        hi = [m for r in rows if (m := _margins(r)[1]) is not None]
        return {"rms_e1_ss mean": _f(np.mean(rms) if rms else None), "rms_e1_ss max": _f(max(rms) if rms else None),
                "min l-r_a": _f(min(lo) if lo else None), "min r_c-l": _f(min(hi) if hi else None),
                "unsafe": str(sum(r.get("safe") is False for r in rows))}

    def sweep_notes(self, rows: Sequence[dict]) -> list[str]:
        margins = [(m, r["case"], r.get("follower")) for r in rows for m in _margins(r) if m is not None]
        if not margins:
            return []
        m, case, follower = min(margins)
        return [f"smallest safety margin: {m:.4g} m (case {case}, follower {follower})"]

    def sweep_plot(self, rows: Sequence[dict], out_dir: str | Path, group_by: Sequence[str]) -> Path | None:
        """rms_e1_ss per group (parameter value), or for random sweeps a histogram of the safety
        margins l_min - r_a and r_c - l_max; None if the rows have neither."""
        from quadform.sweep.report import figure, plot_groups

        has_rms = any(isinstance(r.get("rms_e1_ss"), (int, float)) for r in rows)
        lo = [m for r in rows if (m := _margins(r)[0]) is not None]
        hi = [m for r in rows if (m := _margins(r)[1]) is not None]
        if group_by and has_rms:
            fig, ax = figure()
            plot_groups(ax, rows, group_by, "rms_e1_ss", self.column)
            ax.set_ylabel("RMS of e1 at steady state (rms_e1_ss)")
            path = Path(out_dir) / "sweep_rms_e1_ss.png"
        elif lo or hi:
            fig, ax = figure()
            bins = min(50, max(5, int(math.sqrt(max(len(lo), len(hi))))))
            ax.hist(lo, bins=bins, alpha=0.6, label="l_min - r_a (collision margin)")
            ax.hist(hi, bins=bins, alpha=0.6, label="r_c - l_max (range margin)")
            ax.axvline(0.0, color="k", lw=1)
            ax.set_xlabel("safety margin [m] (< 0: unsafe)")
            ax.set_ylabel("runs x followers")
            ax.legend()
            path = Path(out_dir) / "sweep_margins.png"
        else:
            return None
        fig.tight_layout()
        fig.savefig(path)
        return path


class SummarySection:
    """``summary: {t_ss: 8}``: the settings of the formation summary."""

    key = "summary"
    schema: dict = {
        "type": "object", "additionalProperties": False,
        "properties": {"t_ss": {**_NUMBER, "description": "start of the steady state for rms_e1_ss (s)"}},
    }

    def load(self, value: Any, loc: Any, built: Any) -> dict:
        summary = {} if value is None else value
        if not isinstance(summary, dict):
            raise loc.err("'summary' must be a mapping")
        for k in summary:
            if k not in SUMMARY_KEYS:
                raise loc.err(f"summary: unknown key {k!r}; expected one of: {', '.join(SUMMARY_KEYS)}", summary, k)
        if "t_ss" not in summary:
            return {"t_ss": T_SS}
        return {"t_ss": loc.number(summary["t_ss"], summary, "t_ss", "summary.t_ss")}


FORMATION = FormationSection()
SUMMARY = SummarySection()
