"""The formation's safety margin of a run, for ``quadform.analysis.falsify``.

For each follower of the ``formation:`` section, ``min over logged t of min(l - r_a, r_c - l)``
[m] (the sensor's distance ``l``, the link's ``r_a`` and ``r_c``): positive while the safety
condition r_a < l < r_c (Section II-D) held at every logged sample, negative by how far it was
broken. A run without a formation has no margins.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .section import formation_of


def safety_margins(sc: Any, result: Any) -> dict[str, float]:
    """``{follower name: margin}`` of ``result``, a run of the loaded scenario ``sc``."""
    out = {}
    for f in formation_of(sc):
        if not f.get("sensor"):
            continue
        l = np.asarray(result[f"{f['sensor']}.l"], dtype=float).reshape(-1)
        out[str(f["name"])] = float(min(np.min(l - f["r_a"]), np.min(f["r_c"] - l))) if l.size else float("-inf")
    return out
