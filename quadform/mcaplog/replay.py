"""``quadform replay RUN.mcap``: what is in a log, its summary, figures and a Foxglove layout."""
from __future__ import annotations

import json
import sys
from typing import TextIO

from .reader import McapLog


def describe(log: McapLog, out: TextIO | None = None) -> None:
    """Print what is in a log, human-readable."""
    out = out or sys.stdout
    res = log.result
    state = "TRUNCATED" if log.truncated else "finished"
    print(f"{log.path}: quadform log, {state}; written by {log.library or '?'}; {log.chunks} chunk(s)", file=out)
    if log.note:
        print(f"note: {log.note}", file=out)
    oc = log.outcome
    if oc:
        line = f"outcome: {oc.get('status', '?')}"
        if oc.get("error"):
            line += f" ({oc['error']})"
        print(line, file=out)
    elif not log.truncated:
        print("outcome: not recorded", file=out)
    span = f"t = {res.t[0]:.6g} .. {res.t[-1]:.6g} s" if res.t.size else "no rows"
    print(f"rows: {res.t.size}, {span}", file=out)
    meta = log.meta
    if meta.get("scenario_file"):
        print(f"scenario: {meta['scenario_file']}", file=out)
    if log.versions:
        print("versions: " + ", ".join(f"{k} {v}" for k, v in log.versions.items()), file=out)
    print(f"signals ({len(res.signals)}):", file=out)
    w = max((len(s.path) for s in res.signals), default=0)
    for s in res.signals:
        desc = f"  {s.port.description}" if s.port.description else ""
        print(f"  {s.path:<{w}}  {s.port.describe():<16}{desc}", file=out)
    print(f"topics ({len(log.topics)}):", file=out)
    w = max((len(k) for k in log.topics), default=0)
    for name, ti in log.topics.items():
        print(f"  {name:<{w}}  {ti.schema:<26} {ti.messages:>8} messages", file=out)
    if log.metadata:
        print("metadata: " + ", ".join(log.metadata), file=out)
    if log.attachments:
        print("attachments: " + ", ".join(f"{k} ({len(v)} B)" for k, v in log.attachments.items()), file=out)
    if log.summary is not None:
        print("summary: stored (show it with --summary)", file=out)


def summary_json(log: McapLog) -> str | None:
    s = log.summary
    return None if s is None else json.dumps(s, indent=2, sort_keys=False)
