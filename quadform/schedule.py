"""The generated loop's calls by address as data: a schedule, not a line of source per block.

The loop of ``quadform.compiled`` used to call each block's trampoline on a line of its own
(``kcall(A[3], tag, 'fffffffii', P, ts, S[24], ..., Ta + 448, PA[3])``), so every new diagram
structure -- a third follower, another controller -- was a new source and a new compile of the
loop (numba: ~1.5 s for Section IV-A's, issue 14). Now a trampoline takes the same three
arguments whatever its kernel: the stage's time, the address of its entries in the table (its
views and, through it, its scalar inputs: ``quadform.kernelcache.trampoline``'s ``s``) and the
address of its pinned parameters. A run of consecutive such calls is rows of an int64 array
``SC`` and one loop over them::

    for j_ in range(SR[r, 0], SR[r, 1]):
        st_ = kcall(A[SC[j_, 1]], tag, 'fii', P, ts, Ta + SC[j_, 2], PA[SC[j_, 3]])

The source then depends on the tableau and on what kinds of calls the diagram makes (held
blocks, events, Python blocks, kernels compiled into the loop), not on which blocks, how many,
their order or slices: Section IV-A with two or three followers and Section IV-B share one
source, one compile, one cache entry (and one entry shipped in a wheel, ``quadform.precompile``).
The calls happen in the same order with the same values, so the bits do not change.

Columns of a row: ``COLUMNS``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: the columns of a row of ``SC``
COLUMNS = ("addr", "table", "params", "slot", "skip")
ADDR, TABLE, PARAMS, SLOT, SKIP = range(len(COLUMNS))
#: the form of every scheduled call: the stage's time, then the table's and the parameters' addresses
LAYOUT = "fii"


@dataclass(frozen=True)
class Call:
    """One call a schedule takes: the trampoline ``A[addr]`` (type ``tag``), its entries at byte
    ``table`` of the table, its pinned parameters ``PA[params]``; ``slot``: the block's index."""

    addr: int
    tag: str
    table: int
    params: int
    slot: int
    path: str
    skip: bool = False  # not called in the stages at the time of the stage before (a source)


class Schedule:
    """The rows and runs of one generated loop (``arrays`` gives ``SC`` and ``SR``)."""

    def __init__(self) -> None:
        self.rows: list[tuple[int, ...]] = []
        self.runs: list[tuple[int, int]] = []
        #: the block path of each row (what the source no longer names)
        self.paths: list[str] = []

    def source(self, calls: Sequence[Call], ind: str, fwhat: int, skip_stages: Sequence[int]) -> list[str]:
        """The lines (indented by ``ind``, in the stage loop) that make ``calls`` in order; a
        failing call sets ``fidx_`` (its slot), ``fwhat_`` and ``stop_`` and leaves the stage loop."""
        tags = {c.tag for c in calls}
        if len(tags) != 1:
            raise AssertionError(f"a schedule's calls have one argument type, got tags {sorted(tags)}")
        r, start = len(self.runs), len(self.rows)
        self.rows += [(c.addr, c.table, c.params, c.slot, int(c.skip)) for c in calls]
        self.paths += [c.path for c in calls]
        self.runs.append((start, len(self.rows)))
        J = ind + "    "
        L = [f"{ind}for j_ in range(SR[{r}, 0], SR[{r}, 1]):  # calls by address, in order (quadform.schedule)"]
        if skip_stages and any(c.skip for c in calls):
            L += [f"{J}if SC[j_, {SKIP}] != 0 and ({' or '.join(f'st == {s}' for s in skip_stages)}):",
                  f"{J}    continue"]
        L += [f"{J}st_ = kcall(A[SC[j_, {ADDR}]], {tags.pop()!r}, {LAYOUT!r}, P, ts, Ta + SC[j_, {TABLE}], PA[SC[j_, {PARAMS}]])",
              f"{J}if st_ != 0:",
              f"{J}    fidx_ = SC[j_, {SLOT}]; fwhat_ = {fwhat}  # info written at the end (_single_exit)",
              f"{J}    stop_ = True",
              f"{J}    break",
              f"{ind}if stop_:",
              f"{ind}    break"]
        return L

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``SC`` (a row per call) and ``SR`` (each run's first and end row)."""
        SC = np.array(self.rows or [(0,) * len(COLUMNS)], dtype=np.int64).reshape(-1, len(COLUMNS))
        SR = np.array(self.runs or [(0, 0)], dtype=np.int64).reshape(-1, 2)
        return SC, SR
