"""``McapSink``: a run recorded as an MCAP file that Foxglove opens and ``load_mcap`` reloads.

The file is written by foxglove-sdk (its Rust MCAP writer) through a private
``foxglove.Context``: zstd-compressed chunks, message indexes, CRCs, summary. Every time in
the file is simulation time, so a scenario run twice gives byte-identical files.

Crash safety: a chunk reaches the file as soon as it is full (``chunk_size`` bytes before
compression) and at least every ``flush_every`` seconds of simulation time; a run killed with
SIGKILL leaves a file whose complete chunks ``load_truncated`` reads. When the run fails or is
interrupted (SIGINT), the simulator still calls ``close`` and the file is finished properly,
with the error in the ``quadform.outcome`` metadata record.

Write faults: the writer writes through an ``OutFile`` (``outfile.py``), which keeps the first
failed write (disk full, I/O error). The sink checks it after every row (a batch reaches the
file only when the publisher flushes) and raises ``SimulationError`` naming the file and the OS
error: the run stops there, the sinks are closed and the file keeps its complete chunks
(``load_truncated``). The target must be a regular file (a device such as ``/dev/full`` is
refused when the sink opens, before the run).
"""
from __future__ import annotations

import json
import os
from typing import Any, Sequence

import foxglove
import numpy as np
from foxglove.mcap import MCAPCompression, MCAPWriteOptions

from ..errors import SimulationError
from ..result import SignalInfo
from . import metadata as md
from .cast import SceneOptions
from .errors import McapLogError
from .outfile import OutFile
from .topics import Publisher, signal_record, topic_of


