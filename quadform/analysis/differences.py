"""Central finite differences, with a step that balances truncation and rounding, and kinks.

Step: h_j = (eps)^(1/3) max(1, |z_j|) ~ 6.1e-6 max(1, |z_j|). A central difference errs by
h^2 |f'''| / 6 (truncation) plus about eps |f| / h (rounding); this h balances the two.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["KINK_TOL", "STEP", "Kink", "central_jacobian"]

#: the relative finite-difference step (module docstring)
STEP = float(np.finfo(float).eps ** (1 / 3))
#: one-sided slopes further apart than this (relative) mark a kink (``central_jacobian``)
KINK_TOL = 1e-3


def central_jacobian(F: Any, z0: np.ndarray, step: float = STEP, kinks: list | None = None) -> np.ndarray:
    """dF/dz at z0, column by column, (F(z + h e_j) - F(z - h e_j)) / 2h with h = step max(1, |z_j|).

    ``kinks``: a list that receives ``Kink``s, the columns where the one-sided differences
    disagree by more than ``KINK_TOL`` max(1, |dF/dz|) (for a smooth F they differ by h |F''|,
    ~1e-5 |F''|): F is not differentiable there (a saturation at its bound) and the central
    difference is the mean of the two one-sided slopes.
    """
    f0 = np.asarray(F(z0), dtype=float)
    J = np.empty((f0.size, z0.size))
    for j in range(z0.size):
        h = step * max(1.0, abs(z0[j]))
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h
        zm[j] -= h
        fp, fm = np.asarray(F(zp), dtype=float), np.asarray(F(zm), dtype=float)
        J[:, j] = (fp - fm) / (zp[j] - zm[j])
        if kinks is not None and f0.size:
            fwd, bwd = (fp - f0) / (zp[j] - z0[j]), (f0 - fm) / (z0[j] - zm[j])
            gap = np.abs(fwd - bwd) - KINK_TOL * np.maximum(1.0, np.abs(J[:, j]))
            i = int(np.argmax(gap))
            if gap[i] > 0:
                kinks.append(Kink(j, i, float(fwd[i]), float(bwd[i])))
    return J


@dataclass
class Kink:
    """A point where F is not differentiable: column ``col`` (variable), row ``row``, the two slopes."""

    col: int
    row: int
    forward: float
    backward: float
