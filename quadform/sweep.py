"""Parameter sweeps and Monte Carlo studies over one scenario (the verb: ``quadform.cli.sweep``).

A sweep file (YAML; JSON Schema in ``quadform/sweep_schema.json``) names a base scenario and
what varies. Every case is the base scenario with a list of ``--set``-style overrides::

    scenario: paper_iv_a.yaml          # base scenario, relative to this file (required)
    name: table1                       # default: the file name
    description: ...
    seed: 2024                         # sweep seed (default 0); per-case seeds derive from it
    set:                               # fixed overrides for every case (list or mapping)
      time.stop: 5
    grid:                              # crossed (cartesian product, last key fastest)
      f*.ctrl.k1_bar: [3, 5, 7]
    zip:                               # varied together, equal lengths
      f*.ctrl.k2: [3, 5, 7]
      f*.ctrl.k3: [2, 5, 7]
    random:                            # n draws, each from its case's own seed
      n: 1000
      max_tries: 1000                  # redraws per case to satisfy the constraints
      f1.plant.p0: {uniform_ball: {center: leader.p, radius: 15}}
      f1.plant.q0: {uniform: [[-0.1, -0.1, 0], [0.1, 0.1, 0]]}
      f*.d.amplitude: {uniform: [0.5, 1.5], size: 3}
      f1.plant.m: {factor: [0.9, 1.1]}
    seed_keys: [f1.d.seed]             # set to the case seed (mod 2**31), e.g. random disturbances
    constraints:                       # random draws that violate one are drawn again
      - distance: {between: [leader.p, f1.plant.p], within: [f1.sensor.r_a, f1.sensor.r_c]}
      - value: {of: f*.plant.p0, index: 2, min: 0}

Cases are the product grid x zip x random: ``case = (g * n_zip + z) * n_random + r``. A sweep
with none of the three has one case (the base scenario with ``set``).

Distributions (numbers may be expressions such as ``2*pi``):

* ``{uniform: [low, high]}`` -- low/high numbers or equal-length lists (per component);
  ``size: n`` draws a list of n values.
* ``{normal: [mean, std]}`` -- likewise, with optional ``size``.
* ``{choice: [a, b, ...]}`` -- one of the listed values.
* ``{uniform_ball: {center: C, radius: R}}`` -- uniform in the ball (by volume) of radius R, or
  in the shell ``radius: [r_min, r_max]``; C is a list or a reference (below).
* ``{factor: [low, high]}`` -- the base scenario's value times U(low, high), per component
  (mass/inertia uncertainty); the key must name a block parameter.

A random key with a glob (``f*.plant.m``) is one draw applied to every block it matches; give
one key per block (``f1.plant.m``, ``f2.plant.m``) for independent draws.

References (``center``, constraint operands and bounds) are ``block.name`` paths in the built
scenario: an output port of a block whose output does not depend on its inputs (a leader's
``p``, a plant's ``p``), evaluated at the start time with the block's initial state, or a block
parameter (``f1.plant.p0``, ``f1.sensor.r_a``). Constraints are evaluated on the case's
scenario including the draw. ``*``/``?`` in the first part of a constraint's references binds
across the references: ``f*.plant.p`` with ``f*.sensor.r_a`` checks f1 with f1, f2 with f2.

* ``distance: {between: [A, B], within: [lo, hi]}`` -- lo < |A - B| < hi (open, Assumption 2).
* ``value: {of: A, index: i, min: lo, max: hi}`` -- lo <= A[i] <= hi (inclusive; ``index``
  optional: every component; ``min``/``max`` each optional).

Seeds: case k uses ``seed_k = SeedSequence(seed, spawn_key=(k,)).generate_state(1, uint64) >> 1``
and draws with ``numpy.random.default_rng(seed_k)`` in the order of the keys in the file, so a
case is reproducible on its own (``case_at(sweep, k)``, or ``draw_case(sweep, k, seed_k)``).

Output (``--out DIR``): ``cases.jsonl`` (journal, one JSON line per finished case, appended as it
finishes -- what ``--resume`` reads), the table ``results.csv`` and ``results.jsonl`` (also
``results.parquet`` if pyarrow is installed), sorted by case, one row per case and follower,
columns ``case, seed, <varied keys>, follower, <metrics>, status, error, wall_s, overrides``
(non-finite metrics are empty/null; a summary without followers gives one row with an empty
follower and the run's ``t_end``, ``samples``), ``sweep.json`` (what ran, timings), optionally
``cases/case_0007.mcap`` (``--mcap``) and, with ``--report``, a PNG plot: ``sweep_rms_e1_ss.png``
(rms_e1_ss per grid/zip value) or, for random sweeps, ``sweep_margins.png`` (histogram of
l_min - r_a and r_c - l_max). An existing ``cases.jsonl`` is continued only with ``--resume``
(cases whose overrides match and whose status is ok are skipped; failed ones run again).

Executors: local processes (``concurrent.futures.ProcessPoolExecutor``, default all cores,
``--workers N``) or Dask (``--dask tcp://host:8786``, or ``--dask local`` for a LocalCluster of
``--workers`` (default 2) single-threaded worker processes on 127.0.0.1); the scenario and output
paths must be visible to the workers, which need quadform installed. Every case runs
``run_case`` -- a plain top-level function -- so results are the same whichever runs them.
"""
from __future__ import annotations

import csv
import fnmatch
import functools
import json
import math
import os
import re
import sys
import time
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import QuadformError, ScenarioError, SimulationError

TOP_KEYS = ("scenario", "name", "description", "seed", "set", "grid", "zip", "random", "constraints", "seed_keys")
RANDOM_KEYS = ("n", "seed", "max_tries")
DISTRIBUTIONS = ("uniform", "normal", "choice", "uniform_ball", "factor")
CONSTRAINTS = ("distance", "value")
#: preferred order of the metric columns (others follow in the order first seen)
METRICS = ("rms_e1_ss", "rms_e1", "l_min", "l_max", "safe", "rms_tau", "max_tilt_deg", "thrust_saturated_s",
           "r_a", "r_c", "t_end", "n_ss", "samples")
HEAD = ("case", "seed")
TAIL = ("status", "error", "wall_s", "overrides")
JOURNAL, TABLE_CSV, TABLE_JSONL, TABLE_PARQUET, MANIFEST = "cases.jsonl", "results.csv", "results.jsonl", "results.parquet", "sweep.json"


class SweepError(ScenarioError):
    """A sweep file is malformed (exit 2); the message names the file and line."""


class SweepRunError(QuadformError):
    """The sweep itself could not run (executor unavailable, output not writable): exit 1."""

    exit_code = 1


# ----------------------------------------------------------------------------------------
# the sweep file
# ----------------------------------------------------------------------------------------
@dataclass
class Dist:
    """One random key: ``kind`` in DISTRIBUTIONS with its arguments."""

    key: str
    kind: str
    args: Any
    size: int | None
    line: int


@dataclass
class Constraint:
    kind: str  # distance | value
    refs: list[str]
    lo: float | str | None
    hi: float | str | None
    index: int | None
    line: int
    text: str


