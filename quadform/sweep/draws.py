"""The cases of a sweep: grid x zip x random, the seed of each case, its draws and constraints.

Case ``k`` is ``(g * n_zip + z) * n_random + r``; its seed is
``SeedSequence(seed, spawn_key=(k,)).generate_state(1, uint64) >> 1`` and it draws with
``numpy.random.default_rng(seed_k)`` in the order of the keys in the file, redrawing until every
constraint holds -- so a case is reproducible on its own (``case_at``, ``draw_case``).
"""
from __future__ import annotations

import fnmatch
import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import QuadformError
from .errors import SweepError
from .values import _tolist, format_value

if TYPE_CHECKING:
    from .spec import Constraint, Dist, Sweep


@dataclass
class Case:
    index: int
    seed: int
    overrides: list[str]
    varied: dict[str, Any]


def case_seed(sweep_seed: int, index: int) -> int:
    """The seed of case ``index`` (63 bits, independent of every other case)."""
    ss = np.random.SeedSequence(sweep_seed, spawn_key=(index,))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def seed_of(sweep: Sweep, k: int) -> int:
    """The seed of case ``k`` of ``sweep``: ``case_seed(seed, k)``, or with ``random.same_draws``
    that of ``k mod n`` (every grid/zip point draws the same n cases)."""
    n = sweep.n_random
    return case_seed(sweep.seed, k % n if (getattr(sweep, "same_draws", False) and n) else k)


def expand(sweep: Sweep) -> list[Case]:
    """Every case of the sweep, in order."""
    return [case_at(sweep, k) for k in range(sweep.n_cases)]


def case_at(sweep: Sweep, k: int) -> Case:
    """Case ``k`` alone (the same as ``expand(sweep)[k]``)."""
    if not 0 <= k < sweep.n_cases:
        raise IndexError(f"case {k}: the sweep has {sweep.n_cases} cases")
    seed = seed_of(sweep, k)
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
    for i in range(sweep.max_tries):
        source = _design_row(sweep, k, det) if i == 0 and getattr(sweep, "design", "pseudo") != "pseudo" else rng
        drawn = {d.key: _draw(d, source, sweep, det) for d in sweep.draws}
        if not sweep.constraints:
            return drawn
        sc = _patched(sweep, det, drawn) if FAST_CONSTRAINTS else None
        try:
            ok = sc is not None and all(_satisfied(c, sc, sweep) for c in sweep.constraints)
        except _Refused:
            sc = None
        if sc is None:
            sc = _load_or_none(sweep.scenario, tuple(det + [f"{key}={format_value(v)}" for key, v in drawn.items()]))
            if sc is None:  # the run will fail and be recorded with the loader's error
                return drawn
            ok = all(_satisfied(c, sc, sweep) for c in sweep.constraints)
        if ok:
            return drawn
    failing = next(c for c in sweep.constraints if not _satisfied(c, sc, sweep))
    raise SweepError(f"case {k}: no draw in {sweep.max_tries} tries satisfied the constraint {failing.text}", sweep.file, failing.line)


#: check a draw's constraints on the base scenario with only the drawn blocks rebuilt (``_patched``)
FAST_CONSTRAINTS = True


class _Refused(Exception):
    """A drawn block that its parameters cannot rebuild: the draw is checked on a whole load."""


class _Patched:
    """The base scenario (the case's deterministic overrides) with the blocks that the drawn keys
    set rebuilt, when a constraint reads them, from their recipe plus the drawn values (as
    ``patch.py`` rebuilds a case's blocks): what a constraint reads (a block's parameter, or an
    output that depends on no input, at the start time) is the same as in the fully loaded
    scenario, without loading it once per redraw (tests/sweep: same draws)."""

    def __init__(self, base: Any, values: dict[str, dict[str, Any]], key: tuple[str, tuple[str, ...]]) -> None:
        self.options, self._base, self._values = base.options, base, values
        self.key = key  # (scenario, deterministic overrides): the base's, for _base_ref
        self._rebuilt: dict[str, Any] = {}
        self.refs: dict[str, np.ndarray] = {}  # _ref_value of the rebuilt blocks, by reference (a draw's constraints read a plant's p twice)
        self.built = self
        self.aliases = base.built.aliases
        self.blocks = base.built.blocks  # the paths (what the constraints' globs bind to) are the base's

    def block(self, path: str) -> Any:
        if path not in self._values:
            return self._base.built.block(path)
        if path not in self._rebuilt:
            from .patch import rebuild

            try:
                self._rebuilt[path] = rebuild(self._base, path, self._values[path])
            except Exception as e:  # noqa: BLE001 - whatever the block refuses, the full load reports
                raise _Refused(path) from e
        return self._rebuilt[path]


