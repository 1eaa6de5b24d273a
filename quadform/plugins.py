"""Hooks through which a domain package plugs into the generic engine.

The engine knows blocks, diagrams, integrators, FMUs, logs and sweeps; it knows nothing of any
application. A domain package (the paper's formation library ``quadform_blocks`` is one) adds
what its application needs through entry points declared in its ``pyproject.toml``::

    [project.entry-points."quadform.blocks"]      # block types usable as ``type:`` in scenarios
    quadrotor = "my_pkg.plant:QuadrotorPlant"

    [project.entry-points."quadform.sections"]    # top-level scenario keys (a Section object)
    formation = "my_pkg.section:FORMATION"

    [project.entry-points."quadform.verbs"]       # CLI verbs: a module with the verb protocol
    report = "my_pkg.report_cli"                  # (see ``quadform.cli``)

    [project.entry-points."quadform.scene"]       # MCAP/Foxglove decorators (a SceneDecorator)
    formation = "my_pkg.scene:FormationScene"

    [project.entry-points."quadform.scenarios"]   # a package whose data files hold scenarios
    paper = "my_pkg.scenarios"

Tests and notebooks may register objects in-process with ``register(group, name, obj)``; such
registrations take precedence over entry points of the same name.
"""
from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

BLOCKS = "quadform.blocks"
SECTIONS = "quadform.sections"
VERBS = "quadform.verbs"
SCENE = "quadform.scene"
SCENARIOS = "quadform.scenarios"
GROUPS = (BLOCKS, SECTIONS, VERBS, SCENE, SCENARIOS)

_local: dict[str, dict[str, Any]] = {g: {} for g in GROUPS}
_loaded: dict[tuple[str, str], Any] = {}


class PluginError(LookupError):
    """A registered hook cannot be loaded (its module fails to import, or names nothing)."""


@dataclass(frozen=True)
class Ref:
    """A registered object not yet imported: ``"package.module:attr"`` (or a module)."""

    group: str
    name: str
    target: str
    dist: str = ""


def register(group: str, name: str, obj: Any) -> None:
    """Register ``obj`` (or a ``"module:attr"`` string) under ``name`` in ``group``, in-process."""
    if group not in _local:
        raise ValueError(f"unknown hook group {group!r}; groups: {', '.join(GROUPS)}")
    _local[group][name] = obj
    _loaded.pop((group, name), None)


def unregister(group: str, name: str) -> None:
    _local[group].pop(name, None)
    _loaded.pop((group, name), None)


def names(group: str) -> dict[str, Ref]:
    """Every name registered in ``group``: in-process first, then entry points (sorted)."""
    out: dict[str, Ref] = dict(_entry_points(group))
    for name, obj in _local[group].items():
        out[name] = Ref(group, name, obj if isinstance(obj, str) else f"<in-process {obj!r}>")
    return dict(sorted(out.items()))


@functools.lru_cache(maxsize=None)
def _entry_points(group: str) -> tuple[tuple[str, Ref], ...]:
    """The installed entry points of ``group``, read once per process (a scan costs ~30 ms)."""
    out: dict[str, Ref] = {}
    for ep in sorted(entry_points(group=group), key=lambda e: e.name):
        dist = getattr(getattr(ep, "dist", None), "name", "") or ""
        out.setdefault(ep.name, Ref(group, ep.name, ep.value, dist))
    return tuple(out.items())


def load(group: str, name: str) -> Any:
    """The object registered as ``name`` in ``group`` (imported on first use).

    Raises KeyError if nothing is registered under that name, PluginError if it fails to load.
    """
    key = (group, name)
    if key in _loaded:
        return _loaded[key]
    if name in _local[group] and not isinstance(_local[group][name], str):
        obj = _local[group][name]
    else:
        ref = names(group).get(name)
        if ref is None:
            raise KeyError(name)
        obj = import_target(ref.target, f"{group} {name!r}")
    _loaded[key] = obj
    return obj


def load_all(group: str) -> dict[str, Any]:
    """Every object of ``group``, loaded, by name."""
    return {name: load(group, name) for name in names(group)}


def import_target(target: str, what: str) -> Any:
    """Import ``"package.module:attr"`` (attr may be dotted) or ``"package.module"``."""
    module_name, _, attr = target.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as e:
        raise PluginError(f"{what}: cannot import module {module_name!r} ({e})") from None
    for part in filter(None, attr.split(".")):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(f"{what}: module {module_name!r} has no attribute {attr!r}") from None
    return obj


# -- the protocols a hook implements ------------------------------------------------------
@runtime_checkable
class Section(Protocol):
    """A top-level scenario key owned by a domain package (``quadform.sections``).

    ``load`` validates the section's YAML value against the built diagram and returns what the
    run needs (JSON-able); errors are raised with ``loc.err(message, node, key)`` so that they
    name the file and line. The other methods are optional (see ``quadform.sections``).
    """

    key: str

    def load(self, value: Any, loc: Any, built: Any) -> Any: ...


@runtime_checkable
class SceneDecorator(Protocol):
    """Adds a domain's topics, 3D scene entities, layout panels and figures to a run's MCAP log,
    live view, ``replay --layout`` and ``replay --plot`` (``quadform.scene``; registered as a
    class, it is instantiated without arguments).

    ``bind(scene)`` is called once per log (and per layout or set of figures) with a
    ``quadform.mcaplog.cast.Scene``: the run's ``signals``, ``meta``, and the ``bodies`` the
    engine found (blocks with a 3-vector output ``p`` [m], attitude from ``q`` [rad]). It may
    restyle bodies (``role="reference"``, ``yaw``), add some (``scene.add_body``) and report
    problems (``scene.note``), and returns a ``quadform.mcaplog.cast.Decoration`` (per-row topics
    and their ``values(rows)``, ``/scene/dynamic`` entities and their ``entity_values(rows)``,
    each computed for a whole batch of rows in one pass; ``model(body, parts)``;
    ``panels(panels)``; ``plots(result, outdir)``; all optional), or None when the run is none
    of its business.
    """

    name: str

    def bind(self, scene: Any) -> Any: ...