@dataclass
class Sweep:
    file: str
    name: str
    scenario: str  # absolute path
    seed: int
    fixed: list[str]
    grid: dict[str, list]
    zipped: dict[str, list]
    n_random: int
    draws: list[Dist]
    max_tries: int
    constraints: list[Constraint]
    seed_keys: list[str]
    lines: dict[str, int] = field(default_factory=dict)

    @property
    def varied_keys(self) -> list[str]:
        return [*self.grid, *self.zipped, *(d.key for d in self.draws)]

    @property
    def group_keys(self) -> list[str]:
        """The keys that take a few set values (grid, zip): what the report groups by."""
        return [*self.grid, *self.zipped]

    @property
    def n_cases(self) -> int:
        n_grid = math.prod(len(v) for v in self.grid.values())
        n_zip = len(next(iter(self.zipped.values()))) if self.zipped else 1
        return n_grid * n_zip * max(self.n_random, 1)


@dataclass
class Case:
    index: int
    seed: int
    overrides: list[str]
    varied: dict[str, Any]


@dataclass
class _Loc:
    file: str

    def err(self, msg: str, node: Any = None, key: Any = None) -> SweepError:
        line = None
        if hasattr(node, "line_of") and key is not None:
            line = node.line_of(key)
        elif hasattr(node, "line"):
            line = node.line
        return SweepError(msg, self.file, line or None)


def load_sweep(path: str | Path) -> Sweep:
    """Parse and check a sweep file; every error is a one-line ``SweepError`` at its line."""
    from .yamlio import LDict, load_yaml

    file = str(path)
    p = Path(path)
    if not p.is_file():
        raise SweepError("no such sweep file" if not p.exists() else "not a file", file)
    try:
        doc = load_yaml(p.read_text(encoding="utf-8"), file)
    except (OSError, UnicodeDecodeError) as e:
        raise SweepError(f"cannot read: {e}", file) from None
    except ScenarioError as e:
        raise SweepError(e.reason, e.file, e.line) from None
    loc = _Loc(file)
    if not isinstance(doc, dict):
        raise loc.err(f"a sweep file must be a mapping with keys {', '.join(TOP_KEYS)}", doc)
    for k in doc:
        if k not in TOP_KEYS:
            raise loc.err(f"unknown key {k!r}; expected one of: {', '.join(TOP_KEYS)}", doc, k)
    sweep = Sweep(
        file=file, name=_name(doc, loc, p), scenario=_scenario_path(doc, loc, p), seed=0, fixed=_fixed(doc, loc),
        grid=_lists(doc, "grid", loc), zipped=_lists(doc, "zip", loc), n_random=0, draws=[], max_tries=1000,
        constraints=_constraints(doc, loc), seed_keys=_seed_keys(doc, loc),
    )
    sweep.seed = _seed(doc, loc)
    _random(doc, loc, sweep)
    sweep.lines = _key_lines(doc)
    _check_zip(doc, loc, sweep)
    _check_unique(doc, loc, sweep)
    _check_against_scenario(sweep, loc, doc if isinstance(doc, LDict) else LDict())
    return sweep


def _name(doc: dict, loc: _Loc, p: Path) -> str:
    name = doc.get("name", p.stem)
    if not isinstance(name, str) or not name:
        raise loc.err("'name' must be a non-empty string", doc, "name")
    return name


def _scenario_path(doc: dict, loc: _Loc, p: Path) -> str:
    s = doc.get("scenario")
    if not isinstance(s, str) or not s:
        raise loc.err("missing 'scenario': the base scenario file, relative to the sweep file", doc, "scenario" if "scenario" in doc else None)
    path = (p.resolve().parent / s).resolve()
    if not path.is_file():
        raise loc.err(f"scenario {s!r}: no such file ({path})", doc, "scenario")
    return str(path)


def _seed(doc: dict, loc: _Loc) -> int:
    rnd: dict = doc["random"] if isinstance(doc.get("random"), dict) else {}
    if "seed" in doc and "seed" in rnd:
        raise loc.err("give the seed once: either 'seed' or 'random.seed'", rnd, "seed")
    node, value = (rnd, rnd["seed"]) if "seed" in rnd else (doc, doc.get("seed", 0))
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise loc.err(f"seed: expected an integer >= 0, got {value!r}", node, "seed")
    return value


def _override(key: Any, value: Any, loc: _Loc, node: Any, where: str) -> str:
    from .scenario import parse_override

    if not isinstance(key, str):
        raise loc.err(f"{where}: a key must be a dotted path like f1.ctrl.k1_bar, got {key!r}", node, key)
    text = f"{key}={format_value(value)}"
    try:
        parse_override(text)
    except ScenarioError as e:
        raise loc.err(f"{where}: {e.reason}", node, key) from None
    return text


def _fixed(doc: dict, loc: _Loc) -> list[str]:
    s = doc.get("set")
    if s is None:
        return []
    if isinstance(s, dict):
        return [_override(k, v, loc, s, "set") for k, v in s.items()]
    if isinstance(s, list) and all(isinstance(x, str) for x in s):
        from .scenario import parse_override

        out = []
        for i, x in enumerate(s):
            if "=" not in x:
                raise loc.err(f"set: {x!r}: expected KEY=VALUE, e.g. time.stop=5", s, i)
            try:
                key, value = parse_override(x)
            except ScenarioError as e:
                raise loc.err(f"set: {e.reason}", s, i) from None
            out.append(_override(key, value, loc, _Item(s, i), "set"))
        return out
    raise loc.err("'set' must be a mapping {key: value} or a list of 'key=value' strings", doc, "set")


@dataclass
class _Item:
    """A list item as a node for error locations."""

    parent: Any
    index: int

    def line_of(self, _key: Any) -> int:
        return self.parent.line_of(self.index)


def _lists(doc: dict, section: str, loc: _Loc) -> dict[str, list]:
    s = doc.get(section)
    if s is None:
        return {}
    if not isinstance(s, dict) or not s:
        raise loc.err(f"'{section}' must be a non-empty mapping of key -> list of values", doc, section)
    out = {}
    for k, v in s.items():
        if not isinstance(v, list) or not v:
            raise loc.err(f"{section}: {k}: expected a non-empty list of values, got {v!r}", s, k)
        _override(k, v[0], loc, s, section)
        out[k] = _plain(v)
    return out


def _check_zip(doc: dict, loc: _Loc, sweep: Sweep) -> None:
    lengths = {k: len(v) for k, v in sweep.zipped.items()}
    if len(set(lengths.values())) > 1:
        first = next(iter(lengths))
        bad = next(k for k, n in lengths.items() if n != lengths[first])
        raise loc.err(f"zip: {bad} has {lengths[bad]} values but {first} has {lengths[first]}; zipped lists must have equal lengths",
                      doc["zip"], bad)


def _check_unique(doc: dict, loc: _Loc, sweep: Sweep) -> None:
    seen: dict[str, str] = {}
    sections: list[tuple[str, dict]] = [("grid", sweep.grid), ("zip", sweep.zipped), ("random", {d.key: d for d in sweep.draws}),
                ("seed_keys", {k: k for k in sweep.seed_keys})]
    for section, keys in sections:
        for k in keys:
            if k in seen:
                node = doc.get(section)
                raise loc.err(f"{section}: {k} is already varied in '{seen[k]}'", node, k if isinstance(node, dict) else None)
            seen[k] = section


