"""Results of a run as numpy arrays addressed by ``"block.port"``."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator, Sequence

import numpy as np

from .ports import Port


@dataclass(frozen=True)
class SignalInfo:
    """Where one output port lives in the signal buffer."""

    path: str  # "block.port" (dotted block path for nested diagrams)
    offset: int
    port: Port

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.port.size)

    @property
    def block(self) -> str:
        return self.path.rsplit(".", 1)[0]


class Recorder:
    """The in-memory sink: keeps every logged buffer row."""

    background = True  # its rows may come from the delivery thread (quadform.integrators.Sink)

    def open(self, signals: Sequence[SignalInfo], meta: dict[str, Any]) -> None:
        self.signals = list(signals)
        self.times: list[float] = []
        self.rows: list[np.ndarray] = []

    def write(self, t: float, values: np.ndarray) -> None:
        self.times.append(t)
        self.rows.append(values.copy())

    def close(self, summary: dict[str, Any] | None, error: str | None) -> None:
        pass

    def result(self, aliases: dict[str, str], meta: dict[str, Any], wall_time: float) -> "Result":
        width = sum(s.port.size for s in self.signals)
        data = np.array(self.rows) if self.rows else np.zeros((0, width))
        return Result(np.array(self.times), data, self.signals, aliases, meta, wall_time)


@dataclass
class Result:
    """Time series of every output port: ``res["plant1.p"]`` is an (n, 3) array, ``res.t`` (n,)."""

    t: np.ndarray
    data: np.ndarray
    signals: list[SignalInfo]
    aliases: dict[str, str] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0
    summary: dict[str, Any] = field(default_factory=dict)
    #: the error that ended the run early (None if it completed)
    error: Any = None
    #: the events handled during the run (``quadform.events.Event``), in time order
    events: list = field(default_factory=list)

    def __post_init__(self) -> None:
        self._index = {s.path: s for s in self.signals}

    def info(self, path: str) -> SignalInfo:
        path = self.aliases.get(path, path)
        try:
            return self._index[path]
        except KeyError:
            raise KeyError(f"no signal {path!r}; signals are: {', '.join(self._index)}") from None

    def __getitem__(self, path: str) -> np.ndarray:
        s = self.info(path)
        col = self.data[:, s.slice]
        if len(s.port.shape) == 1:
            return col
        return col[:, 0] if s.port.shape == () else col.reshape(col.shape[0], *s.port.shape)

    def __contains__(self, path: str) -> bool:
        return self.aliases.get(path, path) in self._index

    def __iter__(self) -> Iterator[str]:
        return iter(self._index)

    def paths(self) -> list[str]:
        return list(self._index)

    def blocks_of_type(self, type_name: str) -> list[str]:
        """Block paths whose type (as recorded in ``meta['blocks']``) is ``type_name``."""
        return [p for p, t in self.meta.get("blocks", {}).items() if t == type_name]