def _patched(sweep: Sweep, det: list[str], drawn: dict[str, Any]) -> _Patched | None:
    """``_Patched`` for a draw whose every key is a parameter of native blocks of the base
    (``head.rest.param``, the head a glob over top-level names, as ``--set``), else None."""
    try:
        base = _base(sweep, det)
    except QuadformError:
        return None
    values: dict[str, dict[str, Any]] = {}
    for key, value in drawn.items():
        hits = None if isinstance(value, dict) else _drawn_targets(sweep.scenario, tuple(det), key)
        if hits is None:
            return None
        for p, name in hits:
            values.setdefault(p, {})[name] = value
    return _Patched(base, values, (sweep.scenario, tuple(det)))


@functools.lru_cache(maxsize=256)
def _drawn_targets(scenario: str, det: tuple[str, ...], key: str) -> tuple[tuple[str, str], ...] | None:
    """The (native leaf block, parameter) pairs a drawn ``key`` sets in the base, else None."""
    from .patch import param_targets

    base = _load_cached(scenario, det)
    hits = param_targets(key, 0.0, base)
    if hits is None or any(type(base.built.block(p)).__module__.startswith("quadform.fmu") for p, _ in hits):
        return None
    return hits


def _design_row(sweep: Sweep, k: int, det: list[str]) -> Any:
    """Row ``k mod n`` of the sweep's quasi-random design, in place of a generator (``design.py``)."""
    from .design import DesignRow, _Counter, design

    counter = _Counter()
    for d in sweep.draws:
        _draw(d, counter, sweep, det)  # type: ignore[arg-type]
    return DesignRow(design(sweep.design, sweep.seed, sweep.n_random, counter.n)[k % sweep.n_random])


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
        center = _base_ref(sweep.scenario, tuple(det), center_ref, sweep.file, d.line) if isinstance(center_ref, str) else center_ref
        center = np.atleast_1d(np.asarray(center, dtype=float))
        u = rng.standard_normal(center.size)
        u /= np.linalg.norm(u) or 1.0
        n = center.size
        r = rng.uniform(r0**n, r1**n) ** (1.0 / n)
        return _tolist(center + r * u)
    a, b = d.args
    if d.kind == "factor":
        nominal = _nominal(sweep.scenario, tuple(det), d.key, sweep.file, d.line)
        return _tolist(nominal * rng.uniform(a, b, size=np.shape(nominal) or None))
    shape: tuple[int, ...] | None = (d.size,) if d.size else np.broadcast_shapes(a.shape, b.shape) or None
    value = rng.uniform(a, b, size=shape) if d.kind == "uniform" else rng.normal(a, b, size=shape)
    return _tolist(value)


@functools.lru_cache(maxsize=256)
def _nominal(scenario: str, det: tuple[str, ...], key: str, file: str, line: int) -> np.ndarray:
    """The base's value of the parameter a ``factor`` draw scales (read-only; one per base and key)."""
    sc = _load_cached(scenario, det)
    path, _, name = key.rpartition(".")
    values = [getattr(b.p, name) for p, b in sc.built.blocks if fnmatch.fnmatchcase(p, path) and name in b.p._fields]
    if not values:
        raise SweepError(f"random: {key}: factor needs a block parameter; no block matches {path!r} with a parameter {name!r}", file, line)
    arrays = [np.asarray(v, dtype=float) for v in values]
    if any(a.shape != arrays[0].shape or not np.array_equal(a, arrays[0]) for a in arrays):
        raise SweepError(f"random: {key}: the matching blocks have different nominal values; give one key per block", file, line)
    return _read_only(arrays[0])


@functools.lru_cache(maxsize=256)
def _base_ref(scenario: str, det: tuple[str, ...], ref: str, file: str, line: int) -> np.ndarray:
    """``_ref_value`` on the base scenario (read-only; one per base and reference)."""
    return _read_only(_ref_value(_load_cached(scenario, det), ref, file, line))