def _seed_keys(doc: dict, loc: _Loc) -> list[str]:
    s = doc.get("seed_keys")
    if s is None:
        return []
    if not isinstance(s, list) or not all(isinstance(x, str) for x in s):
        raise loc.err("'seed_keys' must be a list of keys such as f1.d.seed", doc, "seed_keys")
    for i, k in enumerate(s):
        _override(k, 0, loc, _Item(s, i), "seed_keys")
    return list(s)


def _random(doc: dict, loc: _Loc, sweep: Sweep) -> None:
    r = doc.get("random")
    if r is None:
        return
    if not isinstance(r, dict):
        raise loc.err("'random' must be a mapping: {n: N, <key>: <distribution>, ...}", doc, "random")
    for k in r:
        if isinstance(k, str) and "." not in k and k not in RANDOM_KEYS:
            raise loc.err(f"random: unknown key {k!r}; expected {', '.join(RANDOM_KEYS)} or a dotted parameter key", r, k)
    n = r.get("n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        node, key = (r, "n") if "n" in r else (doc, "random")
        raise loc.err(f"random: 'n' (number of draws) must be an integer >= 1, got {n!r}", node, key)
    tries = r.get("max_tries", 1000)
    if isinstance(tries, bool) or not isinstance(tries, int) or tries < 1:
        raise loc.err(f"random: 'max_tries' must be an integer >= 1, got {tries!r}", r, "max_tries")
    sweep.n_random, sweep.max_tries = n, tries
    sweep.draws = [_dist(k, v, r, loc) for k, v in r.items() if k not in RANDOM_KEYS]


def _dist(key: Any, spec: Any, parent: Any, loc: _Loc) -> Dist:
    _override(key, 0, loc, parent, "random")
    where = f"random: {key}"
    line = parent.line_of(key)
    if not isinstance(spec, dict):
        raise loc.err(f"{where}: expected a distribution such as {{uniform: [low, high]}}; one of: {', '.join(DISTRIBUTIONS)}", parent, key)
    kinds = [k for k in spec if k != "size"]
    extra = [k for k in kinds if k not in DISTRIBUTIONS]
    if extra or len(kinds) != 1:
        what = f"unknown distribution {extra[0]!r}" if extra else "give exactly one distribution"
        raise loc.err(f"{where}: {what}; expected one of: {', '.join(DISTRIBUTIONS)} (and optional 'size')", spec, extra[0] if extra else None)
    kind = kinds[0]
    size = spec.get("size")
    if size is not None and (isinstance(size, bool) or not isinstance(size, int) or size < 1):
        raise loc.err(f"{where}: 'size' must be an integer >= 1, got {size!r}", spec, "size")
    if size is not None and kind in ("uniform_ball", "choice", "factor"):
        raise loc.err(f"{where}: 'size' does not apply to {kind}", spec, "size")
    args = _dist_args(kind, spec[kind], where, loc, spec)
    if size is not None and any(np.ndim(a) and np.shape(a) != (size,) for a in args):
        raise loc.err(f"{where}: 'size: {size}' needs scalar bounds or lists of {size} values", spec, "size")
    return Dist(key, kind, args, size, line)


def _dist_args(kind: str, raw: Any, where: str, loc: _Loc, spec: Any) -> Any:
    if kind == "choice":
        if not isinstance(raw, list) or not raw:
            raise loc.err(f"{where}: choice: expected a non-empty list of values", spec, kind)
        return _plain(raw)
    if kind == "uniform_ball":
        if not isinstance(raw, dict) or set(raw) != {"center", "radius"}:
            raise loc.err(f"{where}: uniform_ball: expected {{center: [x, y, z] or block.port, radius: r or [r_min, r_max]}}", spec, kind)
        center = raw["center"] if isinstance(raw["center"], str) else _array(raw["center"], f"{where}: uniform_ball center", loc, raw, "center")
        radius = _array(raw["radius"], f"{where}: uniform_ball radius", loc, raw, "radius")
        r = np.atleast_1d(radius)
        if r.size not in (1, 2) or np.any(r < 0) or (r.size == 2 and not r[0] <= r[1]):
            raise loc.err(f"{where}: uniform_ball radius: expected r >= 0 or [r_min, r_max] with 0 <= r_min <= r_max", raw, "radius")
        return center, (0.0, float(r[0])) if r.size == 1 else (float(r[0]), float(r[1]))
    pair = raw if isinstance(raw, list) and len(raw) == 2 else None
    if pair is None:
        names = "[mean, std]" if kind == "normal" else "[low, high]"
        raise loc.err(f"{where}: {kind}: expected {names}", spec, kind)
    a = _array(pair[0], f"{where}: {kind}", loc, spec, kind)
    b = _array(pair[1], f"{where}: {kind}", loc, spec, kind)
    try:
        np.broadcast_shapes(a.shape, b.shape)
    except ValueError:
        raise loc.err(f"{where}: {kind}: the two lists have different lengths", spec, kind) from None
    if kind == "normal" and np.any(b < 0):
        raise loc.err(f"{where}: normal: std must be >= 0", spec, kind)
    if kind in ("uniform", "factor") and np.any(a > b):
        raise loc.err(f"{where}: {kind}: low must be <= high", spec, kind)
    return a, b


def _array(value: Any, where: str, loc: _Loc, node: Any, key: Any) -> np.ndarray:
    from .yamlio import eval_number

    def num(x: Any) -> float:
        if isinstance(x, str):
            return eval_number(x)
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ValueError(f"{x!r} is not a finite number")
        return float(x)

    try:
        if isinstance(value, list):
            if not value or any(isinstance(x, list) for x in value):
                raise ValueError("expected a number or a flat list of numbers")
            return np.array([num(x) for x in value])
        return np.array(num(value))
    except ValueError as e:
        raise loc.err(f"{where}: {e}", node, key) from None


def _constraints(doc: dict, loc: _Loc) -> list[Constraint]:
    c = doc.get("constraints")
    if c is None:
        return []
    if not isinstance(c, list):
        raise loc.err("'constraints' must be a list of {distance: ...} or {value: ...}", doc, "constraints")
    return [_constraint(item, _Item(c, i), loc) for i, item in enumerate(c)]


def _constraint(item: Any, node: _Item, loc: _Loc) -> Constraint:
    if isinstance(item, dict) and list(item) == ["require"]:
        item = item["require"]
    if not isinstance(item, dict) or len(item) != 1 or next(iter(item)) not in CONSTRAINTS:
        raise loc.err(f"constraint: expected one of {', '.join(CONSTRAINTS)}: {{distance: {{between: [A, B], within: [lo, hi]}}}} "
                      "or {value: {of: A, index: i, min: lo, max: hi}}", node, 0)
    kind, spec = next(iter(item.items()))
    line = node.line_of(0)
    want = {"distance": ({"between", "within"}, set()), "value": ({"of"}, {"index", "min", "max"})}[kind]
    if not isinstance(spec, dict) or not want[0] <= set(spec) or not set(spec) <= want[0] | want[1]:
        keys = ", ".join(sorted(want[0])) + (f" (optional {', '.join(sorted(want[1]))})" if want[1] else "")
        raise SweepError(f"constraint {kind}: expected the keys {keys}", loc.file, line)
    text = f"{kind} {json.dumps(_plain(spec))}"
    if kind == "distance":
        between, within = spec["between"], spec["within"]
        if not (isinstance(between, list) and len(between) == 2 and all(isinstance(x, str) for x in between)):
            raise SweepError("constraint distance: 'between' must be two references [A, B] such as [leader.p, f1.plant.p]", loc.file, line)
        if not (isinstance(within, list) and len(within) == 2):
            raise SweepError("constraint distance: 'within' must be [lo, hi] (numbers or references such as f1.sensor.r_a)", loc.file, line)
        lo, hi = (_bound(x, "within", loc, line) for x in within)
        return Constraint(kind, list(between), lo, hi, None, line, text)
    if not isinstance(spec["of"], str):
        raise SweepError("constraint value: 'of' must be a reference such as f1.plant.p0", loc.file, line)
    index = spec.get("index")
    if index is not None and (isinstance(index, bool) or not isinstance(index, int) or index < 0):
        raise SweepError(f"constraint value: 'index' must be an integer >= 0, got {index!r}", loc.file, line)
    if "min" not in spec and "max" not in spec:
        raise SweepError("constraint value: give 'min' and/or 'max'", loc.file, line)
    vmin = _bound(spec["min"], "min", loc, line) if "min" in spec else None
    vmax = _bound(spec["max"], "max", loc, line) if "max" in spec else None
    return Constraint(kind, [spec["of"]], vmin, vmax, index, line, text)


def _bound(x: Any, what: str, loc: _Loc, line: int) -> float | str:
    from .yamlio import eval_number

    if isinstance(x, bool):
        raise SweepError(f"constraint {what}: expected a number or a reference, got {x!r}", loc.file, line)
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, str):
        try:
            return eval_number(x)
        except ValueError:
            if "." in x:
                return x
    raise SweepError(f"constraint {what}: expected a number or a block.param reference (e.g. f1.sensor.r_a), got {x!r}", loc.file, line)


