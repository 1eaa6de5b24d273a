"""Falsification: the worst case of a sweep's random space, found by an optimiser.

``falsify(sweep_file, margin=...)`` searches the box that the sweep's ``random:`` draws define
(``uniform`` ranges, and ``factor`` ranges times the base value) for the smallest *margin* with
``scipy.optimize.differential_evolution`` (``seed``, ``polish=False``, ``updating='deferred'``:
the same points and result for any number of ``workers``). The engine knows no application:
``margin(scenario, result) -> {entity: margin}`` is the domain's (for the paper,
``quadform_blocks.margins.safety_margins``: min over t of l - r_a and r_c - l per follower);
the run's margin is the smallest. Rules:

* ``set:`` overrides and ``seed_keys`` (set to case 0's seed) are applied to every point;
  ``grid:``/``zip:`` and other distributions (normal, choice) are refused, naming the key; a
  component whose range is a single value is fixed, not searched.
* a ``uniform_ball`` of dimension 2 or 3 is searched in the box of its spherical coordinates
  (``ball_point``): rho = r^n in [r_min^n, r_max^n], then the azimuth in [0, 2 pi) (and for n = 3
  cos(polar) in [-1, 1]) -- a map onto the ball (shell) under which uniform coordinates are
  uniform by volume, the sweep's own distribution, so ``sensitivity`` stays variance-based under
  it. Dimension 1 (an interval) is a uniform range; other dimensions are refused.
* a point that violates one of the sweep's ``constraints`` is outside the space: value
  ``OUTSIDE`` (1e9), never the worst; it is not run.
* a run that fails while running (``SimulationError``) did not stay safe: its margin is
  ``min(margin of the record up to the failure, 0)``.

``write_worst(res, dir)`` writes the worst case as a scenario layer (``extends:`` the base, the
overrides as ``blocks:``/section keys) and runs it to an MCAP log; its margin is the search's
to the bit (the same parameters, the same engine).
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import QuadformError, SimulationError
from ..sweep.errors import SweepError

Margin = Callable[[Any, Any], dict]
OUTSIDE = 1e9  # the value of a point that violates a sweep constraint


@dataclass
class Dim:
    """One random key of the search: its box (flattened), which components move, the base value."""

    key: str
    lo: np.ndarray
    hi: np.ndarray
    shape: tuple[int, ...]
    factor: np.ndarray | None = None  # the base value, for ``factor`` draws
    center: np.ndarray | None = None  # a ``uniform_ball``: its centre (the box holds its coordinates)

    @property
    def coordinates(self) -> list[str]:
        """Names of the box coordinates (``sensitivity``)."""
        if self.center is None:
            return [f"{self.key}[{i}]" if self.shape else self.key for i in range(self.lo.size)]
        return [f"{self.key}:{c}" for c in (("r^2", "azimuth") if self.center.size == 2 else ("r^3", "cos_polar", "azimuth"))]

    @property
    def free(self) -> np.ndarray:
        return self.lo < self.hi


@dataclass
class FalsifyResult:
    """The worst case found: its overrides, margin and per-entity margins, and the search's figures."""

    sweep: str
    scenario: str
    overrides: list[str]
    margin: float
    margins: dict[str, float]
    x: list[float]
    bounds: list[tuple[float, float]]
    nfev: int
    nit: int
    wall_s: float
    failed: str = ""
    replay: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict:
        from ..sweep.values import _strict

        return _strict({k: getattr(self, k) for k in self.__dataclass_fields__})


def search_space(sweep: Any) -> tuple[list[str], list[Dim]]:
    """The fixed overrides and the searched keys of a loaded sweep (``SweepError`` if it has none)."""
    from ..sweep.draws import _deterministic, _nominal

    for part, keys in (("grid", sweep.grid), ("zip", sweep.zipped)):
        if keys:
            key = next(iter(keys))
            raise SweepError(f"{part}: {key}: falsify searches the random: draws only; move it to set: or random:",
                             sweep.file, sweep.lines.get(key))
    det = _deterministic(sweep, 0, _case0_seed(sweep))[1]
    dims = []
    for d in sweep.draws:
        if d.kind == "uniform_ball":
            dims.append(_ball_dim(sweep, det, d))
            continue
        if d.kind not in ("uniform", "factor"):
            raise SweepError(f"random: {d.key}: falsify searches boxes; {d.kind} is not supported (use uniform, factor "
                             "or uniform_ball)", sweep.file, d.line)
        a, b = (np.asarray(v, dtype=float) for v in d.args)
        nominal = _nominal(sweep.scenario, tuple(det), d.key, sweep.file, d.line) if d.kind == "factor" else None
        shape = (d.size,) if d.size else np.broadcast_shapes(a.shape, b.shape, () if nominal is None else nominal.shape)
        lo, hi = (np.broadcast_to(v, shape).reshape(-1).astype(float) for v in (a, b))
        dims.append(Dim(d.key, lo, hi, tuple(shape), None if nominal is None else np.broadcast_to(nominal, shape).reshape(-1)))
    if not any(dim.free.any() for dim in dims):
        raise SweepError("random: falsify needs at least one uniform, factor or uniform_ball draw with a range (low < high)", sweep.file,
                         sweep.lines.get("random"))
    return det, dims