def _read_only(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@functools.lru_cache(maxsize=8)
def _load_cached(scenario: str, overrides: tuple[str, ...]) -> Any:
    from ..scenario import load_scenario

    return load_scenario(scenario, list(overrides))


def _base(sweep: Sweep, det: list[str]) -> Any:
    return _load_cached(sweep.scenario, tuple(det))


def _load_or_none(scenario: str, overrides: tuple[str, ...]) -> Any:
    from ..scenario import load_scenario

    try:
        return load_scenario(scenario, list(overrides))
    except QuadformError:
        return None


def _ref_value(sc: Any, ref: str, file: str, line: int) -> np.ndarray:
    """The value of ``block.output`` at the start time, or of ``block.param`` (errors located at
    ``file``:``line``, the sweep file's)."""
    if isinstance(sc, _Patched):
        if sc.built.aliases.get(ref, ref).rpartition(".")[0] not in sc._values:
            return _base_ref(*sc.key, ref, file, line)  # a block the draw leaves as it is
        if ref not in sc.refs:
            v = sc.refs[ref] = _read_ref(sc.built, sc.options.t_start, ref, file, line)
            v.setflags(write=False)  # shared by the constraints that read it
        return sc.refs[ref]
    return _read_ref(sc.built, sc.options.t_start, ref, file, line)


def _read_ref(built: Any, t_start: float, ref: str, file: str, line: int) -> np.ndarray:
    ref = built.aliases.get(ref, ref)
    path, _, name = ref.rpartition(".")
    try:
        block = built.block(path)
    except KeyError:
        blocks = ", ".join(p for p, _ in built.blocks)
        raise SweepError(f"reference {ref!r}: no block {path!r}; blocks are: {blocks}", file, line) from None
    names = [q.name for q in block.outputs]
    if name in names:
        if block.depends_on(name):
            raise SweepError(f"reference {ref!r}: output {name!r} depends on the block's inputs; only outputs that do not "
                             "(a leader's p, a plant's p) or parameters can be evaluated before the run", file, line)
        u = tuple(np.zeros(q.shape) for q in block.inputs)
        value = block.output(t_start, block.x0.copy(), u, block.p)[names.index(name)]
        return np.asarray(value, dtype=float)
    if name in block.p._fields:
        try:
            return np.asarray(getattr(block.p, name), dtype=float)
        except (TypeError, ValueError):
            raise SweepError(f"reference {ref!r}: parameter {name!r} is not numeric", file, line) from None
    raise SweepError(f"reference {ref!r}: block {path!r} has no output or parameter {name!r}; outputs: {', '.join(names)}; "
                     f"parameters: {', '.join(block.p._fields)}", file, line)


def _bindings(c: Constraint, sc: Any) -> list[dict[str, str]]:
    """For glob references: one {pattern: name} per top-level block name that matches."""
    strings = [*c.refs, *(x for x in (c.lo, c.hi) if isinstance(x, str))]
    heads = {s.split(".", 1)[0] for s in strings if any(ch in s.split(".", 1)[0] for ch in "*?[")}
    if not heads:
        return [{}]
    tops = _base_tops(sc.key) if isinstance(sc, _Patched) else _top_names(sc.built.blocks)
    pattern = min(heads)
    return [{h: name for h in heads} for name in tops if fnmatch.fnmatchcase(name, pattern)]


def _top_names(blocks: list[tuple[str, Any]]) -> tuple[str, ...]:
    return tuple(dict.fromkeys(p.split(".", 1)[0] for p, _ in blocks))


@functools.lru_cache(maxsize=256)
def _base_tops(key: tuple[str, tuple[str, ...]]) -> tuple[str, ...]:
    """The top-level block names of a base (a ``_Patched`` scenario's paths are its base's)."""
    return _top_names(_load_cached(*key).built.blocks)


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
        bound = [None if x is None else x if isinstance(x, float) else _scalar(sc, _bind(x, b), sweep.file, c.line)
                 for x in (c.lo, c.hi)]
        vals = [_ref_value(sc, _bind(r, b), sweep.file, c.line) for r in c.refs]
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


def _scalar(sc: Any, ref: str, file: str, line: int) -> float:
    v = _ref_value(sc, ref, file, line)
    if v.size != 1:
        raise SweepError(f"reference {ref!r}: a bound must be a number, but it has {v.size} values", file, line)
    return float(v.reshape(-1)[0])


def _satisfied(c: Constraint, sc: Any, sweep: Sweep) -> bool:
    for value, lo, hi in _evaluate(c, sc, sweep):
        if c.kind == "distance" and not ((lo is None or lo < value) and (hi is None or value < hi)):
            return False
        if c.kind == "value" and ((lo is not None and value < lo) or (hi is not None and value > hi)):
            return False
    return True