def _key_lines(doc: dict) -> dict[str, int]:
    lines: dict[str, int] = {}
    for section in ("grid", "zip", "random"):
        s = doc.get(section)
        if isinstance(s, dict) and hasattr(s, "line_of"):
            lines.update({k: s.line_of(k) for k in s})
    return lines


def _check_against_scenario(sweep: Sweep, loc: _Loc, doc: Any) -> None:
    """Load the base scenario with each key's values so that errors point into the sweep file."""
    base = _try_load(sweep, sweep.fixed, doc, "set" if "set" in doc else "scenario", "set" if "set" in doc else "scenario")
    for section, values in (("grid", sweep.grid), ("zip", sweep.zipped)):
        for key, vals in values.items():
            for v in vals:
                _try_load(sweep, [*sweep.fixed, f"{key}={format_value(v)}"], doc.get(section), key, f"{section}: {key}={format_value(v)}")
    for key in sweep.seed_keys:
        _try_load(sweep, [*sweep.fixed, f"{key}=0"], doc, "seed_keys", f"seed_keys: {key}")
    rng = np.random.default_rng(0)
    for d in sweep.draws:
        try:
            value = _draw(d, rng, sweep, sweep.fixed)
        except SweepError:
            raise
        except (QuadformError, ValueError) as e:
            raise SweepError(f"random: {d.key}: {_one_line(e)}", sweep.file, d.line) from None
        _try_load(sweep, [*sweep.fixed, f"{d.key}={format_value(value)}"], doc.get("random"), d.key, f"random: {d.key}")
    for c in sweep.constraints:
        _evaluate(c, base, sweep)


def _try_load(sweep: Sweep, overrides: list[str], node: Any, key: Any, where: str) -> Any:
    from .scenario import load_scenario

    try:
        return load_scenario(sweep.scenario, overrides)
    except ScenarioError as e:
        detail = re.sub(r"^--set [^:]*: ", "", e.reason) if e.file == "--set" else str(e)
        raise _Loc(sweep.file).err(f"{where}: {' '.join(detail.split())}", node, key) from None
    except QuadformError as e:
        raise _Loc(sweep.file).err(f"{where}: {_one_line(e)}", node, key) from None


# ----------------------------------------------------------------------------------------
# cases and draws
# ----------------------------------------------------------------------------------------
def case_seed(sweep_seed: int, index: int) -> int:
    """The seed of case ``index`` (63 bits, independent of every other case)."""
    ss = np.random.SeedSequence(sweep_seed, spawn_key=(index,))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def expand(sweep: Sweep) -> list[Case]:
    """Every case of the sweep, in order."""
    return [case_at(sweep, k) for k in range(sweep.n_cases)]


def case_at(sweep: Sweep, k: int) -> Case:
    """Case ``k`` alone (the same as ``expand(sweep)[k]``)."""
    if not 0 <= k < sweep.n_cases:
        raise IndexError(f"case {k}: the sweep has {sweep.n_cases} cases")
    seed = case_seed(sweep.seed, k)
    varied, det = _deterministic(sweep, k, seed)
    drawn = draw_case(sweep, k, seed, det) if sweep.n_random else {}
    if sweep.constraints and not sweep.n_random:
        _require(sweep, det, k)
    varied.update(drawn)
    overrides = det + [f"{key}={format_value(v)}" for key, v in drawn.items()]
    return Case(k, seed, overrides, varied)


def _deterministic(sweep: Sweep, k: int, seed: int) -> tuple[dict[str, Any], list[str]]:
    n_zip = len(next(iter(sweep.zipped.values()))) if sweep.zipped else 1
    g, rest = divmod(k, n_zip * max(sweep.n_random, 1))
    z = rest // max(sweep.n_random, 1)
    varied: dict[str, Any] = {}
    sizes = [len(v) for v in sweep.grid.values()]
    digits = []
    for n in reversed(sizes):  # last key fastest, as itertools.product
        g, d = divmod(g, n)
        digits.append(d)
    for (key, values), d in zip(sweep.grid.items(), reversed(digits)):
        varied[key] = values[d]
    for key, values in sweep.zipped.items():
        varied[key] = values[z]
    det = [*sweep.fixed, *(f"{key}={format_value(v)}" for key, v in varied.items()),
           *(f"{key}={seed % 2**31}" for key in sweep.seed_keys)]
    return varied, det


def draw_case(sweep: Sweep, k: int, seed: int, det: list[str] | None = None) -> dict[str, Any]:
    """The random draw of case ``k`` from its seed, redrawn until every constraint holds."""
    if det is None:
        det = _deterministic(sweep, k, seed)[1]
    rng = np.random.default_rng(seed)
    for _ in range(sweep.max_tries):
        drawn = {d.key: _draw(d, rng, sweep, det) for d in sweep.draws}
        if not sweep.constraints:
            return drawn
        sc = _load_or_none(sweep.scenario, tuple(det + [f"{key}={format_value(v)}" for key, v in drawn.items()]))
        if sc is None:  # the run will fail and be recorded with the loader's error
            return drawn
        if all(_satisfied(c, sc, sweep) for c in sweep.constraints):
            return drawn
    failing = next(c for c in sweep.constraints if not _satisfied(c, sc, sweep))
    raise SweepError(f"case {k}: no draw in {sweep.max_tries} tries satisfied the constraint {failing.text}", sweep.file, failing.line)