class McapSink:
    """Records a run into ``path`` (a Sink: ``open``, ``write``, ``close``).

    ``ports``: glob patterns of the signals to record (``["plant*.p", "ctrl1.*"]``), default
    all. ``scene_rate``: rate [Hz of simulation time] of ``/tf`` and ``/scene/dynamic``.
    ``scenario_name``: the name under which the scenario file is stored (default: the file
    name of ``meta["scenario_file"]``). ``keep_paths``: keep absolute paths found in ``meta``.
    ``scene``: also write ``/tf`` and ``/scene/*`` for Foxglove's 3D panel. ``batch_rows``:
    rows encoded per numpy pass (the bytes do not depend on it; 64 keeps one batch's encoding,
    ~1.7 ms in Section IV-A, shorter than a compiled chunk, behind which the delivery thread
    hides it: ``quadform.handover``). ``chunk_size`` (bytes before compression) and ``flush_every``
    (s of simulation time) bound what a SIGKILL can lose. ``decorators``: the scene decorators
    (``quadform.plugins.SceneDecorator``) to apply; default every one registered under
    ``quadform.scene``, ``[]`` for none. A logged row is one message per block with logged
    ports (``/<block>``) and per topic of the decorations, plus the scene at its own rates.
    (``raw_groups`` is gone: every block's one message holds its exact values.)

    Its rows may come from the compiled loop's delivery thread (``background``, see
    ``quadform.handover``): encoding and writing then overlap the next chunk's computation.
    """

    background = True
    taper = True  # its rows cost: the run's last chunks are kept short (quadform.compiled.TAPER_FLOOR)

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        ports: Sequence[str] | None = None,
        scene: bool = True,
        scene_rate: float = 30.0,
        static_rate: float = 1.0,
        scene_options: SceneOptions | None = None,
        decorators: Sequence[Any] | None = None,
        chunk_size: int = 1 << 20,
        flush_every: float | None = 10.0,
        batch_rows: int = 64,
        raw_groups: Any = None,
        compression: str | None = "zstd",
        compression_level: int = 1,
        scenario_name: str | None = None,
        keep_paths: bool = False,
    ) -> None:
        if raw_groups is not None:
            raise McapLogError(f"McapSink: raw_groups={raw_groups!r} is no longer an option: each block is now logged as "
                               "one message holding its exact values (the /raw topics are gone); drop the argument")
        if compression not in ("zstd", "lz4", None):
            raise McapLogError(f"McapSink: compression must be 'zstd', 'lz4' or None, got {compression!r}")
        self.path = os.fspath(path)
        self._opts: dict[str, Any] = dict(ports=ports, scene=scene, scene_rate=scene_rate, static_rate=static_rate,
                          scene_options=scene_options, batch_rows=batch_rows, decorators=decorators)
        self._chunk_size, self._flush_every = chunk_size, flush_every
        self._compression, self._level = compression, compression_level
        self._scenario_name, self._keep_paths = scenario_name, keep_paths
        self._writer: Any = None
        self._file: OutFile | None = None
        self._pub: Publisher | None = None
        self._events: Any = None  # the /quadform/events channel, made at the first event
        self.closed = False
        #: a write fault was raised (close does not raise it again)
        self.reported = False

    def open(self, signals: Sequence[SignalInfo], meta: dict[str, Any]) -> None:
        ctx = foxglove.Context()
        comp = {"zstd": MCAPCompression.Zstd, "lz4": MCAPCompression.Lz4, None: None}[self._compression]
        options = MCAPWriteOptions(compression=comp, chunk_size=self._chunk_size, compression_level=self._level,
                                  compression_threads=0)  # single-threaded: same bytes on every machine
        pub = Publisher(ctx, signals, meta, **self._opts)  # raises on bad patterns before the file exists
        try:
            if os.path.exists(self.path) and not os.path.isfile(self.path):
                raise OSError(0, "is a folder" if os.path.isdir(self.path) else "not a regular file")
            self._file = OutFile(self.path)
        except OSError as e:
            pub.close()
            raise McapLogError(f"McapSink: cannot create {self.path}: {e.strerror or e}") from None
        try:
            self._writer = foxglove.open_mcap(self._file, context=ctx, writer_options=options)
        except BaseException:
            self._file.close()
            pub.close()
            raise
        self._ctx, self._pub, self.closed, self.reported = ctx, pub, False, False
        name = md.scenario_name(meta, self._scenario_name)
        stored = md.sanitized_meta(meta, self._keep_paths)
        recs = md.open_records(meta, [dict(signal_record(s), topic=topic_of(s.block)) for s in pub.selected], name,
                               self._keep_paths, stored)
        for rec_name, rec in recs:
            self._writer.write_metadata(rec_name, rec)
        for att_name, media, data in md.open_attachments(meta, name, self._keep_paths, stored):
            self._writer.attach(log_time=0, create_time=0, name=att_name, media_type=media, data=data)
        self._next_flush: float | None = None
        if self._file.error is not None:
            self._fail(None, opening=True)

    def _fail(self, t: float | None, opening: bool = False) -> None:
        """Raise the SimulationError of the first failed write (closing the file first when opening)."""
        e = self._file.error if self._file is not None else None
        assert e is not None
        msg = f"cannot write the log {self.path}: {e.strerror or e}"
        self.reported = True
        if opening:
            self.close(None, msg)
        raise SimulationError(msg, t)

    def write(self, t: float, values: np.ndarray) -> None:
        pub = self._pub
        assert pub is not None, "McapSink.write before open"
        pub.write(t, values)
        if self._file.error is not None:  # type: ignore[union-attr]
            self._fail(t)
        if self._flush_every:
            if self._next_flush is None:
                self._next_flush = t + self._flush_every
            elif t >= self._next_flush:
                pub.flush()
                self._writer.flush()  # finishes the current chunk: it is on disk from now on
                if self._file.error is not None:  # type: ignore[union-attr]
                    self._fail(t)
                while self._next_flush <= t:
                    self._next_flush += self._flush_every

    def event(self, ev: Any) -> None:
        """One handled event (``quadform.events.Event``) as a JSON message on ``md.EVENTS_TOPIC``
        (the channel is made at the first event: a run without events writes the same file)."""
        pub = self._pub
        assert pub is not None, "McapSink.event before open"
        if self._events is None:
            schema = foxglove.Schema(name="quadform.Event", encoding="jsonschema", data=json.dumps(md.EVENT_SCHEMA).encode())
            self._events = foxglove.Channel(md.EVENTS_TOPIC, schema=schema, message_encoding="json", context=self._ctx)
        origin = pub._origin if pub._origin is not None else min(0.0, ev.t)
        self._events.log(json.dumps(ev.as_dict(), sort_keys=True).encode(), log_time=int(round((ev.t - origin) * 1e9)))
        if self._file.error is not None:  # type: ignore[union-attr]
            self._fail(ev.t)

    def close(self, summary: dict[str, Any] | None, error: str | None) -> None:
        """Finish the file. Raises SimulationError if a write fails now (and none was reported):
        the log is then cut short of its summary (``load_truncated`` reads its chunks)."""
        if self.closed or self._pub is None:
            return
        self.closed = True
        pub, w = self._pub, self._writer
        try:
            if self._events is not None:
                self._events.close()
            pub.close()
            t_end = pub.ns(pub.t_last) if pub.t_last is not None else 0
            w.write_metadata(md.OUTCOME, md.outcome(error, pub.rows, pub.t_first, pub.t_last, (summary or {}).get("outcome")))
            if summary is not None:
                w.write_metadata(md.SUMMARY, md.flatten(md.sanitize(summary)) or {"value": "{}"})
                w.attach(log_time=t_end, create_time=t_end, name=md.SUMMARY_JSON, media_type="application/json",
                         data=md.dumps(summary).encode())
        finally:
            w.close()
            self._writer = None
            f, self._file = self._file, None
            if f is not None:
                f.close()
        if f is not None and f.error is not None and not self.reported:
            self.reported = True
            raise SimulationError(f"cannot write the log {self.path}: {f.error.strerror or f.error}", pub.t_last)

