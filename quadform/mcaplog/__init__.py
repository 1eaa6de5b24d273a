"""MCAP logging of quadform runs, for Foxglove and for reloading results bit for bit.

* ``McapSink(path)``: a simulator sink writing an MCAP file (``writer``);
* ``load_mcap(path) -> Result``, ``read_mcap``, ``load_truncated`` (``reader``);
* ``LiveSink``: the same topics served live over the Foxglove WebSocket protocol (``live``);
* ``plot_result(result, outdir)``: PNG figures from a result (``plot``);
* ``build_layout(signals, meta)``: a Foxglove layout for a log's topics (``layout``);
* ``register(subparsers)``: the ``replay`` CLI verb (``cli``).

Topic conventions are documented in ``quadform.mcaplog.topics``; the bodies of the 3D scene and
what domain packages add to logs through scene decorators (``quadform.scene`` entry points) in
``quadform.mcaplog.cast``.
"""
from __future__ import annotations

from typing import Any

__all__ = ["McapSink", "LiveSink", "load_mcap", "read_mcap", "load_truncated", "McapLog", "McapLogError",
           "TruncatedLogError", "plot_result", "build_layout", "register"]

_WHERE = {
    "McapSink": "writer", "LiveSink": "live", "load_mcap": "reader", "read_mcap": "reader",
    "load_truncated": "reader", "McapLog": "reader", "McapLogError": "errors", "TruncatedLogError": "errors",
    "plot_result": "plot", "build_layout": "layout", "register": "cli",
}


def __getattr__(name: str) -> Any:  # lazy: importing the package does not pull in foxglove/matplotlib
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(name)
    import importlib

    return getattr(importlib.import_module(f"{__name__}.{mod}"), name)