def _require(sweep: Sweep, det: list[str], k: int) -> None:
    sc = _load_or_none(sweep.scenario, tuple(det))
    for c in sweep.constraints:
        if sc is not None and not _satisfied(c, sc, sweep):
            raise SweepError(f"case {k} violates the constraint {c.text} (constraints redraw random keys only)", sweep.file, c.line)


def _draw(d: Dist, rng: np.random.Generator, sweep: Sweep, det: list[str]) -> Any:
    if d.kind == "choice":
        return d.args[int(rng.integers(len(d.args)))]
    if d.kind == "uniform_ball":
        center_ref, (r0, r1) = d.args
        center = _ref_value(_base(sweep, det), center_ref, sweep, d.line) if isinstance(center_ref, str) else center_ref
        center = np.atleast_1d(np.asarray(center, dtype=float))
        u = rng.standard_normal(center.size)
        u /= np.linalg.norm(u) or 1.0
        n = center.size
        r = rng.uniform(r0**n, r1**n) ** (1.0 / n)
        return _tolist(center + r * u)
    a, b = d.args
    if d.kind == "factor":
        nominal = _nominal(sweep, det, d)
        return _tolist(nominal * rng.uniform(a, b, size=np.shape(nominal) or None))
    shape: tuple[int, ...] | None = (d.size,) if d.size else np.broadcast_shapes(a.shape, b.shape) or None
    value = rng.uniform(a, b, size=shape) if d.kind == "uniform" else rng.normal(a, b, size=shape)
    return _tolist(value)


def _nominal(sweep: Sweep, det: list[str], d: Dist) -> np.ndarray:
    sc = _base(sweep, det)
    path, _, name = d.key.rpartition(".")
    values = [getattr(b.p, name) for p, b in sc.built.blocks if fnmatch.fnmatchcase(p, path) and name in b.p._fields]
    if not values:
        raise SweepError(f"random: {d.key}: factor needs a block parameter; no block matches {path!r} with a parameter {name!r}", sweep.file, d.line)
    arrays = [np.asarray(v, dtype=float) for v in values]
    if any(a.shape != arrays[0].shape or not np.array_equal(a, arrays[0]) for a in arrays):
        raise SweepError(f"random: {d.key}: the matching blocks have different nominal values; give one key per block", sweep.file, d.line)
    return arrays[0]


@functools.lru_cache(maxsize=8)
def _load_cached(scenario: str, overrides: tuple[str, ...]) -> Any:
    from .scenario import load_scenario

    return load_scenario(scenario, list(overrides))


def _base(sweep: Sweep, det: list[str]) -> Any:
    return _load_cached(sweep.scenario, tuple(det))


def _load_or_none(scenario: str, overrides: tuple[str, ...]) -> Any:
    from .scenario import load_scenario

    try:
        return load_scenario(scenario, list(overrides))
    except QuadformError:
        return None


def _ref_value(sc: Any, ref: str, sweep: Sweep, line: int) -> np.ndarray:
    """The value of ``block.output`` at the start time, or of ``block.param``."""
    ref = sc.built.aliases.get(ref, ref)
    path, _, name = ref.rpartition(".")
    try:
        block = sc.built.block(path)
    except KeyError:
        blocks = ", ".join(p for p, _ in sc.built.blocks)
        raise SweepError(f"reference {ref!r}: no block {path!r}; blocks are: {blocks}", sweep.file, line) from None
    names = [q.name for q in block.outputs]
    if name in names:
        if block.depends_on(name):
            raise SweepError(f"reference {ref!r}: output {name!r} depends on the block's inputs; only outputs that do not "
                             "(a leader's p, a plant's p) or parameters can be evaluated before the run", sweep.file, line)
        u = tuple(np.zeros(q.shape) for q in block.inputs)
        value = block.output(sc.options.t_start, block.x0.copy(), u, block.p)[names.index(name)]
        return np.asarray(value, dtype=float)
    if name in block.p._fields:
        try:
            return np.asarray(getattr(block.p, name), dtype=float)
        except (TypeError, ValueError):
            raise SweepError(f"reference {ref!r}: parameter {name!r} is not numeric", sweep.file, line) from None
    raise SweepError(f"reference {ref!r}: block {path!r} has no output or parameter {name!r}; outputs: {', '.join(names)}; "
                     f"parameters: {', '.join(block.p._fields)}", sweep.file, line)


def _bindings(c: Constraint, sc: Any) -> list[dict[str, str]]:
    """For glob references: one {pattern: name} per top-level block name that matches."""
    strings = [*c.refs, *(x for x in (c.lo, c.hi) if isinstance(x, str))]
    heads = {s.split(".", 1)[0] for s in strings if any(ch in s.split(".", 1)[0] for ch in "*?[")}
    if not heads:
        return [{}]
    tops = list(dict.fromkeys(p.split(".", 1)[0] for p, _ in sc.built.blocks))
    pattern = min(heads)
    return [{h: name for h in heads} for name in tops if fnmatch.fnmatchcase(name, pattern)]


def _bind(ref: str, binding: dict[str, str]) -> str:
    head, dot, rest = ref.partition(".")
    return binding.get(head, head) + dot + rest


def _evaluate(c: Constraint, sc: Any, sweep: Sweep) -> list[tuple[float, float | None, float | None]]:
    """(value, lo, hi) for each binding of the constraint's references."""
    out = []
    bindings = _bindings(c, sc)
    if not bindings:
        raise SweepError(f"constraint {c.text}: no block matches its pattern", sweep.file, c.line)
    for b in bindings:
        bound = [None if x is None else x if isinstance(x, float) else _scalar(sc, _bind(x, b), sweep, c.line)
                 for x in (c.lo, c.hi)]
        vals = [_ref_value(sc, _bind(r, b), sweep, c.line) for r in c.refs]
        if c.kind == "distance":
            if vals[0].shape != vals[1].shape:
                raise SweepError(f"constraint {c.text}: the two references have different shapes", sweep.file, c.line)
            out.append((float(np.linalg.norm(vals[0] - vals[1])), bound[0], bound[1]))
            continue
        v = np.atleast_1d(vals[0])
        if c.index is not None and c.index >= v.size:
            raise SweepError(f"constraint {c.text}: index {c.index} is out of range (size {v.size})", sweep.file, c.line)
        out += [(float(x), bound[0], bound[1]) for x in (v[[c.index]] if c.index is not None else v)]
    return out


def _scalar(sc: Any, ref: str, sweep: Sweep, line: int) -> float:
    v = _ref_value(sc, ref, sweep, line)
    if v.size != 1:
        raise SweepError(f"reference {ref!r}: a bound must be a number, but it has {v.size} values", sweep.file, line)
    return float(v.reshape(-1)[0])


def _satisfied(c: Constraint, sc: Any, sweep: Sweep) -> bool:
    for value, lo, hi in _evaluate(c, sc, sweep):
        if c.kind == "distance" and not ((lo is None or lo < value) and (hi is None or value < hi)):
            return False
        if c.kind == "value" and ((lo is not None and value < lo) or (hi is not None and value > hi)):
            return False
    return True


