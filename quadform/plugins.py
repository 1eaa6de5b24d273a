"""Hooks through which a domain package plugs into the generic engine.

The engine knows blocks, diagrams, integrators, FMUs, logs and sweeps; it knows nothing of any
application. A domain package (the paper's formation library ``quadform_blocks`` is one) adds
what its application needs through entry points declared in its ``pyproject.toml``::

    [project.entry-points."quadform.blocks"]      # block types usable as ``type:`` in scenarios
    quadrotor = "my_pkg.plant:QuadrotorPlant"

    [project.entry-points."quadform.sections"]    # top-level scenario keys (a Section object)
    formation = "my_pkg.section:FORMATION"        # (see ``Section`` below)

    [project.entry-points."quadform.verbs"]       # CLI verbs: a module with the verb protocol
    report = "my_pkg.report_cli"                  # (see ``Verb`` below)

    [project.entry-points."quadform.scene"]       # MCAP/Foxglove decorators (a SceneDecorator)
    formation = "my_pkg.scene:FormationScene"

    [project.entry-points."quadform.scenarios"]   # a package whose data files hold scenarios
    paper = "my_pkg.scenarios"

Tests and notebooks may register objects in-process with ``register(group, name, obj)``; such
registrations take precedence over entry points of the same name.
"""
from __future__ import annotations

import importlib
import re
import sys
import traceback
from dataclasses import dataclass
from importlib.metadata import distributions
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from .errors import QuadformError

BLOCKS = "quadform.blocks"
SECTIONS = "quadform.sections"
VERBS = "quadform.verbs"
SCENE = "quadform.scene"
SCENARIOS = "quadform.scenarios"
GROUPS = (BLOCKS, SECTIONS, VERBS, SCENE, SCENARIOS)

_local: dict[str, dict[str, Any]] = {g: {} for g in GROUPS}
_loaded: dict[tuple[str, str], Any] = {}
_installed: tuple[tuple[str, ...], dict[str, dict[str, Ref]]] | None = None  # (sys.path, refs by group)


class PluginError(QuadformError, LookupError):
    """A registered hook cannot be loaded (its module fails to import, or names nothing), or
    is not what its group needs; the CLI prints it as one line ``error: ...`` (exit 2)."""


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
    out = dict(_installed_refs(group))
    for name, obj in _local[group].items():
        out[name] = Ref(group, name, obj if isinstance(obj, str) else f"<in-process {obj!r}>")
    return dict(sorted(out.items()))


def refresh() -> None:
    """Forget the entry points read so far and the objects loaded (after installing a package)."""
    global _installed
    _installed = None
    _loaded.clear()


def _installed_refs(group: str) -> dict[str, Ref]:
    """The installed entry points of ``group``, read once per ``sys.path`` for every group at
    once (a scan of the installed distributions costs ~4-10 ms, whatever it selects).

    A distribution's name is read once, from its ``.dist-info`` folder's name where it has one
    (``_normalized_name``): parsing its metadata costs ~1 ms per entry point, and more on first use.
    """
    global _installed
    key = tuple(sys.path)
    if _installed is None or _installed[0] != key:
        refs: dict[str, dict[str, Ref]] = {g: {} for g in GROUPS}
        for ref in sorted(_scan(), key=lambda r: r.name):
            refs[ref.group].setdefault(ref.name, ref)
        _installed = (key, refs)
    return _installed[1].get(group, {})


def _scan() -> list[Ref]:
    """Every entry point of the hook groups, of every installed distribution (the first of a
    name wins, as in ``importlib.metadata.entry_points``)."""
    found: list[Ref] = []
    seen: set[str] = set()
    for dist in distributions():
        name = getattr(dist, "_normalized_name", None) or dist.name or ""
        if name in seen:
            continue
        seen.add(name)
        found += [Ref(ep.group, ep.name, ep.value, name) for ep in dist.entry_points if ep.group in GROUPS]
    return found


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
    if not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*", module_name) or not re.fullmatch(r"([A-Za-z_]\w*(\.[A-Za-z_]\w*)*)?", attr):
        raise PluginError(f"{what}: expected 'package.module:Class' (dotted Python names), got {target!r}")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as e:
        raise PluginError(f"{what}: cannot import module {module_name!r} ({e})") from None
    except (Exception, SystemExit) as e:  # the user's module itself fails: say where and why, in one line
        raise PluginError(f"{what}: importing module {module_name!r} failed: {_import_failure(e)}") from None
    for part in filter(None, attr.split(".")):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(f"{what}: module {module_name!r} has no attribute {attr!r}") from None
    return obj


