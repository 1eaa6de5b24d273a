"""Sampled-data execution of a continuous block (``sample_time:`` on a block in a scenario).

The wrapped block's outputs are computed at the sample hits and held (zero-order hold); its
continuous state is advanced from hit to hit by one classical RK4 step of its own
``derivatives`` with the inputs held at their sampled values. This is how a controller
designed in continuous time runs on a digital computer at a period T.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .block import Block
from .errors import ParamError


class SampledBlock(Block):
    """Discrete-time view of a continuous block ``inner`` at period ``T``."""

    type_name = "sampled"

    def __init__(self, inner: Block, T: float) -> None:  # noqa: D107 - not built from params
        self.name = inner.name
        self.inner = inner
        self.p = inner.p
        self.inputs, self.outputs, self.feedthrough = inner.inputs, inner.outputs, inner.feedthrough
        self.x0, self.state_names = inner.x0, inner.state_names
        self.sample_time = T
        self.type_name = inner.type_name

    def output(self, t: float, x: np.ndarray, u: tuple, p: Any) -> tuple:
        return self.inner.output(t, x, u, p)

    def update(self, t: float, x: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        if not x.size:
            return x
        f, h = self.inner.derivatives, self.sample_time
        k1 = f(t, x, u, p)
        k2 = f(t + h / 2, x + h / 2 * k1, u, p)
        k3 = f(t + h / 2, x + h / 2 * k2, u, p)
        k4 = f(t + h, x + h * k3, u, p)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def initialize(self, t0: float, x0: np.ndarray, u: tuple, p: Any) -> np.ndarray:
        return self.inner.initialize(t0, x0, u, p)

    def start(self, t0: float) -> None:
        self.inner.start(t0)

    def stop(self) -> None:
        self.inner.stop()

    def __getattr__(self, name: str) -> Any:  # guard_settings() etc. of the inner block
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


def sampled(block: Block, T: float) -> Block:
    """Run ``block`` at period T: a discrete block gets its period, a continuous one is wrapped."""
    if not T > 0:
        raise ParamError(f"block {block.name!r}: sample_time must be > 0, got {T}")
    from .block import CoSimBlock

    if block.is_discrete or isinstance(block, CoSimBlock):
        block.sample_time = T  # a discrete block's period / a co-simulation block's communication step
        return block
    return SampledBlock(block, T)  # a stateless block becomes a sample-and-hold of its outputs