# ----------------------------------------------------------------------------------------
# values
# ----------------------------------------------------------------------------------------
def format_value(v: Any) -> str:
    """A value as ``--set`` text that parses back (YAML) to exactly the same value."""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return _yaml_float(float(v))
    if v is None:
        return "null"
    if isinstance(v, str):
        try:
            same = yaml.safe_load(v) == v
        except yaml.YAMLError:
            same = False
        return v if same and "," not in v and "=" not in v else json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{format_value(str(k))}: {format_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot format {v!r} as an override value")


def _yaml_float(x: float) -> str:
    if math.isnan(x):
        return ".nan"
    if math.isinf(x):
        return ".inf" if x > 0 else "-.inf"
    r = repr(x)
    if "e" in r and "." not in r.split("e")[0]:  # PyYAML (YAML 1.1) wants a dot: 1.0e-05
        mant, exp = r.split("e")
        r = f"{mant}.0e{exp}"
    return r


def _tolist(a: Any) -> Any:
    a = np.asarray(a, dtype=float)
    return float(a) if a.ndim == 0 else [float(x) for x in a.reshape(-1)]


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


def _strict(v: Any) -> Any:
    """JSON-able, with non-finite floats as None."""
    if isinstance(v, dict):
        return {str(k): _strict(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_strict(x) for x in v]
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, str) or v is None:
        return v
    return repr(v)


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())


# ----------------------------------------------------------------------------------------
# one case (the worker function)
# ----------------------------------------------------------------------------------------
def run_case(scenario: str, overrides: list[str], case: int, seed: int, mcap: str | None = None) -> dict:
    """Run one case; never raises. Returns a JSON-able dict (non-finite metrics as None).

    ``{"case", "seed", "status": "ok"|"failed", "error", "wall_s", "followers": {name: metrics
    + r_a, r_c}, "metrics": {"t_end", "samples"}, "mcap"}``; a failed run keeps the metrics of
    its partial result where there is one.
    """
    from .scenario import load_scenario, run

    t0 = time.perf_counter()
    out: dict[str, Any] = {"case": case, "seed": seed, "status": "ok", "error": ""}
    summary: dict[str, Any] = {}
    limits: dict[str, dict[str, float]] = {}
    try:
        sc = load_scenario(scenario, overrides)
        limits = {f["name"]: {k: f[k] for k in ("r_a", "r_c") if k in f} for f in sc.sections.get("formation") or []}
        summary = run(sc, out=mcap).summary or {}
    except SimulationError as e:
        summary = getattr(getattr(e, "result", None), "summary", None) or {}
        out.update(status="failed", error=f"SimulationError: {_one_line(e)}")
    except QuadformError as e:
        out.update(status="failed", error=f"{type(e).__name__}: {_one_line(e)}")
    except Exception as e:  # a user's block or an FMU: recorded, never lost
        out.update(status="failed", error=f"{type(e).__name__}: {_one_line(e)}")
    if "summary_error" in summary and out["status"] == "ok":
        out.update(status="failed", error=f"summary failed: {summary['summary_error']}")
    followers = summary.get("followers") or {}
    out["followers"] = {name: {**_scalars(m), **limits.get(name, {})} for name, m in followers.items()}
    out["metrics"] = {k: summary[k] for k in ("t_end", "samples") if k in summary}
    out["mcap"] = mcap if mcap and Path(mcap).exists() else None
    out["wall_s"] = round(time.perf_counter() - t0, 4)
    return _strict(out)


def _scalars(m: dict) -> dict:
    return {k: v for k, v in m.items() if isinstance(v, (int, float, bool, np.number, np.bool_)) or v is None}


def _failure(task: tuple, error: str) -> dict:
    return {"case": task[2], "seed": task[3], "status": "failed", "error": error, "followers": {}, "metrics": {},
            "mcap": None, "wall_s": None}


# ----------------------------------------------------------------------------------------
# executors
# ----------------------------------------------------------------------------------------
Task = tuple  # (scenario, overrides, case, seed, mcap)


def local_results(tasks: Sequence[Task], workers: int | None = None) -> Iterator[dict]:
    """Run tasks in local processes, yielding results as they finish (at most 2 per worker queued).

    A worker process that dies (e.g. a crash in an FMU) fails the cases it and its siblings were
    running ("--resume" runs them again); the remaining cases go to a fresh pool.
    """
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    n = workers or os.cpu_count() or 1
    pending = deque(tasks)
    while pending:
        pool = ProcessPoolExecutor(max_workers=n)
        inflight: dict[Any, Task] = {}
        broken = False
        try:
            while (pending or inflight) and not broken:
                while pending and len(inflight) < 2 * n:
                    t = pending.popleft()
                    inflight[pool.submit(run_case, *t)] = t
                done, _ = wait(inflight, return_when=FIRST_COMPLETED)
                for f in done:
                    t = inflight.pop(f)
                    try:
                        yield f.result()
                    except BrokenProcessPool:
                        broken = True
                        yield _failure(t, "worker process died while running this or a concurrent case (BrokenProcessPool)")
                    except Exception as e:
                        yield _failure(t, f"{type(e).__name__}: {_one_line(e)}")
            for f, t in inflight.items():  # a broken pool fails what it still held
                yield _failure(t, "worker process died while running this or a concurrent case (BrokenProcessPool)")
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)


def dask_results(tasks: Sequence[Task], address: str, workers: int | None = None) -> Iterator[dict]:
    """Run tasks on a Dask cluster (``address`` = ``tcp://host:port`` or ``local``).

    Connects (or starts the local cluster) at once -- SweepRunError if that fails -- and
    returns an iterator over the results as they finish.
    """
    client, cluster = _dask_connect(address, workers)
    return _dask_iter(tasks, client, cluster)


