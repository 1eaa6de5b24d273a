"""Who is in a run's scene: the bodies the engine finds, and what scene decorators add to a log.

Columns: a *row* is ``row[0]`` the simulation time, ``row[1 + offset]`` the entries of the
signal buffer (see ``SignalInfo.offset``); ``Scene.columns`` gives a signal's row columns.

* body: a block with a 3-vector output ``p`` in metres (its position in the world frame); its
  attitude is ZYX Euler angles ``q`` [rad] (phi, theta, psi: R = Rz(psi) Ry(theta) Rx(phi))
  when it has such an output. A body is a ``"vehicle"`` unless a decorator makes it a
  ``"reference"`` (a leader, a target: its frame turns by ``yaw`` only, it is drawn gold and
  its path thicker). ``/tf`` lists the vehicles, then the references.
* decoration: what one scene decorator (``quadform.plugins.SceneDecorator``, entry-point group
  ``quadform.scene``) adds for one run. ``bind_scene`` finds the bodies, then calls each
  decorator's ``bind(scene)``: it reads ``scene.signals``, ``scene.meta`` and ``scene.bodies``,
  may restyle bodies (``role``, ``yaw``, ``q``, ``color``) or add some (``add_body``), reports
  problems with ``scene.note`` (they become warnings), and returns a ``Decoration`` or None
  when the run is none of its business. Every field of a ``Decoration`` is optional.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .. import plugins
from ..result import SignalInfo
from .errors import McapLogError
from .schemas import Layout

if TYPE_CHECKING:
    from ..result import Result
    from .layout import Panel

PALETTE = [(0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16),
           (0.58, 0.4, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.5, 0.5, 0.5)]
GOLD = (1.0, 0.84, 0.0)  # the colour of references
VEHICLE, REFERENCE = "vehicle", "reference"


@dataclass
class SceneOptions:
    """Sizes of the drawing: a body model's size [m] (a quadrotor's arm length), trails."""

    size: float = 0.5
    trail_rate: float = 10.0  # trail points per second of simulation time
    max_trail_points: int = 2000  # beyond this, trails are thinned by two (deterministically)


@dataclass
class Body:
    """A block drawn in the scene: its position (and attitude) columns, role and colour."""

    path: str
    p: list[int]
    q: list[int] | None = None  # ZYX Euler angles phi, theta, psi [rad]
    yaw: int | None = None  # a heading [rad], used when q is None
    role: str = VEHICLE
    color: tuple[float, float, float] | None = None  # None: the palette (vehicles), gold (references)

    @property
    def is_reference(self) -> bool:
        return self.role == REFERENCE


@dataclass
class RowTopic:
    """A topic with one message per logged row, of a fixed layout over the decoration's
    ``values`` columns (0, 1, ...; e.g. ``schemas.fixed_fields([0, 1, 2])``)."""

    topic: str
    schema: str  # the full protobuf message name
    schema_data: bytes  # its serialized FileDescriptorSet (e.g. ``schemas.doubles_descriptor_set``)
    layout: Layout
    metadata: dict[str, str] = field(default_factory=dict)
    what: str = ""  # how errors name it ("the gap of car")


@dataclass
class Decoration:
    """What a decorator adds to one run (every field optional).

    * ``topics`` and ``values(rows) -> (n, width)``: per-row topics; ``values`` gets a whole
      batch of rows (n, row width) and returns the columns the topics' layouts refer to;
    * ``entities`` and ``entity_values(rows) -> (n, k)``: ``/scene/dynamic`` entities (fixed
      layouts without timestamp, ``wire.line_entity``, ``wire.arrow_entity``) over the columns
      of ``entity_values``, which gets the rows due for a scene message (30 Hz), all at once;
    * ``model(body, parts) -> parts | None``: the frame-locked model of a body in
      ``/scene/models``: ``parts`` are the ``foxglove.messages.SceneEntity`` keyword arguments
      the engine (or an earlier decorator) made; return new ones, or None to keep them;
    * ``panels(panels) -> panels``: edit the Foxglove layout's plot panels (``layout.Panel``);
    * ``plots(result, outdir) -> [png paths]``: more figures for ``replay --plot``.
    """

    name: str = ""
    topics: list[RowTopic] = field(default_factory=list)
    values: Callable[[np.ndarray], np.ndarray] | None = None
    entities: list[Layout] = field(default_factory=list)
    entity_values: Callable[[np.ndarray], np.ndarray] | None = None
    model: Callable[[Body, dict[str, Any]], dict[str, Any] | None] | None = None
    panels: Callable[[list[Panel]], list[Panel]] | None = None
    plots: Callable[[Result, str], list[str]] | None = None

    @property
    def width(self) -> int:
        """The number of ``values`` columns the topics' layouts refer to."""
        return 1 + max((it for t in self.topics for it in t.layout if isinstance(it, int)), default=-1)


