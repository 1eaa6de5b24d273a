"""A sweep's case as a patch of a scenario already loaded in the worker (issue 14: reuse the built diagram).

The cases of a sweep differ from one another in the values of a few block parameters
(``f1.plant.m=0.51``); loading each whole -- its layers merged, every block built, the diagram
flattened and ordered -- costs as much as a short run. ``load_case`` keeps, per thread, the
last whole loads of a file by their override keys (the *bases*); a case with the same keys is
``patched`` from its base: only the blocks whose values differ are built again, as the loader
would have built them -- the keyword arguments of their ``Recipe`` plus the case's values
(through ``_numeric``, as ``param_values``). They go into a copy of the base's diagram, the
sections load again on the new diagram and the metadata is recomputed, so the run and its log
are those of the whole load (tests/sweep/test_patch.py: the same MCAP bytes, case by case, for
the shipped Monte Carlo files, solo runs included).

Whatever it cannot show to be the same as the whole load is loaded whole: other keys, a
changed value that replaces a block (a mapping), an override after a changed one that replaces
blocks or sets the same parameter, a block whose ports, state or events would change, or a
file of the scenario edited since the base was loaded. An FMU block the case leaves as it is
is the base's own block, its FMU file read, extracted and its library loaded once for all the
cases of the thread (each run instantiates it afresh, ``FmuBlock.start``; the runs of a thread
follow one another, so no two share an instance).
"""
from __future__ import annotations

import copy
import dataclasses
import fnmatch
import threading
from collections import OrderedDict
from typing import Any, NamedTuple

from .. import sections
from ..block import Block
from ..diagram import BuiltDiagram, Diagram
from ..layering import cached_unchanged
from ..scenario import TOP_KEYS, BuildRecord, Recipe, Scenario, _meta, _numeric, load_scenario, parse_override

Overrides = "list[str] | dict[str, Any]"
#: per thread: (source, override keys) -> Base, the most recent last
_bases = threading.local()
MAX_BASES = 8


class Base(NamedTuple):
    """A whole load: its overrides as (key, token) pairs (the text after ``=``, or the value of a
    dict's entry), the loaded scenario and, for each override, the (leaf block, parameter) pairs it
    sets -- () for a section's key or a deleted block, None for anything else (a replaced block)
    -- and whether another value of it can be patched: it sets parameters, and no later override
    replaces blocks or sets one of the same parameters."""

    items: tuple[tuple[str, Any], ...]
    scenario: Scenario
    targets: tuple[tuple[tuple[str, str], ...] | None, ...]
    patchable: tuple[bool, ...]


def load_case(source: str, overrides: Overrides) -> Scenario:
    """``load_scenario(source, overrides)``: patched from this thread's base of the same file and
    override keys where the case differs from it only in block parameters, else loaded whole."""
    items = _items(overrides)
    bases = getattr(_bases, "by_keys", None)
    if bases is None:
        bases = _bases.by_keys = OrderedDict()
    keys = (source, tuple(k for k, _ in items))
    base = bases.get(keys)
    sc = patched(base, items) if base is not None else None
    if sc is not None:
        bases.move_to_end(keys)
        return sc
    sc = load_scenario(source, overrides)
    new = base_of(items, sc)
    if new is not None:
        bases[keys] = new
        bases.move_to_end(keys)
        while len(bases) > MAX_BASES:
            bases.popitem(last=False)
    return sc


def _items(overrides: Overrides) -> tuple[tuple[str, Any], ...]:
    if isinstance(overrides, dict):
        return tuple(overrides.items())
    return tuple((k.strip(), raw) for k, _, raw in (o.partition("=") for o in overrides))


def _value(token: Any) -> Any:
    return parse_override("x=" + token)[1] if isinstance(token, str) else token


def base_of(items: tuple[tuple[str, Any], ...], sc: Scenario) -> Base | None:
    """The Base of a whole load, or None where no case can be patched from it."""
    if sc.build is None:
        return None
    try:
        targets = tuple(_targets(k, _value(t), sc) for k, t in items)
    except Exception:  # noqa: BLE001 - a value the loader took; here it only means "not a parameter"
        return None
    patchable = tuple(bool(t) and not any(u is None or set(t) & set(u) for u in targets[i + 1:])
                      for i, t in enumerate(targets))
    return Base(items, sc, targets, patchable)


def patched(base: Base, items: tuple[tuple[str, Any], ...]) -> Scenario | None:
    """The scenario the whole load of ``items`` would give, built from ``base``; None where the
    case differs from the base by more than block parameters (module docstring)."""
    if not cached_unchanged(base.scenario.file):
        return None
    values: dict[str, dict[str, Any]] = {}
    for i, ((key, token), (_, old)) in enumerate(zip(items, base.items)):
        if _same(token, old):
            continue
        if not base.patchable[i]:
            return None
        value = _value(token)
        if isinstance(value, dict):
            return None
        for path, name in base.targets[i]:  # type: ignore[union-attr]
            values.setdefault(path, {})[name] = value
    try:
        return _rebuilt(base.scenario, values)
    except Exception:  # noqa: BLE001 - whatever a block refuses, the whole load reports where
        return None


