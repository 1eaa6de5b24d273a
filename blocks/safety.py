"""Why a follower's run is unsafe: the cause record of the fair safety study (issue 17).

**Physically forced** (``forced``, ``forced_margin``). The follower obeys (1),
m p'' = u b3 - m g e3 + d, with 0 <= u <= F_M (the lower bound F_m dropped), a body axis b3
tilted at most ``tilt_max`` from the vertical (90 deg: the domain |phi|, |theta| < 90 deg of
(8); cos(phi) cos(theta) > 0 means b3_z > 0) and |d| <= D. So p'' lies in the cylinder
S = {|a_h| <= (F_M sin(tilt_max) + D)/m, -g - D/m <= a_z <= F_M/m - g + D/m}. Whatever the
history a(s) in S (rotational dynamics ignored: the attitude may jump), p(t) - p0 - v0 t =
int_0^t (t - s) a(s) ds lies in (t^2/2) S (S is convex), so the follower is in the cylinder
Cyl(t) = p0 + v0 t + (t^2/2) S. If for some t in [0, t_stop] the distance from the leader's
p_i(t) to Cyl(t) is >= r_c, then l(t) >= r_c for *every* admissible thrust and tilt history:
the violation is forced. Likewise if the farthest point of Cyl(t) is within r_a of p_i(t)
(collision forced). ``forced_margin`` = max over t of (dist(p_i(t), Cyl(t)) - r_c): > 0 is a
proof that no controller could have kept r_a < l < r_c; <= 0 only says this bound does not
prove it. D is the sum of the norms of the amplitudes (offsets, bounds) of the follower's force
disturbance blocks (``disturbance`` blocks with unit N beside the plant).

**Cause of an unsafe run** (``cause``), from the logged signals up to the first violation
t_v (the end of the run if none), in this order (the first that holds):

1. ``forced`` -- the bound above proves the violation unavoidable.
2. ``thrust_saturated`` -- the saturation (3) clipped the thrust at F_M for >= ``MIN_S`` before t_v.
3. ``tilt_saturated`` -- the attitude left the domain of (8) (run stopped: attitude lost), or
   the controller's tilt guard acted for >= ``MIN_S`` before t_v.
4. ``guard`` -- another guard of the controller (zeta3 floor, accel bound, rate limit, thrust governor) acted
   for >= ``MIN_S`` before t_v.
5. ``network_filter`` -- the torque of network 3 (tau0 - tau, with tau0 = -k3 s3 - Upsilon2^T s2
   from the logged outputs) peaked above ``NET_SHARE`` of the peak |tau|, or the command
   filter 2 lagged (|eta2 - eta_bar2|, eta_bar2 = q' - s3) by more than ``FILTER_LAG`` rad/s.
6. ``law`` -- none of these: the actuators were within their bounds and no guard, network or
   filter stood out; the law itself let l leave (r_a, r_c).

Every flag is recorded on its own as well (``flag_*``), so overlaps can be counted.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .metrics import median

#: a saturation or guard counts as a cause when it acted at least this long before t_v [s]
MIN_S = 0.05
#: network 3's torque counts as a cause above this share of the peak |tau|
NET_SHARE = 0.25
#: command filter 2 counts as a cause when |eta2 - eta_bar2| exceeds this [rad/s]
FILTER_LAG = 1.0
#: time step of the forced-violation check [s]
DT_CHECK = 0.01
CAUSES = ("forced", "thrust_saturated", "tilt_saturated", "guard", "network_filter", "law")


def reach_margins(t: np.ndarray, p_leader: np.ndarray, p0: Any, v0: Any, *, m: float, g: float, F_max: float,
                  D: float, r_a: float, r_c: float, tilt_max_deg: float = 90.0) -> tuple[float, float, float]:
    """(forced_margin, t_forced, collision_margin) of the reachable cylinder (module docstring).

    ``forced_margin`` = max_t dist(p_leader(t), Cyl(t)) - r_c (> 0: leaving the range is forced,
    first at ``t_forced``); ``collision_margin`` = r_a - min_t maxdist(p_leader(t), Cyl(t))
    (> 0: a collision is forced). ``p_leader``: (n, 3) at the times ``t`` (from 0).
    """
    t = np.asarray(t, dtype=float)
    pl = np.asarray(p_leader, dtype=float).reshape(-1, 3)
    p0, v0 = np.asarray(p0, dtype=float), np.asarray(v0, dtype=float)
    h = 0.5 * t * t
    H = (F_max * math.sin(math.radians(tilt_max_deg)) + D) / m * h  # horizontal radius
    zlo = p0[2] + v0[2] * t + (-g - D / m) * h
    zhi = p0[2] + v0[2] * t + (F_max / m - g + D / m) * h
    cx, cy = p0[0] + v0[0] * t, p0[1] + v0[1] * t
    dh = np.hypot(pl[:, 0] - cx, pl[:, 1] - cy)
    zl = pl[:, 2]
    near_h = np.maximum(dh - H, 0.0)
    near_z = np.maximum(np.maximum(zlo - zl, zl - zhi), 0.0)
    dist = np.hypot(near_h, near_z)
    far = np.hypot(dh + H, np.maximum(np.abs(zl - zlo), np.abs(zl - zhi)))
    out = dist - r_c
    k = int(np.argmax(out))
    return float(out[k]), float(t[k]), float(r_a - np.min(far))


def _block(scenario: Any, path: str | None) -> Any:
    return scenario.built.block(path) if path else None


def _disturbance_bound(scenario: Any, plant: str) -> float:
    """Sum of the norms of the force disturbances beside ``plant`` (blocks of type disturbance, unit N)."""
    parent = plant.rsplit(".", 1)[0] + "." if "." in plant else ""
    D = 0.0
    for path, b in scenario.built.blocks:
        if getattr(b, "type_name", "") != "disturbance" or not path.startswith(parent) or path.count(".") != plant.count("."):
            continue
        p = b.p
        if p.unit != "N":
            continue
        if p.kind == "sinusoid":
            D += float(np.linalg.norm(p.amplitude)) + float(np.linalg.norm(p.offset))
        elif p.kind == "constant":
            D += float(np.linalg.norm(p.offset))
        else:
            D += float(p.bound) + float(np.linalg.norm(p.offset))
    return D


def leader_track(scenario: Any, entry: dict, result: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """(t - t_start, leader position) every ``DT_CHECK`` over [t_start, t_stop]: from the run's
    log where it holds the leader's position at those times (the same values: the engines are
    bit-identical), the leader block's ``output`` for the rest (a run that stopped early)."""
    leader = _block(scenario, entry["leader"])
    opt = scenario.options
    t0, t1 = float(opt.t_start), float(opt.t_stop)
    t = np.arange(0.0, t1 - t0 + DT_CHECK / 2, DT_CHECK)
    pl = np.full((t.size, 3), np.nan)
    logged = _sig(result, f"{entry['leader']}.{leader.outputs[0].name}") if result is not None else None
    if logged is not None and logged.ndim == 2 and logged.shape[1] == 3 and len(result.t):
        tr = np.asarray(result.t, dtype=float)
        i = np.minimum(np.searchsorted(tr, t0 + t - 1e-9), tr.size - 1)
        hit = np.abs(tr[i] - (t0 + t)) < 1e-9
        pl[hit] = logged[i[hit]]
    todo = np.flatnonzero(np.isnan(pl[:, 0]))
    kern = leader.kernel() if todo.size and not leader.inputs else None
    if kern is not None and kern.output is not None and not kern.fused:
        full = _kernel_track(leader, kern, t0, t)
        pl[todo] = full[todo]
    for k in np.flatnonzero(np.isnan(pl[:, 0])):
        pl[k] = np.asarray(leader.output(t0 + t[k], None, (), leader.p)[0], dtype=float)
    return t, pl