def _ball_dim(sweep: Any, det: list[str], d: Any) -> Dim:
    """The box of a ``uniform_ball``'s spherical coordinates (module docstring)."""
    from ..sweep.draws import _base_ref

    center_ref, (r0, r1) = d.args
    center = _base_ref(sweep.scenario, tuple(det), center_ref, sweep.file, d.line) if isinstance(center_ref, str) else center_ref
    center = np.atleast_1d(np.asarray(center, dtype=float)).reshape(-1)
    n = center.size
    if n == 1:
        if r0 > 0:
            raise SweepError(f"random: {d.key}: a 1-d shell (two intervals) cannot be searched as a box; use uniform",
                             sweep.file, d.line)
        return Dim(d.key, center - r1, center + r1, (1,))
    if n not in (2, 3):
        raise SweepError(f"random: {d.key}: falsify searches balls of dimension 2 or 3, this one has {n}", sweep.file, d.line)
    lo = [r0**n, 0.0] if n == 2 else [r0**n, -1.0, 0.0]
    hi = [r1**n, 2 * math.pi] if n == 2 else [r1**n, 1.0, 2 * math.pi]
    return Dim(d.key, np.array(lo), np.array(hi), (n,), center=center)


def ball_point(center: np.ndarray, coords: np.ndarray) -> np.ndarray:
    """The point of a ball of ``center`` at spherical coordinates (rho = r^n, [cos(polar),] azimuth)."""
    n = center.size
    r = max(float(coords[0]), 0.0) ** (1.0 / n)
    az = float(coords[-1])
    if n == 2:
        return center + r * np.array([math.cos(az), math.sin(az)])
    c = min(max(float(coords[1]), -1.0), 1.0)
    s = math.sqrt(1.0 - c * c)
    return center + r * np.array([s * math.cos(az), s * math.sin(az), c])


def _case0_seed(sweep: Any) -> int:
    from ..sweep.draws import case_seed

    return case_seed(sweep.seed, 0)


def overrides_at(x: np.ndarray, det: list[str], dims: list[Dim]) -> list[str]:
    """The ``--set`` overrides of the point ``x`` (the free components, in order)."""
    from ..sweep.values import _tolist, format_value

    out, i = list(det), 0
    for dim in dims:
        v = dim.lo.copy()
        n = int(dim.free.sum())
        v[dim.free] = x[i:i + n]
        i += n
        if dim.factor is not None:
            v = dim.factor * v
        if dim.center is not None:
            v = ball_point(dim.center, v)
        value = _tolist(v.reshape(dim.shape)) if dim.shape else float(v[0])
        out.append(f"{dim.key}={format_value(value)}")
    return out


def evaluate(scenario: str, overrides: list[str], margin: Margin, sweep: Any = None,
             out: str | None = None) -> tuple[float, dict[str, float], str]:
    """(margin, per-entity margins, failure) of one run; ``OUTSIDE`` if it violates a constraint."""
    from ..scenario import load_scenario, run
    from ..sweep.draws import _satisfied

    sc = load_scenario(scenario, overrides)
    if sweep is not None and sweep.constraints and not all(_satisfied(c, sc, sweep) for c in sweep.constraints):
        return OUTSIDE, {}, "outside the constraints"
    failed = ""
    try:
        res = run(sc, out=out)
    except SimulationError as e:
        res, failed = getattr(e, "result", None), " ".join(str(e).split())
    per = {str(k): float(v) for k, v in (margin(sc, res) if res is not None else {}).items()}
    worst = min((v if math.isfinite(v) else -math.inf for v in per.values()), default=-math.inf)
    if failed:
        worst = min(worst, 0.0)
    return worst, per, failed


class _Objective:
    """The picklable objective (for ``workers`` > 1)."""

    def __init__(self, sweep: Any, det: list[str], dims: list[Dim], margin: Margin) -> None:
        self.sweep, self.det, self.dims, self.margin = sweep, det, dims, margin

    def __call__(self, x: np.ndarray) -> float:
        m = evaluate(self.sweep.scenario, overrides_at(x, self.det, self.dims), self.margin, self.sweep)[0]
        return max(m, -1e9)  # differential_evolution wants finite values


def falsify(sweep_file: str | os.PathLike[str], *, margin: Margin, maxiter: int = 10, popsize: int = 5,
            seed: int = 0, workers: int = 1) -> FalsifyResult:
    """Search the sweep's random box for the smallest margin (see the module docstring)."""
    from scipy.optimize import differential_evolution

    from ..sweep import load_sweep

    for name, v in (("maxiter", maxiter), ("popsize", popsize), ("workers", workers)):
        if not isinstance(v, int) or v < 1:
            raise QuadformError(f"falsify: {name} must be an integer >= 1, got {v!r}")
    sweep = load_sweep(sweep_file)
    det, dims = search_space(sweep)
    bounds = [(float(a), float(b)) for dim in dims for a, b, f in zip(dim.lo, dim.hi, dim.free) if f]
    objective = _Objective(sweep, det, dims, margin)
    t0 = time.perf_counter()
    opt = differential_evolution(objective, bounds, maxiter=maxiter, popsize=popsize, seed=seed, polish=False,
                                 updating="deferred", workers=workers, init="latinhypercube", tol=0.0)
    wall = time.perf_counter() - t0
    overrides = overrides_at(opt.x, det, dims)
    m, per, failed = evaluate(sweep.scenario, overrides, margin, sweep)
    return FalsifyResult(str(sweep.file), sweep.scenario, overrides, m, per, [float(v) for v in opt.x], bounds,
                         int(opt.nfev) + 1, int(opt.nit), round(wall, 3), failed)


