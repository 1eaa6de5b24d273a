"""Quasi-random designs for a sweep's ``random:`` draws (``design: sobol | lhs``).

With ``design: pseudo`` (the default) each case draws from ``default_rng(seed_k)``. With
``sobol`` (scrambled Sobol, ``scipy.stats.qmc.Sobol``) or ``lhs`` (Latin hypercube,
``scipy.stats.qmc.LatinHypercube``) the ``n`` random cases are the rows of one design in
[0, 1)^d seeded by the sweep seed, d = the number of scalar values the draws take (in the order
of the keys): ``uniform``/``factor`` map u to low + (high - low) u, ``normal`` through the normal
ppf, ``choice`` to the index floor(u * len). ``uniform_ball`` is refused (it needs a direction).
A design row that violates a constraint is redrawn pseudo-randomly from the case's seed (the
design's balance is then lost for that case; ``quadform sweep`` counts nothing differently).
A case stays reproducible on its own: the design is a function of (seed, n, d) only.
"""
from __future__ import annotations

import functools
import warnings
from typing import Any

import numpy as np

DESIGNS = ("pseudo", "sobol", "lhs")


class _Counter:
    """Stands for a generator while counting how many unit values the draws take."""

    def __init__(self) -> None:
        self.n = 0

    def _take(self, shape: Any) -> np.ndarray:
        k = int(np.prod(shape)) if shape else 1
        self.n += k
        return np.full(shape or (), 0.5)

    def uniform(self, a: Any, b: Any, size: Any = None) -> Any:
        shape = size or np.broadcast_shapes(np.shape(a), np.shape(b))
        return np.asarray(a) + (np.asarray(b) - np.asarray(a)) * self._take(shape)

    def normal(self, m: Any, s: Any, size: Any = None) -> Any:
        shape = size or np.broadcast_shapes(np.shape(m), np.shape(s))
        return np.asarray(m) + 0.0 * np.asarray(s) * self._take(shape)

    def integers(self, n: int) -> int:
        self._take(())
        return 0


class DesignRow(_Counter):
    """One row of a design, handed to the draws in place of a generator (values in key order)."""

    def __init__(self, row: np.ndarray) -> None:
        super().__init__()
        self.row = row

    def _take(self, shape: Any) -> np.ndarray:
        k = int(np.prod(shape)) if shape else 1
        u = self.row[self.n:self.n + k]
        self.n += k
        return u.reshape(shape) if shape else u[0]

    def normal(self, m: Any, s: Any, size: Any = None) -> Any:
        from scipy.stats import norm

        shape = size or np.broadcast_shapes(np.shape(m), np.shape(s))
        return np.asarray(m) + np.asarray(s) * norm.ppf(self._take(shape))

    def integers(self, n: int) -> int:
        return min(int(self._take(()) * n), n - 1)


@functools.lru_cache(maxsize=4)
def design(kind: str, seed: int, n: int, d: int) -> np.ndarray:
    """The n x d design in [0, 1)^d (a function of its arguments only)."""
    from scipy.stats import qmc

    engine = qmc.Sobol(d, scramble=True, seed=seed) if kind == "sobol" else qmc.LatinHypercube(d, seed=seed)
    with warnings.catch_warnings():  # Sobol: balance properties need n = 2^m; other n are still valid points
        warnings.simplefilter("ignore", UserWarning)
        return engine.random(n)