#: the leaders' tracks computed by their kernels, by (kernel, parameters, state, grid): a sweep's
#: cases share the leader, and a run that stops early would otherwise pay ~2000 Python calls of
#: the kernel per follower in its summary (~13 ms, a third of such a case)
_TRACKS: dict[tuple, np.ndarray] = {}


def _key(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return (v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, (tuple, list)):
        return tuple(_key(e) for e in v)
    return (type(v).__name__, repr(v))


def _kernel_track(leader: Any, kern: Any, t0: float, t: np.ndarray) -> np.ndarray:
    """The leader's position at t0 + t from its own kernel, called directly (what ``output``
    calls, without its wrapper); NaN where the kernel fails. Cached (``_TRACKS``)."""
    x = np.asarray(leader.x0, dtype=float)
    key = (kern.output, _key(kern.params), _key(x), t0, t.size, float(t[-1]) if t.size else 0.0)
    out = _TRACKS.get(key)
    if out is None:
        out = np.full((t.size, 3), np.nan)
        ys = [np.empty(max(q.size, 1)) for q in leader.outputs]
        for k in range(t.size):
            if kern.output(t0 + t[k], x, kern.params, *ys) == 0:
                out[k] = ys[0][:3]
        if len(_TRACKS) >= 32:
            _TRACKS.clear()
        _TRACKS[key] = out
    return out


def forced(scenario: Any, entry: dict, tilt_max_deg: float = 90.0,
           track: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[float, float, float]:
    """``reach_margins`` of follower ``entry`` of a loaded scenario, over [t_start, t_stop]
    (``track``: ``leader_track``, computed here if not given); NaN for a plant without the
    paper's parameters p0, v0, m, g (an FMU): the bound is not evaluated, never "forced"."""
    plant = _block(scenario, entry["plant"])
    if not {"p0", "v0", "m", "g"} <= set(plant.p._fields):  # e.g. an FMU airframe: its constants are not known here
        return math.nan, math.nan, math.nan
    sat = _block(scenario, entry.get("saturation"))
    t, pl = track if track is not None else leader_track(scenario, entry)
    F_max = float(sat.p.F_max) if sat is not None else math.inf
    return reach_margins(t, pl, plant.p.p0, plant.p.v0, m=float(plant.p.m), g=float(plant.p.g), F_max=F_max,
                         D=_disturbance_bound(scenario, entry["plant"]), r_a=entry["r_a"], r_c=entry["r_c"],
                         tilt_max_deg=tilt_max_deg)


def _sig(result: Any, path: str) -> np.ndarray | None:
    try:
        return np.asarray(result[path], dtype=float)
    except (KeyError, ValueError, IndexError):
        return None


def _duration(flag: np.ndarray, before: np.ndarray, dt: float) -> float:
    return float(np.count_nonzero((flag > 0.5) & before) * dt)


def follower_safety(result: Any, entry: dict, scenario: Any, t_violation: float | None, error: str = "") -> dict:
    """The cause record of follower ``entry``: peaks up to t_v, flags and ``cause`` (module docstring)."""
    t = np.asarray(result.t, dtype=float)
    tv = t_violation if t_violation is not None else (float(t[-1]) if t.size else 0.0)
    upto = t <= tv + 1e-12
    upto_open = t < tv - 1e-12 if t_violation is not None else np.ones_like(t, dtype=bool)
    dt = median(np.diff(t)) if t.size > 1 else 0.0
    out: dict[str, Any] = {}
    track = leader_track(scenario, entry, result)
    fm, tf, cm = forced(scenario, entry, track=track)
    fm60, _, _ = forced(scenario, entry, tilt_max_deg=60.0, track=track)
    out.update(forced_margin=None if math.isnan(fm) else fm, t_forced=tf if fm > 0 else None,
               collision_forced_margin=None if math.isnan(cm) else cm,
               forced_margin_tilt60=None if math.isnan(fm60) else fm60, flag_forced=bool(fm > 0 or cm > 0))
    sat = _block(scenario, entry.get("saturation"))
    ctrl = entry.get("controller")
    F = _sig(result, f"{ctrl}.F") if ctrl else None
    F_max = float(sat.p.F_max) if sat is not None else math.nan
    out["F_max"] = F_max
    out["F_peak"] = float(np.max(F[upto])) if F is not None and upto.any() else None
    out["thrust_high_s"] = _duration(F > F_max, upto_open, dt) if F is not None and sat is not None else 0.0
    q = _sig(result, f"{entry['plant']}.q")
    v = _sig(result, f"{entry['plant']}.v")
    if q is not None and upto.any():
        c = np.clip(np.cos(q[upto, 0]) * np.cos(q[upto, 1]), -1.0, 1.0)
        out["tilt_peak_deg"] = float(np.degrees(np.max(np.arccos(c))))
    if v is not None and upto.any():
        out["speed_peak"] = float(np.max(np.linalg.norm(v[upto], axis=1)))
    bits = _sig(result, f"{ctrl}.guard_bits") if ctrl else None
    if bits is not None:
        b = bits.astype(np.int64)
        out["guard_s"] = _duration(b > 0, upto_open, dt)
        out["tilt_guard_s"] = _duration(b & 2, upto_open, dt)
        out["other_guard_s"] = _duration(b & ~2, upto_open, dt)
    s2, s3, tau = (_sig(result, f"{ctrl}.{n}") if ctrl else None for n in ("s2", "s3", "tau"))
    k3 = getattr(getattr(_block(scenario, ctrl), "p", None), "k3", None) if ctrl else None
    if s2 is not None and s3 is not None and tau is not None and q is not None and k3 is not None and upto.any():
        sec2 = np.stack([1.0 / np.cos(q[:, 0]) ** 2, 1.0 / np.cos(q[:, 1]) ** 2, np.ones(len(q))], axis=1)
        net = (-k3 * s3 - sec2 * s2) - tau
        out["net3_peak"] = float(np.max(np.linalg.norm(net[upto], axis=1)))
        out["tau_peak"] = float(np.max(np.linalg.norm(tau[upto], axis=1)))
    eta2, dq = (_sig(result, f"{ctrl}.eta2") if ctrl else None), _sig(result, f"{entry['plant']}.dq")
    if eta2 is not None and s3 is not None and dq is not None and upto.any():
        out["filter2_lag_peak"] = float(np.max(np.linalg.norm(eta2[upto] - (dq[upto] - s3[upto]), axis=1)))
    attitude = "attitude lost" in error
    out["attitude_lost"] = attitude
    out["flag_thrust_saturated"] = out["thrust_high_s"] >= MIN_S
    out["flag_tilt_saturated"] = attitude or out.get("tilt_guard_s", 0.0) >= MIN_S
    out["flag_guard"] = out.get("other_guard_s", 0.0) >= MIN_S
    out["flag_network_filter"] = bool(out.get("net3_peak", 0.0) > NET_SHARE * max(out.get("tau_peak", 0.0), 1e-12)
                                      or out.get("filter2_lag_peak", 0.0) > FILTER_LAG)
    return out


def classify(m: dict) -> str:
    """``"safe"`` or the first cause of ``CAUSES`` whose flag is set in the metrics ``m``."""
    if m.get("safe"):
        return "safe"
    for c in CAUSES[:-1]:
        if m.get(f"flag_{c}"):
            return c
    return "law"


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score 95 % interval of a proportion k/n (n = 0: (0, 1))."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)