def worst_layer(res: FalsifyResult, folder: str | os.PathLike[str]) -> dict:
    """The worst case as a scenario layer: ``extends:`` the base (relative to ``folder``), the overrides merged."""
    from ..layering import load_layers, merge
    from ..scenario import _override_layer, parse_override
    from ..shipped import find_scenario
    from ..yamlio import LDict

    doc = load_layers(Path(res.scenario), find_scenario)
    layer: Any = LDict()
    for item in res.overrides:
        key, value = parse_override(item)
        one = _override_layer(key, value, doc)
        doc, layer = merge(doc, one, ""), merge(layer, one, "")
    scenario = Path(res.scenario).resolve()
    shipped = find_scenario(scenario.name)
    # a shipped base by its name (found wherever the package is installed), else a relative path
    base = scenario.name if shipped is not None and shipped.resolve() == scenario else os.path.relpath(scenario, Path(folder).resolve())
    return {"name": "worst", "description": f"falsify {Path(res.sweep).name}: margin {res.margin!r}",
            "extends": base, **_plain(layer)}


def write_worst(res: FalsifyResult, folder: str | os.PathLike[str], margin: Margin) -> FalsifyResult:
    """Write ``worst.yaml`` (the layer), ``worst.mcap`` (its run) and ``falsify.json`` into ``folder``.

    The layer is loaded and run again; ``res.replay`` holds that run's margins.
    """
    import yaml

    from ..outputs import write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    layer = yaml.safe_dump(worst_layer(res, folder), sort_keys=False, default_flow_style=None, width=120)
    write_text(folder / "worst.yaml", "# the worst case found by quadform falsify; run: quadform run worst.yaml\n" + layer,
               "the worst case")
    m, per, failed = evaluate(str(folder / "worst.yaml"), [], margin, out=str(folder / "worst.mcap"))
    res.replay = {"margin": m, "margins": per, "failed": failed, "same": m == res.margin}
    write_text(folder / "falsify.json", json.dumps(res.to_json(), indent=2) + "\n", "the falsify result")
    return res


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_plain(v) for v in obj]
    return obj


def sensitivity(sweep_file: str | os.PathLike[str], *, margin: Margin, n: int = 16, seed: int = 0) -> dict[str, Any]:
    """Variance-based (Sobol') sensitivity of the margin to each searched value.

    ``scipy.stats.sobol_indices`` (Saltelli 2010 first-order, Jansen total-order estimators) over
    the same box as ``falsify``, with the values uniform in it: n (a power of 2) x (d + 2) runs.
    ``first_order`` is the share of the margin's variance that the value explains alone,
    ``total`` with its interactions. The estimates are sampled (their error shrinks as
    1/sqrt(n)); failed runs enter with their margin (``evaluate``), a sweep with constraints is
    refused (an excluded point has no margin to average).
    """
    import inspect

    from scipy.stats import sobol_indices, uniform

    from ..sweep import load_sweep

    if not isinstance(n, int) or n < 2 or n & (n - 1):
        raise QuadformError(f"sensitivity: n must be a power of 2 >= 2, got {n!r}")
    sweep = load_sweep(sweep_file)
    if sweep.constraints:
        raise SweepError("constraints: the sensitivity needs every point of the box; remove the constraints",
                         sweep.file, sweep.lines.get("constraints"))
    det, dims = search_space(sweep)
    names = [dim.coordinates[i] for dim in dims for i in np.flatnonzero(dim.free)]
    bounds = [(float(a), float(b)) for dim in dims for a, b, f in zip(dim.lo, dim.hi, dim.free) if f]
    objective = _Objective(sweep, det, dims, margin)
    runs = [0]

    def func(x: np.ndarray) -> np.ndarray:
        runs[0] += x.shape[1]
        return np.array([objective(x[:, j]) for j in range(x.shape[1])])

    key = "rng" if "rng" in inspect.signature(sobol_indices).parameters else "random_state"
    t0 = time.perf_counter()
    res = sobol_indices(func=func, n=n, dists=[uniform(loc=a, scale=b - a) for a, b in bounds],
                        **{key: np.random.default_rng(seed)})
    return {"runs": runs[0], "wall_s": round(time.perf_counter() - t0, 3), "n": n,
            "indices": {name: {"first_order": float(s1), "total": float(st)}
                        for name, s1, st in zip(names, res.first_order, res.total_order)}}
