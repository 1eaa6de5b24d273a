"""The generated loop's calls by address as data: a schedule, not a line of source per block.

The loop of ``quadform.compiled`` used to call each block's trampoline on a line of its own
(``kcall(A[3], tag, 'fffffffii', P, ts, S[24], ..., Ta + 448, PA[3])``): the source, and so the
compile (numba: ~0.1 s per call site, ~1.6 s for Section IV-A's loop), grew with the diagram,
and every new diagram structure -- a third follower -- compiled a new loop (issue 14). Here a run
of consecutive calls that differ only in numbers (which trampoline, which entries of the table,
which inputs, which parameters) becomes rows of an int64 array ``SC`` and one loop over them::

    for j_ in range(SR[r, 0], SR[r, 1]):
        if SC[j_, 0] == 0:
            st_ = kcall(A[SC[j_, 1]], tag_0, 'fffii', P, ts, S[SC[j_, 6]], S[SC[j_, 7]], Ta + SC[j_, 2], PA[SC[j_, 3]])
        elif ...

with one ``kcall`` per *group* -- trampolines of one argument layout and type tag (the
signature numba must know when it compiles the call) -- instead of one per block. The source
then depends on the groups, the tableau and the kinds of blocks, not on their number, order or
slices: Section IV-A with two or with five followers is one source, one compile, one cache entry
(or one entry shipped in a wheel, ``quadform.precompile``). The calls happen in the same order,
with the same arguments, so the bits do not change.

Columns of a row (``COLUMNS``), then the indices in ``S`` of the call's float inputs (after the
time, which is always the stage's ``ts``), padded with zeros.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

#: the columns of a row of ``SC``; the float inputs' indices in ``S`` follow
COLUMNS = ("group", "addr", "table", "params", "slot", "skip")
GROUP, ADDR, TABLE, PARAMS, SLOT, SKIP = range(len(COLUMNS))
_S_INDEX = re.compile(r"S\[(\d+)\]$")


@dataclass(frozen=True)
class Call:
    """One call by address a schedule can take: the trampoline ``A[addr]`` of type ``tag`` and
    ``layout`` (``'f' * n + 'ii'``), its floats ``ts`` then ``S[i]`` for i in ``floats``, its
    entries at byte ``table`` of the table, its pinned parameters ``PA[params]``."""

    addr: int
    tag: str
    layout: str
    floats: tuple[int, ...]
    table: int
    params: int
    slot: int
    path: str
    skip: bool = False  # not called in the stages at the time of the stage before (a source)


def float_indices(floats: Sequence[str], tvar: str) -> tuple[int, ...] | None:
    """The indices in ``S`` of a call's float arguments ``[tvar, 'S[i]', ...]``, or None if they
    are not of that form (the call stays a line of its own)."""
    if not floats or floats[0] != tvar:
        return None
    out = []
    for f in floats[1:]:
        m = _S_INDEX.match(f)
        if m is None:
            return None
        out.append(int(m.group(1)))
    return tuple(out)


class Schedule:
    """The rows and runs of one generated loop (``arrays`` gives ``SC`` and ``SR``)."""

    def __init__(self) -> None:
        self.rows: list[list[int]] = []
        self.runs: list[tuple[int, int]] = []
        #: the block path of each row (what the source no longer names)
        self.paths: list[str] = []

    def source(self, calls: Sequence[Call], ind: str, fwhat: int, skip_stages: Sequence[int]) -> list[str]:
        """The lines (indented by ``ind``, in the stage loop) that make ``calls`` in order; a
        failing call sets ``fidx_`` (its slot), ``fwhat_`` and ``stop_`` and leaves the stage loop."""
        r = len(self.runs)
        groups = sorted({(c.layout, c.tag) for c in calls}, key=lambda g: (len(g[0]), g[1]))
        start = len(self.rows)
        for c in calls:
            self.rows.append([groups.index((c.layout, c.tag)), c.addr, c.table, c.params, c.slot, int(c.skip), *c.floats])
            self.paths.append(c.path)
        self.runs.append((start, len(self.rows)))
        J = ind + "    "
        L = [f"{ind}for j_ in range(SR[{r}, 0], SR[{r}, 1]):  # calls by address, in order (quadform.schedule)"]
        if skip_stages and any(c.skip for c in calls):
            L += [f"{J}if SC[j_, {SKIP}] != 0 and ({' or '.join(f'st == {s}' for s in skip_stages)}):",
                  f"{J}    continue"]
        for g, (layout, tag) in enumerate(groups):
            floats = "".join(f"S[SC[j_, {len(COLUMNS) + m}]], " for m in range(len(layout) - 3))
            call = f"kcall(A[SC[j_, {ADDR}]], {tag!r}, {layout!r}, P, ts, {floats}Ta + SC[j_, {TABLE}], PA[SC[j_, {PARAMS}]])"
            if len(groups) == 1:
                L.append(f"{J}st_ = {call}")
            else:
                head = "if" if g == 0 else "elif"
                L += [f"{J}{head} SC[j_, {GROUP}] == {g}:" if g < len(groups) - 1 else f"{J}else:", f"{J}    st_ = {call}"]
        L += [f"{J}if st_ != 0:",
              f"{J}    fidx_ = SC[j_, {SLOT}]; fwhat_ = {fwhat}  # info written at the end (_single_exit)",
              f"{J}    stop_ = True",
              f"{J}    break",
              f"{ind}if stop_:",
              f"{ind}    break"]
        return L

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``SC`` (a row per call, zero-padded) and ``SR`` (each run's first and end row)."""
        width = max([len(COLUMNS), *map(len, self.rows)])
        SC = np.zeros((max(len(self.rows), 1), width), dtype=np.int64)
        for i, row in enumerate(self.rows):
            SC[i, : len(row)] = row
        SR = np.array(self.runs or [(0, 0)], dtype=np.int64).reshape(-1, 2)
        return SC, SR
