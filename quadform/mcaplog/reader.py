"""Reading a quadform MCAP log back: ``load_mcap(path) -> Result``, bit for bit.

The arrays come from the block channels ``/<block>`` (exact float64 time and values, decoded
with numpy from the fixed layout that the channel's ``signals`` metadata describes; logs of the
first format, with ``/raw/<block>`` RawRow channels, are read too); signal paths, shapes, units
and descriptions from the channel metadata; run metadata, summary and outcome from the
metadata records and attachments. The file is read sequentially with the
``mcap`` library's stream reader with CRC validation, so a file cut short by SIGKILL is read up
to its last complete chunk (``load_truncated``).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from ..events import Event
from ..ports import Port
from ..result import Result, SignalInfo
from . import metadata as md
from . import schemas
from .errors import McapLogError, TruncatedLogError

__all__ = ["McapLog", "McapLogError", "TopicInfo", "TruncatedLogError", "load_mcap", "load_truncated", "read_mcap"]

MAGIC = b"\x89MCAP0\r\n"


@dataclass
class TopicInfo:
    topic: str
    schema: str
    encoding: str
    messages: int = 0
    metadata: dict[str, str] = field(default_factory=dict)


@dataclass
class McapLog:
    """Everything in a log: the reconstructed result and what was stored around it."""

    path: str
    result: Result
    metadata: dict[str, dict[str, str]]
    attachments: dict[str, bytes]
    topics: dict[str, TopicInfo]
    library: str
    chunks: int
    truncated: bool
    note: str = ""

    @property
    def summary(self) -> dict[str, Any] | None:
        data = self.attachments.get(md.SUMMARY_JSON)
        return json.loads(data) if data is not None else None

    @property
    def outcome(self) -> dict[str, str] | None:
        return self.metadata.get(md.OUTCOME)

    @property
    def versions(self) -> dict[str, str]:
        return self.metadata.get(md.VERSIONS, {})

    @property
    def meta(self) -> dict[str, Any]:
        rec = self.metadata.get(md.META)
        return json.loads(rec["json"]) if rec and "json" in rec else {}


def load_mcap(path: str | os.PathLike[str], *, allow_truncated: bool = False) -> Result:
    """The ``Result`` of a logged run: same ``res["plant1.p"]``, ``res.t`` and signal infos.

    ``res.summary`` is the stored summary, ``res.meta`` the stored run metadata plus
    ``res.meta["log"]`` (outcome, versions, truncated). Raises ``TruncatedLogError`` for an
    unfinished file unless ``allow_truncated``.
    """
    return read_mcap(path, allow_truncated=allow_truncated).result


def load_truncated(path: str | os.PathLike[str]) -> McapLog:
    """Read the complete chunks of a file whose run was killed; ``.note`` says what was lost."""
    return read_mcap(path, allow_truncated=True)


def read_mcap(path: str | os.PathLike[str], *, allow_truncated: bool = False) -> McapLog:
    path = os.fspath(path)
    try:
        f = open(path, "rb")
    except OSError as e:
        raise McapLogError(f"{path}: cannot open ({e.strerror or e})") from None
    with f:
        if f.read(len(MAGIC)) != MAGIC:
            raise McapLogError(f"{path}: not an MCAP file")
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - len(MAGIC)))
        finished_magic = f.read() == MAGIC
        f.seek(0)
        st = _State()
        error: Exception | None = None
        try:
            _scan(StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=1 << 32), st)
        except (McapError, EOFError, ValueError, OSError, ImportError, RuntimeError) as e:
            error = e
        except Exception as e:  # struct.error, zstd errors: a torn record
            error = e
    truncated = not st.footer
    if error is not None and (finished_magic or not truncated):
        raise McapLogError(f"{path}: corrupt MCAP file ({type(error).__name__}: {error})")
    if md.RUN not in st.metadata and not st.data:
        raise McapLogError(f"{path}: not a quadform log (no '{md.RUN}' metadata and no block channels)")
    if truncated and not allow_truncated:
        raise TruncatedLogError(f"{path}: the file is truncated (not finished by its writer, e.g. the run was killed or its disk was full); "
                                "read its complete chunks with quadform.mcaplog.load_truncated(path)")
    result, rows_note = _assemble(path, st, truncated)
    note = ""
    if truncated:
        note = (f"{os.path.basename(path)} is truncated (its writer did not finish it, e.g. the run was killed or its disk was full): "
                f"read {st.chunks} complete chunk(s), {rows_note}; anything later is lost")
    log = McapLog(path, result, st.metadata, st.attachments, {st.channels[c].topic: st.topics[c] for c in st.channels},
                  st.library, st.chunks, truncated, note)
    result.summary = log.summary or {}
    result.events = _events(path, st.events)
    result.meta = dict(log.meta)
    result.meta["log"] = {"file": os.path.basename(path), "truncated": truncated, "note": note,
                          "outcome": log.outcome, "versions": log.versions, "library": st.library}
    return log


class _State:
    def __init__(self) -> None:
        self.library = ""
        self.schemas: dict[int, str] = {}
        self.channels: dict[int, Channel] = {}
        self.topics: dict[int, TopicInfo] = {}
        self.data: dict[int, list[bytes]] = {}  # data channel (block or RawRow) -> its messages
        self.events: list[bytes] = []  # messages of the events topic (JSON)
        self.events_channel: int | None = None
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, bytes] = {}
        self.chunks = 0
        self.footer = False


def _scan(reader: StreamReader, st: _State) -> None:
    for rec in reader.records:
        if isinstance(rec, Chunk):
            records = breakup_chunk(rec, validate_crc=True)  # whole chunk or nothing
            st.chunks += 1
            for r in records:
                _record(r, st)
        else:
            _record(rec, st)


def _record(rec: Any, st: _State) -> None:
    if isinstance(rec, Message):
        st.topics[rec.channel_id].messages += 1
        msgs = st.data.get(rec.channel_id)
        if msgs is not None:
            msgs.append(rec.data)
        elif rec.channel_id == st.events_channel:
            st.events.append(bytes(rec.data))
    elif isinstance(rec, Channel):
        if rec.id not in st.channels:
            st.channels[rec.id] = rec
            name = st.schemas.get(rec.schema_id, "")
            st.topics[rec.id] = TopicInfo(rec.topic, name, rec.message_encoding, 0, dict(rec.metadata))
            if "signals" in rec.metadata and rec.message_encoding == "protobuf":  # a block (or RawRow) channel
                st.data[rec.id] = []
            elif rec.topic == md.EVENTS_TOPIC and rec.message_encoding == "json":
                st.events_channel = rec.id
    elif isinstance(rec, Schema):
        st.schemas.setdefault(rec.id, rec.name)
    elif isinstance(rec, Metadata):
        st.metadata[rec.name] = dict(rec.metadata)
    elif isinstance(rec, Attachment):
        st.attachments[rec.name] = bytes(rec.data)
    elif isinstance(rec, Header):
        st.library = rec.library
    elif isinstance(rec, Footer):
        st.footer = True


def _events(path: str, msgs: list[bytes]) -> list[Event]:
    """The events of the log (``md.EVENTS_TOPIC``), in time order."""
    out = []
    for m in msgs:
        try:
            d = json.loads(m)
            out.append(Event(float(d["t"]), str(d["block"]), tuple(str(d["kind"]).split("+")),
                             tuple(str(i) for i in d.get("indicators", ()))))
        except (ValueError, KeyError, TypeError) as e:
            raise McapLogError(f"{path}: a message of {md.EVENTS_TOPIC} is not an event ({type(e).__name__}: {e})") from None
    return sorted(out, key=lambda e: e.t)


def _decode(topic: str, schema: str, sigs: list[dict[str, Any]], msgs: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """(t, values) of the messages of a block channel (or a RawRow one), checked against the
    fixed layout of its signals: all of them decoded in one numpy pass."""
    n, shapes = 0, []
    for rec in sigs:
        size = _size(rec)
        shapes.append((tuple(rec["shape"]), list(range(1 + n, 1 + n + size))))
        n += size
    layout = schemas.raw_layout(0, list(range(1, 1 + n))) if schema == schemas.RAW_ROW else schemas.block_layout(0, shapes)
    try:
        v = schemas.RowEncoder([layout]).decode(b"".join(msgs), topic)
    except ValueError as e:
        raise McapLogError(str(e)) from None
    return v[:, 0], v[:, 1:]


def _increasing(t: np.ndarray) -> np.ndarray:
    """Mask of the rows whose time is above every earlier one."""
    if t.size == 0:
        return np.zeros(0, bool)
    prev = np.maximum.accumulate(np.concatenate(([-np.inf], t[:-1])))
    return t > prev


def _assemble(path: str, st: _State, truncated: bool) -> tuple[Result, str]:
    decoded = []
    for cid, msgs in st.data.items():
        ch = st.channels[cid]
        try:
            sigs = json.loads(ch.metadata["signals"])
            ok = all({"path", "shape"} <= set(r) for r in sigs)
        except (ValueError, TypeError):
            ok = False
        if not ok:
            raise McapLogError(f"{path}: channel {ch.topic} has bad 'signals' metadata")
        t, v = _decode(f"{path}: {ch.topic}", st.schemas.get(ch.schema_id, ""), sigs, msgs)
        keep = _increasing(t)  # a row logged twice by an interrupted writer counts once
        decoded.append((sigs, t[keep], v[keep]))
    counts = [len(t) for _, t, _ in decoded]
    m = min(counts, default=0)
    status = (st.metadata.get(md.OUTCOME) or {}).get("status")
    if len(set(counts)) > 1 and not truncated and status in ("ok", "terminated"):
        raise McapLogError(f"{path}: block channels have different numbers of rows: {counts}")
    t = decoded[0][1][:m] if decoded else np.zeros(0)
    for sigs, tc, _ in decoded[1:]:
        if not np.array_equal(tc[:m], t):
            raise McapLogError(f"{path}: block channels disagree on the time of their rows")
    columns: dict[str, tuple[dict[str, Any], np.ndarray]] = {}  # path -> (record, (m, size) values)
    for sigs, _, v in decoded:
        j = 0
        for rec in sigs:
            size = _size(rec)
            columns[rec["path"]] = (rec, v[:m, j:j + size])
            j += size
    # the writer's signal list (written when the log was opened) fixes the order, and names the
    # signals of block channels that never got a message (a run that failed before its first row)
    records = _stored_signals(st) or [rec for rec, _ in columns.values()]
    infos: list[SignalInfo] = []
    cols: list[np.ndarray] = []
    off = 0
    for rec in records:
        port = Port(rec["path"].rsplit(".", 1)[1], tuple(rec["shape"]), rec["unit"], rec.get("description", ""),
                    rec.get("kind", "real"), rec.get("enum", ""))
        got = columns.get(rec["path"])
        if got is None and m:
            raise McapLogError(f"{path}: no data for signal {rec['path']}")
        infos.append(SignalInfo(rec["path"], off, port))
        cols.append(got[1] if got is not None else np.zeros((0, port.size)))
        off += port.size
    data = np.hstack(cols) if cols else np.zeros((m, 0))
    data = np.ascontiguousarray(data)
    meta_aliases: dict[str, str] = {}
    stored = st.metadata.get(md.META)
    if stored and "json" in stored:
        meta_aliases = json.loads(stored["json"]).get("aliases") or {}
    note = f"{m} row(s)" + (f" up to t={t[-1]:.6g} s" if m else "")
    return Result(t, data, infos, dict(meta_aliases), {}, 0.0), note


def _size(rec: dict[str, Any]) -> int:
    return int(np.prod(rec["shape"])) if rec["shape"] else 1


def _stored_signals(st: _State) -> list[dict[str, Any]]:
    rec = st.metadata.get(md.RUN)
    if not rec or "signals" not in rec:
        return []
    try:
        out = json.loads(rec["signals"])
        return out if all({"path", "shape", "unit"} <= set(r) for r in out) else []
    except (ValueError, TypeError, AttributeError):
        return []
