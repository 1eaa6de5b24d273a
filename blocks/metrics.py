"""Formation metrics of a run (Section IV, Tables 1-2), the same for every controller.

The formation error is read from the *sensor's* ``e1`` output (unified error (12)), never from
the controller, so the proposed controller and a baseline (RB-SMC) are measured alike.

Definitions (the paper does not give them exactly; Section IV-A: "RMS values of the formation
error vector e1 ... for t >= 8 s"):

* ``rms_e1_ss`` = sqrt(mean over logged samples with t >= t_ss of ||e1||^2) (Euclidean norm of
  the 3-vector e1 = [e11, e12, e13], e12 and e13 in rad); ``rms_e1`` the same over the whole run.
* ``rms_tau`` = sqrt(mean over samples of ||tau||^2) [N*m].
* ``l_min``, ``l_max`` over logged samples; ``t_violation``: the first time l reached r_a or
  r_c, located inside its step by the sensor's zero-crossing functions (``quadform.events``;
  t_start if l(0) is outside already; None if never); ``safe``: r_a < l < r_c at every logged
  sample and no located violation between them.
* ``max_tilt_deg`` = max over samples of arccos(cos phi cos theta) in degrees.
* ``thrust_saturated_s`` = (number of logged samples with ``saturated`` = 1, the last sample
  excluded) x log interval: each sample stands for the interval that follows it.

Means are over logged samples, which are uniformly spaced (``log_every`` steps apart).
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np


def _rms_norm(a: np.ndarray) -> float:
    if a.shape[0] == 0:
        return float("nan")
    a = a.reshape(a.shape[0], -1)
    return float(np.sqrt(np.mean(np.sum(a * a, axis=1))))


def _first_violation(result: Any, f: dict, t: np.ndarray, l: np.ndarray) -> float | None:
    """The first located crossing of r_a or r_c by the sensor's distance (see the module docstring)."""
    if l.size and not (f["r_a"] < l[0] < f["r_c"]):
        return float(t[0])
    times = [e.t for e in getattr(result, "events", ()) if e.block == f["sensor"] and e.indicators]
    return float(min(times)) if times else None


def follower_summary(result: Any, f: dict, t_ss: float = 8.0) -> dict:
    """Metrics of one follower ``f`` (a dict as in ``formation_summary``)."""
    t = np.asarray(result.t)
    out: dict[str, Any] = {"t_end": float(t[-1]) if t.size else float("nan"), "n_ss": int(np.count_nonzero(t >= t_ss))}
    if f.get("sensor"):  # without one: no formation error, distance or safety
        e1 = np.asarray(result[f"{f['sensor']}.e1"])
        l = np.asarray(result[f"{f['sensor']}.l"])
        out = {
            "rms_e1_ss": _rms_norm(e1[t >= t_ss]),
            "rms_e1": _rms_norm(e1),
            "l_min": float(np.min(l)) if l.size else float("nan"),
            "l_max": float(np.max(l)) if l.size else float("nan"),
            "t_violation": _first_violation(result, f, t, l),
            "safe": bool(l.size and np.all((l > f["r_a"]) & (l < f["r_c"]))),
            **out,
        }
        out["safe"] = out["safe"] and out["t_violation"] is None
    if f.get("controller"):
        out["rms_tau"] = _rms_norm(np.asarray(result[f"{f['controller']}.tau"]))
    if f.get("plant"):
        q = np.asarray(result[f"{f['plant']}.q"])
        c = np.clip(np.cos(q[:, 0]) * np.cos(q[:, 1]), -1.0, 1.0)
        out["max_tilt_deg"] = float(np.degrees(np.max(np.arccos(c)))) if c.size else float("nan")
    if f.get("saturation"):
        sat = np.asarray(result[f"{f['saturation']}.saturated"])
        dt_log = median(np.diff(t)) if t.size > 1 else 0.0
        out["thrust_saturated_s"] = float(np.count_nonzero(sat[:-1] > 0.5) * dt_log)
    return out


def median(x: np.ndarray) -> float:
    """``float(np.median(x))`` of a 1-D float array, the same bits (the middle element, or the
    mean of the two middle ones as ``np.mean`` computes it: their sum halved), without the
    import of ``numpy.ma`` that ``np.median`` brings (~9 ms of every fresh process's summary,
    issue 14). NaN if ``x`` holds a NaN, as ``np.median``."""
    x = np.asarray(x, dtype=float).reshape(-1)
    n = x.size
    if n == 0 or np.isnan(x).any():
        return float("nan")
    lo, hi = np.partition(x, ((n - 1) // 2, n // 2))[[(n - 1) // 2, n // 2]]
    return float(lo) if n % 2 else float((lo + hi) / 2.0)


def formation_summary(result: Any, formation: Sequence[dict], t_ss: float = 8.0) -> dict:
    """``{"followers": {name: metrics}}`` for each follower of ``formation``.

    ``formation``: list of ``{"name": "R1", "sensor": path, "controller": path, "plant": path,
    "saturation": path, "r_a": 2.0, "r_c": 15.0}`` (block paths in ``result``; the signals read
    are ``<sensor>.e1``, ``<sensor>.l``, ``<controller>.tau``, ``<plant>.q``,
    ``<saturation>.saturated``). ``controller``, ``plant`` and ``saturation`` may be omitted.
    """
    return {"t_ss": t_ss, "followers": {f["name"]: follower_summary(result, f, t_ss) for f in formation}}
