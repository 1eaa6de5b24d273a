"""The sweep file: a base scenario and what varies, parsed and checked against the scenario.

A sweep file (YAML; JSON Schema: ``quadform.sweep.schema``, ``quadform schema --sweep``) names a base scenario and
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
      design: sobol                    # pseudo (default) | sobol | lhs: quasi-random rows (sweep/design.py)
      same_draws: true                 # every grid/zip point takes the same n draws (default false)
      f1.plant.p0: {uniform_ball: {center: leader.p, radius: 15}}
      f1.plant.q0: {uniform: [[-0.1, -0.1, 0], [0.1, 0.1, 0]]}
      f*.d.amplitude: {uniform: [0.5, 1.5], size: 3}
      f1.plant.m: {factor: [0.9, 1.1]}
    seed_keys: [f1.d.seed]             # set to the case seed (mod 2**31), e.g. random disturbances
    solo: true                         # each follower of the formation: section runs on its own (uncensored)
    constraints:                       # random draws that violate one are drawn again
      - distance: {between: [leader.p, f1.plant.p], within: [f1.sensor.r_a, f1.sensor.r_c]}
      - value: {of: f*.plant.p0, index: 2, min: 0}

Cases are the product grid x zip x random: ``case = (g * n_zip + z) * n_random + r``. A sweep
with none of the three has one case (the base scenario with ``set``); one with more than
``MAX_CASES`` (100000) is refused at once, naming the key that makes it large (``random.n``).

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

* ``distance: {between: [A, B], within: [lo, hi]}`` -- lo < |A - B| < hi (open interval).
* ``value: {of: A, index: i, min: lo, max: hi}`` -- lo <= A[i] <= hi (inclusive; ``index``
  optional: every component; ``min``/``max`` each optional).

Seeds: case k uses ``seed_k = SeedSequence(seed, spawn_key=(k,)).generate_state(1, uint64) >> 1``
and draws with ``numpy.random.default_rng(seed_k)`` in the order of the keys in the file, so a
case is reproducible on its own (``case_at(sweep, k)``, or ``draw_case(sweep, k, seed_k)``).
"""
from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import QuadformError, ScenarioError
from .draws import _draw, _evaluate
from .errors import SweepError
from .values import _one_line, _plain, format_value

TOP_KEYS = ("scenario", "name", "description", "seed", "set", "grid", "zip", "random", "constraints", "seed_keys", "solo")
RANDOM_KEYS = ("n", "seed", "max_tries", "design", "same_draws")
DISTRIBUTIONS = ("uniform", "normal", "choice", "uniform_ball", "factor")
CONSTRAINTS = ("distance", "value")
#: at most this many cases per sweep (grid x zip x random.n), checked before any case is drawn.
#: The bound is memory: at the end every journal entry (1.5-3 KB on disk) is read back to write
#: the table, ~7-10 KB per case in memory, so 1e5 cases need ~1 GB and 1e6 would need ~10 GB.
#: 1e5 runs of Section IV-A are also 2-9 core-hours (0.07-0.3 core-s each), and 100 times the
#: paper-sized Monte Carlo study (1000 cases). Larger studies: several sweeps, different seeds.
MAX_CASES = 100_000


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
    design: str = "pseudo"  # or sobol | lhs: the random cases are the rows of one design (sweep/design.py)
    same_draws: bool = False  # random.same_draws: every grid/zip point takes the same n draws (seed of case k mod n)
    solo: bool = False  # solo: each formation follower of a case runs on its own (sweep/solo.py)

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
class _Loc:
    file: str

    def err(self, msg: str, node: Any = None, key: Any = None) -> SweepError:
        from ..yamlio import origin

        if isinstance(node, _Item):  # a list item: where the list's layer wrote it
            node, key = node.parent, node.index
        f, line = origin(node, key)  # the layer (file) that wrote the value
        return SweepError(msg, f or self.file, line or None)


def load_sweep(path: str | Path) -> Sweep:
    """Parse and check a sweep file; every error is a one-line ``SweepError`` at its line."""
    from ..layering import load_layers
    from ..shipped import find_scenario
    from ..yamlio import LDict

    p = Path(path)
    if not p.exists() and find_scenario(str(path)) is not None:
        p = find_scenario(str(path))  # type: ignore[assignment]  # a shipped sweep, by name
    file = str(p)
    if not p.is_file():
        raise SweepError("no such sweep file" if not p.exists() else "not a file", file)
    try:
        doc = load_layers(p, find_scenario)  # the scenario loader's front-end: extends, use, merge keys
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
    sweep.solo = _flag(doc, "solo", loc)
    _random(doc, loc, sweep)
    sweep.lines = _key_lines(doc)
    _check_zip(doc, loc, sweep)
    _check_size(doc, loc, sweep)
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
    from ..shipped import find_scenario
    from ..yamlio import origin

    wrote = origin(doc, "scenario")[0]  # relative to the file (layer) that names it
    base = Path(wrote).resolve().parent if wrote and not wrote.startswith("<") else p.resolve().parent
    path = (base / s).resolve()
    if not path.is_file() and find_scenario(s) is not None:
        path = find_scenario(s)  # type: ignore[assignment]  # a shipped scenario, by name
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
    from ..scenario import parse_override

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
        from ..scenario import parse_override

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


