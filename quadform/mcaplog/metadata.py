"""Metadata records and attachments of a log: what ran, with which parameters and versions.

Nothing here depends on the wall clock or on where a run happened: absolute paths are reduced
to their file name unless ``keep_paths`` is set, so two runs of a scenario give the same bytes.
"""
from __future__ import annotations

import json
import os
import platform
from functools import lru_cache
from importlib import metadata as _im
from pathlib import PurePath
from typing import Any

import numpy as np

FORMAT = "quadform-mcap/2"  # /1: a topic per port and /raw/<block> RawRow rows
# metadata record names
RUN, VERSIONS, META, PARAMS, GUARDS, OUTCOME, SUMMARY = (
    "quadform", "quadform.versions", "quadform.meta", "quadform.params", "quadform.guards",
    "quadform.outcome", "quadform.summary")
# attachment names (besides the scenario file itself)
PARAMS_JSON, GUARDS_JSON, SUMMARY_JSON = "params.json", "guards.json", "summary.json"
_HIDDEN = ("scenario_text",)  # stored as an attachment, not in quadform.meta


@lru_cache(maxsize=1)
def _versions() -> tuple[tuple[str, str], ...]:
    import quadform

    out = {"python": platform.python_version(), "numpy": np.__version__, "quadform": quadform.__version__}
    for dist in ("mcap", "foxglove-sdk", "protobuf"):
        try:
            out[dist] = _im.version(dist)
        except _im.PackageNotFoundError:
            out[dist] = "not installed"
    return tuple(out.items())


def versions() -> dict[str, str]:
    """Versions of Python and of the packages that wrote the log (looked up once a process)."""
    return dict(_versions())


def sanitize(obj: Any, keep_paths: bool = False) -> Any:
    """A JSON-able copy: numpy to lists and numbers, paths (absolute, existing) to their file name."""
    if isinstance(obj, dict):
        return {str(k): sanitize(v, keep_paths) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [sanitize(v, keep_paths) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted((sanitize(v, keep_paths) for v in obj), key=repr)
    if isinstance(obj, np.ndarray):
        return sanitize(obj.tolist(), keep_paths)
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, PurePath):
        return str(obj) if keep_paths else obj.name
    if isinstance(obj, str):
        is_path = os.path.isabs(obj) and "\n" not in obj and os.path.exists(obj)
        return os.path.basename(obj) if is_path and not keep_paths else obj
    if obj is None or isinstance(obj, (bool, int, float)):
        return obj
    return str(obj)


def dumps(obj: Any) -> str:
    """Deterministic JSON (floats as repr, so they round-trip exactly)."""
    return _dumps_clean(sanitize(obj, keep_paths=True))


def _dumps_clean(obj: Any) -> str:
    """``dumps`` of a ``sanitize``d object (sanitizing again would give the same object)."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=True)


def flatten(obj: Any, prefix: str = "") -> dict[str, str]:
    """``{"a": {"b": 1}}`` -> ``{"a.b": "1"}``: a record Foxglove shows key by key (of a
    ``sanitize``d object)."""
    if isinstance(obj, dict) and obj:
        out: dict[str, str] = {}
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix or "value": obj if isinstance(obj, str) else json.dumps(obj, separators=(",", ":"), allow_nan=True)}


def scenario_name(meta: dict[str, Any], override: str | None = None) -> str | None:
    if override:
        return override
    f = meta.get("scenario_file")
    if f:
        return PurePath(str(f)).name
    return "scenario.yaml" if meta.get("scenario_text") else None


def _media_type(name: str) -> str:
    ext = PurePath(name).suffix.lower()
    return {".yaml": "application/yaml", ".yml": "application/yaml", ".json": "application/json",
            ".toml": "application/toml"}.get(ext, "text/plain")


def sanitized_meta(meta: dict[str, Any], keep_paths: bool) -> dict[str, Any]:
    """``meta`` without what is attached instead (``_HIDDEN``), sanitized: one pass over it
    serves the records and the attachments (its params and guards are ``meta``'s, sanitized)."""
    return sanitize({k: v for k, v in meta.items() if k not in _HIDDEN}, keep_paths)


def open_records(meta: dict[str, Any], signals: list[dict[str, Any]], name: str | None,
                 keep_paths: bool = False, stored: dict[str, Any] | None = None) -> list[tuple[str, dict[str, str]]]:
    """Metadata records written when the log is opened (``stored``: ``sanitized_meta(meta, keep_paths)``
    if already made)."""
    stored = dict(sanitized_meta(meta, keep_paths) if stored is None else stored)
    if name is not None and "scenario_file" in stored:
        stored["scenario_file"] = name
    recs = [
        (RUN, {"format": FORMAT, "scenario_file": name or "", "signals": dumps(signals),
               "log_time": "simulation time in ns", "topics": "see quadform.mcaplog.topics"}),
        (VERSIONS, versions()),
        (META, {"json": _dumps_clean(stored)}),
    ]
    if meta.get("params"):
        recs.append((PARAMS, flatten(stored["params"])))
    if meta.get("guards"):
        recs.append((GUARDS, flatten(stored["guards"])))
    return recs


def open_attachments(meta: dict[str, Any], name: str | None, keep_paths: bool = False,
                     stored: dict[str, Any] | None = None) -> list[tuple[str, str, bytes]]:
    """(name, media type, data) attached when the log is opened (``stored`` as in ``open_records``)."""
    out = []
    text = meta.get("scenario_text")
    if text is not None and name is not None:
        out.append((name, _media_type(name), text.encode() if isinstance(text, str) else bytes(text)))
    stored = sanitized_meta(meta, keep_paths) if stored is None else stored
    if meta.get("params") is not None:
        out.append((PARAMS_JSON, "application/json", _dumps_clean(stored["params"]).encode()))
    if meta.get("guards") is not None:
        out.append((GUARDS_JSON, "application/json", _dumps_clean(stored["guards"]).encode()))
    return out


def outcome(error: str | None, rows: int, t_first: float | None, t_last: float | None,
            ended: str | None = None) -> dict[str, str]:
    """The outcome record: status ok | terminated (a block ended the run cleanly: ``ended``) |
    interrupted | error."""
    status = ("terminated" if ended == "terminated" else "ok") if error is None else (
        "interrupted" if "SIGINT" in error or "interrupted" in error else "error")
    return {"status": status, "error": error or "", "rows": str(rows),
            "t_first": "" if t_first is None else repr(t_first), "t_last": "" if t_last is None else repr(t_last)}


#: the topic of the events of a run (``quadform.events``): one JSON message per handled event
EVENTS_TOPIC = "/quadform/events"
EVENT_SCHEMA = {
    "type": "object", "title": "quadform.Event",
    "properties": {"t": {"type": "number", "description": "simulation time [s]"},
                   "block": {"type": "string"}, "kind": {"type": "string", "description": "state, time, step (joined by +)"},
                   "indicators": {"type": "array", "items": {"type": "string"}}},
}
