"""Sampled-data execution of a continuous block (``sample_time:`` on a block in a scenario).

The wrapped block's outputs are computed at the sample hits and held (zero-order hold); its
continuous state is advanced from hit to hit by one classical RK4 step of its own
``derivatives`` with the inputs held at their sampled values (``quadform.integrators.RK4``,
the tableau the engine's fixed-step integrator and the compiled path use as well). This is how
a controller designed in continuous time runs on a digital computer at a period T.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .block import Block, CoSimBlock
from .errors import ParamError
from .integrators import RK4
from .kernel import Kernel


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
        f = self.inner.derivatives
        return RK4.step(lambda ts, xs: f(ts, xs, u, p), t, x, self.sample_time)

    def kernel(self) -> Kernel | None:
        """The inner block's (continuous-time) kernel: the compiled path generates the RK4 update."""
        return self.inner.kernel()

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
    if block.is_discrete or isinstance(block, CoSimBlock):
        block.sample_time = T  # a discrete block's period / a co-simulation block's communication step
        return block
    return SampledBlock(block, T)  # a stateless block becomes a sample-and-hold of its outputs