def _check_size(doc: dict, loc: _Loc, sweep: Sweep) -> None:
    parts: list[tuple[str, float, Any, str]] = []
    if sweep.grid:
        parts.append(("grid", math.prod(len(v) for v in sweep.grid.values()), doc, "grid"))
    if sweep.zipped:
        parts.append(("zip", len(next(iter(sweep.zipped.values()))), doc, "zip"))
    if sweep.n_random:
        parts.append(("random.n", sweep.n_random, doc["random"], "n"))
    if sweep.n_cases > MAX_CASES:
        name, _, node, key = max(parts, key=lambda part: part[1])
        raise loc.err(_too_many([(p[0], p[1]) for p in parts], blame=name), node, key)


def _too_many(parts: list[tuple[str, float]], blame: str | None = None) -> str:
    """``random.n: 1000000000000 cases, more than the limit of ...`` (``parts``: the factors)."""
    def count(x: float) -> str:
        return str(int(x)) if math.isfinite(x) and x == int(x) else f"{x:g}"

    total = count(math.prod(x for _, x in parts))
    what = f"{total} cases" if len(parts) == 1 else f"{' x '.join(f'{name} {count(x)}' for name, x in parts)} = {total} cases"
    return (f"{blame or parts[0][0]}: {what}, more than the limit of {MAX_CASES} cases per sweep "
            "(quadform.sweep.spec.MAX_CASES); split the study into sweeps with different seeds")


def _count(n: int | float | str) -> float:
    """The value of a case count written as a number or an expression (-1 if it is neither)."""
    from ..yamlio import eval_number

    try:
        return float(eval_number(n) if isinstance(n, str) else n)
    except (ValueError, OverflowError):
        return -1.0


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
    if isinstance(n, (int, float, str)) and not isinstance(n, bool) and _count(n) > MAX_CASES:  # also 1e12, a string in YAML
        raise loc.err(_too_many([("random.n", _count(n))]), r, "n")
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        node, key = (r, "n") if "n" in r else (doc, "random")
        raise loc.err(f"random: 'n' (number of draws) must be an integer >= 1, got {n!r}", node, key)
    tries = r.get("max_tries", 1000)
    if isinstance(tries, bool) or not isinstance(tries, int) or tries < 1:
        raise loc.err(f"random: 'max_tries' must be an integer >= 1, got {tries!r}", r, "max_tries")
    sweep.n_random, sweep.max_tries = n, tries
    sweep.draws = [_dist(k, v, r, loc) for k, v in r.items() if k not in RANDOM_KEYS]
    sweep.design = _design(r, loc, sweep.draws)
    sweep.same_draws = _flag(r, "same_draws", loc, "random: ")


def _flag(node: dict, key: str, loc: _Loc, where: str = "") -> bool:
    value = node.get(key, False)
    if not isinstance(value, bool):
        raise loc.err(f"{where}{key!r} must be true or false, got {value!r}", node, key)
    return value


def _design(r: dict, loc: _Loc, draws: list[Dist]) -> str:
    from .design import DESIGNS

    kind = r.get("design", "pseudo")
    if kind not in DESIGNS:
        raise loc.err(f"random: 'design' must be one of {', '.join(DESIGNS)}, got {kind!r}", r, "design")
    ball = next((d for d in draws if d.kind == "uniform_ball"), None)
    if kind != "pseudo" and ball is not None:
        raise loc.err(f"random: design {kind} does not apply to uniform_ball ({ball.key}); use uniform draws or "
                      "design: pseudo", r, "design")
    return kind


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
    from ..yamlio import eval_number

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
    from ..yamlio import eval_number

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


def _fixed_origin(fixed: Any, name: str) -> tuple[Any, Any]:
    """(node, key) of the override of ``name`` in the sweep's ``set:`` (a mapping or a list)."""
    if isinstance(fixed, dict) and name in fixed:
        return fixed, name
    if isinstance(fixed, list):
        for i, item in enumerate(fixed):
            if isinstance(item, str) and item.partition("=")[0].strip() == name:
                return fixed, i
    return fixed, None


def _try_load(sweep: Sweep, overrides: list[str], node: Any, key: Any, where: str) -> Any:
    from ..scenario import load_scenario

    try:
        return load_scenario(sweep.scenario, overrides)
    except ScenarioError as e:
        detail = re.sub(r"^--set [^:]*: ", "", e.reason) if e.file == "--set" else str(e)
        if e.file and e.file.startswith("--set ") and key == "set" and isinstance(node, dict):
            # one of the fixed overrides is at fault: located at its own line of 'set:'
            node, key = _fixed_origin(node.get("set"), e.file[len("--set "):].partition("=")[0])
            detail = f"{e.file[len('--set '):]}: {e.reason}"
        raise _Loc(sweep.file).err(f"{where}: {' '.join(detail.split())}", node, key) from None
    except QuadformError as e:
        raise _Loc(sweep.file).err(f"{where}: {_one_line(e)}", node, key) from None