def _import_failure(e: BaseException) -> str:
    """``SyntaxError: invalid syntax (mod.py, line 3)``, or the innermost frame of the user's module."""
    if isinstance(e, SyntaxError):
        return f"SyntaxError: {e.msg} ({Path(e.filename or '?').name}, line {e.lineno})"
    frames = [f for f in traceback.extract_tb(e.__traceback__) if "importlib" not in f.filename]
    where = f" ({Path(frames[-1].filename).name}, line {frames[-1].lineno})" if frames else ""
    return f"{type(e).__name__}: {' '.join(str(e).split())}{where}"


# -- the protocols a hook implements ------------------------------------------------------
@runtime_checkable
class Loc(Protocol):
    """Where a section's value came from; what ``Section.load`` raises its errors through.

    ``err(message, node, key)`` returns (not raises) a ScenarioError naming ``file:line``: the
    line of ``key`` in ``node`` (a loaded YAML mapping or list), of ``node`` itself when ``key`` is
    None, and of the section's top-level key when ``node`` is None. ``number(value, node, key,
    what, positive=False)`` is a finite float from a number or an expression such as ``pi/3``
    (``what`` names the value in the message), else that located error.
    """

    file: str

    def err(self, message: str, node: Any = None, key: Any = None) -> Exception: ...

    def number(self, value: Any, node: Any = None, key: Any = None, what: str = "", positive: bool = False) -> float: ...


@runtime_checkable
class Section(Protocol):
    """A top-level scenario key owned by a domain package (group ``quadform.sections``).

    Every registered section takes part in every scenario; the engine calls, in the order of
    the keys:

    ``key: str``
        The top-level key; it must not be one of the engine's keys (``time``, ``blocks``, ...).
    ``schema: dict``
        JSON Schema of the value, self-contained (no ``$ref`` outside itself); the scenario
        schema is generated from the engine's keys plus these fragments.
    ``load(value, loc, built) -> Any``
        ``value`` is the YAML value (None when the key is absent), ``loc`` a ``Loc``, ``built``
        the BuiltDiagram. Returns what the other calls need (JSON-able: it may go into the log);
        kept in ``Scenario.sections[key]``. Errors: ``raise loc.err(message, node, key)``.

    Optional (the engine skips what a section does not define):

    ``meta(loaded) -> dict``
        Entries added to the run's metadata (``Result.meta``, the MCAP log).
    ``summarize(loaded, result, scenario) -> dict``
        Entries merged into the run summary (after the engine's: scenario, completed, error,
        t_end, samples, step, solver, guards). ``result.error`` is the SimulationError of a run
        that stopped, with ``.block`` the path of the block that stopped it.
    ``summary_lines(summary) -> list[str]``
        Human lines that ``quadform run`` prints after the scenario line.
    ``column: str`` and ``table(loaded, summary) -> dict[str, dict[str, Any]] | None``
        Rows of a sweep table: ``{entity: {metric: scalar}}``, one row per case and entity, the
        entity's name in the column ``column`` (a domain's vehicle, link, ...). ``loaded`` is
        None when the case's scenario did not load (then ``summary`` is empty too). A case with
        no entity gives one row with ``column`` empty and the engine's metrics (t_end, samples).
    ``metric_order: tuple[str, ...]``
        Preferred order of metric columns in sweep tables (others follow as first seen).
    ``sweep_counts(rows) -> list[str]``
        Phrases appended to the first line of a sweep report (``"sweep: 4 cases, 4 ok, 0
        failed"``) for the table rows (dicts) of the whole sweep.
    ``sweep_aggregate(rows) -> dict[str, str]``
        Columns (header -> formatted value) of the report's table for the rows of one group
        (parameter values) and entity; the same headers for every call.
    ``sweep_notes(rows) -> list[str]``
        Lines printed after the report's table.
    ``sweep_plot(rows, out_dir, group_by) -> Path | None``
        Write a figure of the sweep into ``out_dir`` (``group_by``: the keys with a few set
        values, empty for random sweeps); the first section that returns a path wins.
    """

    key: str

    def load(self, value: Any, loc: Loc, built: Any) -> Any: ...


@runtime_checkable
class Verb(Protocol):
    """A ``quadform <NAME>`` command (group ``quadform.verbs``): a module (or object) with

    ``NAME: str`` the word on the command line; ``HELP: str`` one line for ``quadform --help``
    (and the verb's description unless it has ``DESCRIPTION: str``); ``add_arguments(parser)``
    adds its arguments to its ``argparse`` parser (sub-verbs: ``parser.add_subparsers()`` and
    ``set_defaults`` on each); ``run(args) -> int`` does the work and returns the exit code.

    Exit codes: 0 ok; 2 bad input; 1 a run that failed. ``run`` may raise a QuadformError (or a
    SimulationError): the CLI prints it as one line ``error: ...`` and exits with its code. The
    module is imported to build the parser: keep its imports light (import inside ``run``).
    """

    NAME: str
    HELP: str

    def add_arguments(self, parser: Any) -> None: ...

    def run(self, args: Any) -> int: ...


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