def _dask_connect(address: str, workers: int | None) -> tuple[Any, Any]:
    try:
        import distributed
    except ImportError:
        raise SweepRunError("--dask needs the 'distributed' package: pip install 'dask[distributed]'") from None
    cluster = None
    try:
        if address == "local":
            with warnings.catch_warnings():  # its HTTP server (/health) moves off a busy 8787 with a warning
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                cluster = distributed.LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True,
                                                   dashboard_address=None, host="127.0.0.1")
            return distributed.Client(cluster), cluster
        return distributed.Client(address, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as e:
        if cluster is not None:
            cluster.close()
        raise SweepRunError(f"cannot connect to the Dask scheduler {address!r}: {_one_line(e)}") from None


def _dask_iter(tasks: Sequence[Task], client: Any, cluster: Any) -> Iterator[dict]:
    import distributed

    try:
        token = f"{os.getpid()}-{time.time_ns()}"
        futures = {client.submit(run_case, *t, pure=False, key=f"quadform-case-{t[2]}-{token}"): t for t in tasks}
        for f in distributed.as_completed(futures):
            t = futures[f]
            try:
                yield f.result()
            except Exception as e:  # KilledWorker, a lost connection, ...
                yield _failure(t, f"{type(e).__name__}: {_one_line(e)}")
            f.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ----------------------------------------------------------------------------------------
# the table
# ----------------------------------------------------------------------------------------
def table_rows(entry: dict, varied_keys: Sequence[str]) -> list[dict]:
    """The table rows (one per follower, or one) of one journal entry."""
    head = {"case": entry["case"], "seed": entry["seed"], **{k: entry.get("varied", {}).get(k) for k in varied_keys}}
    tail = {"status": entry["status"], "error": entry.get("error", ""), "wall_s": entry.get("wall_s"),
            "overrides": entry.get("overrides", [])}
    followers = entry.get("followers") or {}
    if followers:
        return [{**head, "follower": name, **m, **tail} for name, m in followers.items()]
    return [{**head, "follower": "", **(entry.get("metrics") or {}), **tail}]


def columns(rows: Sequence[dict]) -> list[str]:
    """Column order: case, seed, varied keys, follower, metrics (METRICS first), status, ... ."""
    seen = list(dict.fromkeys(k for r in rows for k in r))
    fixed = {*HEAD, "follower", *TAIL}
    varied = [k for k in seen if "." in k and k not in fixed]
    metrics = [k for k in seen if k not in fixed and k not in varied]
    metrics.sort(key=lambda k: (METRICS.index(k) if k in METRICS else len(METRICS), seen.index(k)))
    return [*HEAD, *varied, "follower", *metrics, *TAIL]


def write_table(rows: Sequence[dict], out_dir: Path) -> list[Path]:
    """Write results.csv, results.jsonl (and results.parquet with pyarrow); atomic replaces."""
    cols = columns(rows)
    paths = [out_dir / TABLE_CSV, out_dir / TABLE_JSONL]
    _atomic(paths[0], lambda f: _write_csv(f, rows, cols))
    _atomic(paths[1], lambda f: f.writelines(json.dumps({c: r.get(c) for c in cols}, allow_nan=False) + "\n" for r in rows))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return paths
    try:
        text = [c for c in cols if c == "overrides" or ("." in c and not all(_is_number(r.get(c)) for r in rows))]
        flat = [{c: _cell(r.get(c)) if c in text else r.get(c) for c in cols} for r in rows]
        pq.write_table(pa.Table.from_pylist(flat), str(out_dir / TABLE_PARQUET))
        paths.append(out_dir / TABLE_PARQUET)
    except Exception as e:  # mixed column types: the CSV/JSONL tables are complete anyway
        print(f"note: results.parquet not written ({type(e).__name__}: {e})", file=sys.stderr)
    return paths


def _is_number(v: Any) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    if isinstance(v, float):
        return repr(v)
    return json.dumps(v)


def _write_csv(f: Any, rows: Sequence[dict], cols: list[str]) -> None:
    w = csv.writer(f, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])