class Scene:
    """A run's signals and meta, its bodies and, once bound, the decorations."""

    def __init__(self, signals: Sequence[SignalInfo], meta: dict[str, Any], options: SceneOptions | None = None) -> None:
        self.signals = list(signals)
        self.meta = meta
        self.options = options or SceneOptions()
        self.index = {s.path: s for s in self.signals}
        self.blocks = list(dict.fromkeys(s.block for s in self.signals))
        self._order = {b: i for i, b in enumerate(self.blocks)}
        self.bodies: list[Body] = []
        self.decorations: list[Decoration] = []
        self.notes: list[str] = []
        for b in self.blocks:
            p = self.columns(f"{b}.p", 3, ("m",))
            if p is not None:
                self.bodies.append(Body(b, p, self.columns(f"{b}.q", 3, ("rad",))))

    def columns(self, path: str, size: int, units: tuple[str, ...] = ()) -> list[int] | None:
        """The row columns of signal ``path`` if it has ``size`` entries (and one of ``units``)."""
        s = self.index.get(path)
        if s is None or s.port.size != size or (units and s.port.unit not in units):
            return None
        return [1 + s.offset + i for i in range(size)]

    def body(self, path: str) -> Body | None:
        return next((b for b in self.bodies if b.path == path), None)

    def add_body(self, path: str, p: list[int]) -> Body:
        """A body for block ``path`` (its position columns p), kept in the order of the blocks."""
        if self.body(path) is not None:
            raise ValueError(f"block {path!r} is already a body of the scene")
        new = Body(path, p)
        self.bodies.append(new)
        self.bodies.sort(key=lambda b: self._order.get(b.path, len(self._order)))
        return new

    def note(self, text: str) -> None:
        """A problem found while binding (a warning once the scene is bound)."""
        self.notes.append(text)

    @property
    def vehicles(self) -> list[Body]:
        return [b for b in self.bodies if not b.is_reference]

    @property
    def references(self) -> list[Body]:
        return [b for b in self.bodies if b.is_reference]

    @property
    def frames(self) -> list[Body]:
        """The bodies in the order of ``/tf`` and ``/scene/models``: vehicles, then references."""
        return [*self.vehicles, *self.references]


def scene_decorators(given: Sequence[Any] | None = None) -> list[Any]:
    """``given``, or every decorator registered under ``quadform.scene`` (by name; a registered
    class is instantiated without arguments). Raises McapLogError for one that cannot load."""
    if given is not None:
        return list(given)
    try:
        found = plugins.load_all(plugins.SCENE)
    except plugins.PluginError as e:
        raise McapLogError(f"scene decorator: {e}") from None
    out = []
    for name, obj in found.items():
        if isinstance(obj, type):
            obj = obj()
        if not callable(getattr(obj, "bind", None)):
            raise McapLogError(f"scene decorator: {plugins.SCENE} {name!r} is {obj!r}, which has no bind(scene) method")
        out.append(obj)
    return out


def bind_scene(signals: Sequence[SignalInfo], meta: dict[str, Any], decorators: Sequence[Any] | None = None,
               options: SceneOptions | None = None) -> Scene:
    """The bodies of a run and the decorations of ``decorators`` (default: the registered ones)."""
    scene = Scene(signals, meta, options)
    for dec in scene_decorators(decorators):
        got = dec.bind(scene)
        if got is not None:
            got.name = got.name or str(getattr(dec, "name", type(dec).__name__))
            scene.decorations.append(got)
    vehicles = 0
    for b in scene.bodies:
        if b.role not in (VEHICLE, REFERENCE):
            raise ValueError(f"body {b.path!r}: role must be {VEHICLE!r} or {REFERENCE!r}, got {b.role!r}")
        if b.color is None:
            b.color = GOLD if b.is_reference else PALETTE[vehicles % len(PALETTE)]
        vehicles += not b.is_reference
    for n in scene.notes:
        warnings.warn(f"quadform.mcaplog: {n}", stacklevel=3)
    return scene