def _same(a: Any, b: Any) -> bool:
    try:
        return type(a) is type(b) and bool(a == b)
    except Exception:  # noqa: BLE001 - e.g. arrays: not known to be the same
        return False


def param_targets(key: str, value: Any, sc: Scenario) -> tuple[tuple[str, str], ...] | None:
    """The (leaf block, parameter) pairs that ``key=value`` sets in ``sc``; None where it is not
    (only) block parameters."""
    hits = _targets(key, value, sc) if sc.build is not None else None
    return hits or None


def rebuild(base: Scenario, path: str, values: dict[str, Any]) -> Any:
    """Leaf block ``path`` of ``base`` built again as the loader built it, with ``values`` over its
    recipe's keyword arguments (raises whatever the block raises)."""
    assert base.build is not None
    return _built_block(path, base.build.recipes[path], values, base.built.block(path))[0]


def _built_block(path: str, r: Recipe, new: dict[str, Any], like: Any) -> tuple[Any, Recipe]:
    """Leaf ``path`` built from recipe ``r`` with the ``new`` values; ``like``: the block built from
    ``r`` itself, whose resolved parameters the unchanged ones are (``Block.with_changed_params``)."""
    specs = {s.name: s for s in r.cls.params}
    changed = {k: _numeric(v, specs[k]) for k, v in new.items()}
    kwargs = {**r.kwargs, **changed}
    name = path.rpartition(".")[2]
    if r.sample_time is None and r.cls.__init__ is Block.__init__ and type(like) is r.cls and like.name == name:
        block = r.cls.with_changed_params(like, name, changed)
    else:
        block = r.cls(name, **kwargs)
    if r.sample_time is not None:
        from ..sampled import sampled

        block = sampled(block, r.sample_time)
    block.type_label = r.type_label
    return block, Recipe(r.cls, kwargs, r.sample_time, r.type_label)


def _targets(key: str, value: Any, sc: Scenario) -> tuple[tuple[str, str], ...] | None:
    """What ``key=value`` sets: the (leaf block, parameter) pairs of ``head.rest.param`` (the head a
    glob over top-level names, as ``layering.override_layer``); () for a section's key or a
    block's deletion (``blocks.NAME: {$delete: true}``, solo runs); None for anything else."""
    path, _, name = key.rpartition(".")
    head, dot, rest = path.partition(".")
    tops = {p.partition(".")[0] for p, _ in sc.built.blocks}
    first = head or key
    if first in (*TOP_KEYS, *sections.registered()) and first not in tops:
        if first == "blocks" and (path != "blocks" or value != {"$delete": True}):
            return None
        return ()
    if not path or isinstance(value, dict):
        return None
    assert sc.build is not None
    hits = tuple(p for p in sc.build.recipes if fnmatch.fnmatchcase(p.partition(".")[0], head)
                 and p.partition(".")[2] == rest and bool(p.partition(".")[1]) == bool(dot))
    if not hits or any(name not in {s.name for s in sc.build.recipes[p].cls.params} for p in hits):
        return None
    return tuple((p, name) for p in hits)


def _rebuilt(base: Scenario, values: dict[str, dict[str, Any]]) -> Scenario | None:
    assert base.build is not None
    recipes = dict(base.build.recipes)
    blocks = dict(base.built.blocks)
    for path, new in values.items():
        block, recipes[path] = _built_block(path, recipes[path], new, blocks[path])
        if _shape(block) != _shape(blocks[path]):
            return None
        blocks[path] = block
    diagram = _replaced(base.diagram, {tuple(path.split(".")): blocks[path] for path in values})
    built = BuiltDiagram(base.built.name, [(p, blocks[p]) for p, _ in base.built.blocks], dict(base.built.drivers),
                         dict(base.built.aliases))
    loaded = sections.load_all(base.doc, base.build.ctx, built, reserved=TOP_KEYS)
    sc = Scenario(base.name, base.file, base.text, base.doc, diagram, built, dataclasses.replace(base.options),
                  list(base.log_ports), loaded, build=BuildRecord(base.build.ctx, recipes))
    sc.meta = _meta(sc, (base.meta, {p for p, _ in built.blocks if p not in values}))
    return sc


def _shape(b: Any) -> tuple:
    """What the built diagram, its order and the engine rely on, besides the parameters."""
    ports = lambda qs: [(q.name, q.shape, q.unit, q.kind, q.enum) for q in qs]  # noqa: E731
    return (type(b), ports(b.inputs), ports(b.outputs), b.feedthrough, b.x0.shape, b.state_names, b.sample_time,
            b.indicator_names, b.needs_step_completed, b.has_time_events, b.events_at_start)


def _replaced(d: Diagram, leaves: dict[tuple[str, ...], Any]) -> Diagram:
    """A copy of ``d`` with the leaves at the given paths replaced (each diagram along the way copied once)."""
    if not leaves:
        return d
    out = copy.copy(d)
    out.elements = dict(d.elements)
    inner: dict[str, dict[tuple[str, ...], Any]] = {}
    for parts, block in leaves.items():
        if len(parts) == 1:
            out.elements[parts[0]] = block
        else:
            inner.setdefault(parts[0], {})[parts[1:]] = block
    for name, sub in inner.items():
        out.elements[name] = _replaced(d.elements[name], sub)
    return out