def _atomic(path: Path, write: Callable[[Any], None]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8", newline="") as f:
        write(f)
    os.replace(tmp, path)


def read_table(path: str | Path) -> list[dict]:
    """Rows of a results.jsonl table (or of DIR/results.jsonl)."""
    p = Path(path)
    if p.is_dir():
        p = p / TABLE_JSONL
    with p.open(encoding="utf-8") as f:
        return [json.loads(line) for line in f if line.strip()]


def read_journal(path: Path) -> dict[int, dict]:
    """Journal entries by case (the last entry of a case wins; a torn last line is ignored)."""
    out: dict[int, dict] = {}
    if not path.exists():
        return out
    with path.open(encoding="utf-8") as f:
        for line in f:
            try:
                e = json.loads(line)
            except json.JSONDecodeError:
                continue  # the line being written when the sweep was stopped
            if isinstance(e, dict) and isinstance(e.get("case"), int):
                out[e["case"]] = e
    return out


# ----------------------------------------------------------------------------------------
# running a sweep
# ----------------------------------------------------------------------------------------
@dataclass
class SweepOutcome:
    out_dir: Path
    n_cases: int
    ran: int
    skipped: int
    failed: int
    wall_s: float
    executor: str
    table: list[dict]
    files: list[Path]


def run_sweep(
    sweep: str | Path | Sweep,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    dask: str | None = None,
    mcap: bool = False,
    resume: bool = False,
    progress: bool = False,
) -> SweepOutcome:
    """Run every case (or, with ``resume``, those not yet ok) and write the table into ``out_dir``."""
    sw = sweep if isinstance(sweep, Sweep) else load_sweep(sweep)
    out = Path(out_dir)
    cases = expand(sw)
    journal = out / JOURNAL
    done = _previous(journal, cases, resume)
    try:
        out.mkdir(parents=True, exist_ok=True)
        if mcap:
            (out / "cases").mkdir(exist_ok=True)
    except OSError as e:
        raise SweepRunError(f"cannot create the output directory {out}: {e}") from None
    width = max(4, len(str(len(cases) - 1)))
    todo = [c for c in cases if c.index not in done]
    tasks = [(sw.scenario, c.overrides, c.index, c.seed, str((out / "cases" / f"case_{c.index:0{width}d}.mcap").resolve()) if mcap else None)
             for c in todo]
    executor = f"dask {dask}" if dask else f"local processes x{workers or os.cpu_count() or 1}"
    results = dask_results(tasks, dask, workers) if dask else local_results(tasks, workers)
    by_case = {c.index: c for c in cases}
    t0 = time.perf_counter()
    ran = failed = 0
    bar = _bar(len(cases), len(cases) - len(todo), progress)
    try:
        with journal.open("a", encoding="utf-8") as jf:
            for r in results:
                c = by_case[r["case"]]
                r.update(overrides=c.overrides, varied=_strict(c.varied))
                jf.write(json.dumps(r, allow_nan=False) + "\n")
                jf.flush()
                os.fsync(jf.fileno())
                ran += 1
                failed += r["status"] != "ok"
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(failed=failed, refresh=False)
    finally:
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - t0
        entries = read_journal(journal)
        rows = [row for c in cases if c.index in entries for row in table_rows(entries[c.index], sw.varied_keys)]
        files = write_table(rows, out)
        _write_manifest(out / MANIFEST, sw, len(cases), ran, len(done), failed, wall, executor)
    return SweepOutcome(out, len(cases), ran, len(done), failed, wall, executor, rows, files)


def _previous(journal: Path, cases: list[Case], resume: bool) -> set[int]:
    """Cases already done (status ok) in an existing journal; checks it is the same sweep."""
    if not journal.exists() or not read_journal(journal):  # nothing finished there yet
        return set()
    if not resume:
        raise QuadformError(f"{journal.parent} already holds a sweep ({JOURNAL}); pass --resume to continue it, or choose another --out")
    _drop_torn_line(journal)
    done = set()
    for k, e in read_journal(journal).items():
        if k >= len(cases) or e.get("overrides") != cases[k].overrides:
            raise QuadformError(f"--resume: {journal} was written by a different sweep (case {k} has other overrides); "
                                "choose another --out")
        if e.get("status") == "ok":
            done.add(k)
    return done


def _drop_torn_line(journal: Path) -> None:
    """Cut a last line without its newline (the sweep was stopped while writing it)."""
    data = journal.read_bytes()
    if data and not data.endswith(b"\n"):
        with journal.open("r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def _bar(total: int, initial: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: the process pool forks after this
    return tqdm(total=total, initial=initial, unit="case", file=sys.stderr, postfix={"failed": 0})


def _write_manifest(path: Path, sw: Sweep, n: int, ran: int, skipped: int, failed: int, wall: float, executor: str) -> None:
    from . import __version__

    data = {"sweep": str(Path(sw.file).resolve()), "name": sw.name, "scenario": sw.scenario, "seed": sw.seed,
            "n_cases": n, "varied": sw.varied_keys, "group_by": sw.group_keys, "ran": ran, "skipped": skipped,
            "failed": failed, "executor": executor, "wall_s": round(wall, 3),
            "cases_per_s": round(ran / wall, 3) if wall > 0 and ran else None, "quadform_version": __version__}
    _atomic(path, lambda f: f.write(json.dumps(data, indent=2) + "\n"))


# ----------------------------------------------------------------------------------------
# report
# ----------------------------------------------------------------------------------------
def sweep_report(table: Sequence[dict] | str | Path, group_by: Sequence[str] | None = None) -> str:
    """Aggregated figures of a sweep table: per group (parameter values) and follower, the
    rms_e1_ss mean/max, min(l_min - r_a), min(r_c - l_max), unsafe and failed runs.

    ``group_by``: the keys to group by (default: varied-key columns -- names with a dot -- whose
    values are scalars taking at most 20 distinct values).
    """
    rows = read_table(table) if isinstance(table, (str, Path)) else list(table)
    if not rows:
        return "sweep: empty table"
    keys = list(group_by) if group_by is not None else _discrete_keys(rows)
    cases = {r["case"] for r in rows}
    failed = {r["case"] for r in rows if r.get("status") != "ok"}
    unsafe = {r["case"] for r in rows if r.get("safe") is False}
    lines = [(f"sweep: {len(cases)} cases, {len(cases) - len(failed)} ok, {len(failed)} failed, {len(unsafe)} unsafe "
              "(a follower with l <= r_a or l >= r_c at a logged sample)")]
    header = ["group", "follower", "runs", "rms_e1_ss mean", "rms_e1_ss max", "min l-r_a", "min r_c-l", "unsafe", "failed"]
    table_lines = [header]
    for label, group in _groups(rows, keys):
        for follower in dict.fromkeys(r.get("follower", "") for r in group):
            table_lines.append([label, follower or "-", *_aggregate([r for r in group if r.get("follower", "") == follower])])
    lines += _align(table_lines)
    margins = [(m, r["case"], r.get("follower")) for r in rows for m in _margins(r) if m is not None]
    if margins:
        m, case, follower = min(margins)
        lines.append(f"smallest safety margin: {m:.4g} m (case {case}, follower {follower})")
    errors = {r["case"]: r.get("error") for r in rows if r.get("status") != "ok"}
    for case, error in list(errors.items())[:5]:
        lines.append(f"failed case {case}: {error}")
    if len(failed) > 5:
        lines.append(f"... and {len(failed) - 5} more failed cases")
    return "\n".join(lines)


def _discrete_keys(rows: Sequence[dict]) -> list[str]:
    keys = [k for k in columns(rows) if "." in k]
    return [k for k in keys if all(not isinstance(r.get(k), (list, dict)) for r in rows)
            and len({json.dumps(r.get(k)) for r in rows}) <= 20]


def _groups(rows: Sequence[dict], keys: Sequence[str]) -> list[tuple[str, list[dict]]]:
    if not keys:
        return [("all", list(rows))]
    groups: dict[str, list[dict]] = {}
    for r in rows:
        label = ", ".join(f"{k}={format_value(r.get(k))}" for k in keys)
        groups.setdefault(label, []).append(r)
    return list(groups.items())


def _aggregate(rows: Sequence[dict]) -> list[str]:
    rms = [r["rms_e1_ss"] for r in rows if isinstance(r.get("rms_e1_ss"), (int, float))]
    lo = [r["l_min"] - r["r_a"] for r in rows if _nums(r, "l_min", "r_a")]
    hi = [r["r_c"] - r["l_max"] for r in rows if _nums(r, "l_max", "r_c")]
    return [str(len(rows)), _f(np.mean(rms) if rms else None), _f(max(rms) if rms else None), _f(min(lo) if lo else None),
            _f(min(hi) if hi else None), str(sum(r.get("safe") is False for r in rows)),
            str(sum(r.get("status") != "ok" for r in rows))]


def _nums(r: dict, *keys: str) -> bool:
    return all(isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool) for k in keys)


def _margins(r: dict) -> list[float | None]:
    return [r["l_min"] - r["r_a"] if _nums(r, "l_min", "r_a") else None, r["r_c"] - r["l_max"] if _nums(r, "l_max", "r_c") else None]


def _f(x: Any) -> str:
    return "-" if x is None else f"{float(x):.4g}"


def _align(table: list[list[str]]) -> list[str]:
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    return ["  " + "  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))) for row in table]


def write_sweep_plot(table: Sequence[dict] | str | Path, out_dir: str | Path, group_by: Sequence[str] | None = None) -> Path | None:
    """A PNG: rms_e1_ss per group (parameter value), or for random sweeps a histogram of the
    safety margins l_min - r_a and r_c - l_max. Returns the path, or None if nothing to plot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = read_table(table) if isinstance(table, (str, Path)) else list(table)
    keys = list(group_by) if group_by is not None else _discrete_keys(rows)
    fig = Figure(figsize=(7, 4.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    has_rms = any(isinstance(r.get("rms_e1_ss"), (int, float)) for r in rows)
    if keys and has_rms:
        path = Path(out_dir) / "sweep_rms_e1_ss.png"
        _plot_groups(ax, rows, keys)
    elif any(m is not None for r in rows for m in _margins(r)):
        path = Path(out_dir) / "sweep_margins.png"
        _plot_margins(ax, rows)
    else:
        return None
    fig.tight_layout()
    fig.savefig(path)
    return path


def _plot_groups(ax: Any, rows: Sequence[dict], keys: Sequence[str]) -> None:
    groups = _groups(rows, keys)
    first = [g[0].get(keys[0]) for _, g in groups]
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in first) and len(set(first)) == len(first)
    xs = [float(v) for v in first if v is not None] if numeric else [float(i) for i in range(len(groups))]
    for follower in dict.fromkeys(r.get("follower", "") for r in rows):
        ys = [[r["rms_e1_ss"] for r in g if r.get("follower", "") == follower and isinstance(r.get("rms_e1_ss"), (int, float))]
              for _, g in groups]
        mean = [float(np.mean(y)) if y else np.nan for y in ys]
        ax.plot(xs, mean, "o-", label=follower or "run")
        for x, y in zip(xs, ys):
            ax.plot([x] * len(y), y, ".", color="0.6")
    if numeric:
        ax.set_xlabel(keys[0] if len(keys) == 1 else f"{keys[0]} (with {', '.join(keys[1:])})")
    else:
        ticks = ["\n".join(format_value(g[0].get(k)) for k in keys) for _, g in groups]
        ax.set_xticks(xs, ticks, fontsize=7)
        ax.set_xlabel(" / ".join(keys), fontsize=8)
    ax.set_ylabel("RMS of e1 at steady state (rms_e1_ss)")
    ax.grid(True, alpha=0.3)
    ax.legend()


def _plot_margins(ax: Any, rows: Sequence[dict]) -> None:
    lo = [m for r in rows if (m := _margins(r)[0]) is not None]
    hi = [m for r in rows if (m := _margins(r)[1]) is not None]
    bins = min(50, max(5, int(math.sqrt(max(len(lo), len(hi))))))
    ax.hist(lo, bins=bins, alpha=0.6, label="l_min - r_a (collision margin)")
    ax.hist(hi, bins=bins, alpha=0.6, label="r_c - l_max (range margin)")
    ax.axvline(0.0, color="k", lw=1)
    ax.set_xlabel("safety margin [m] (< 0: unsafe)")
    ax.set_ylabel("runs x followers")
    ax.legend()
