"""Block-by-block linearization: each block's local Jacobians, composed through the wiring.

For every block b of the cut diagram, at the operating point, (A_b, B_b, C_b, D_b) are the
Jacobians of its derivatives and outputs with respect to its own states and inputs: exact where
the block gives them (``Block.jacobian``, e.g. a Model Exchange FMU's directional derivatives,
``quadform.fmu.jacobian``), else central differences of the block's own ``output`` and
``derivatives`` (``differences.central_jacobian``). With s the vector of every output signal,

    ds = Gx dx + Gs ds + E du      (C_b, D_b placed by the wiring; E: the cut inputs)
    dx' = Fx dx + Fs ds            (A_b, B_b)

and, the diagram having no algebraic loop (Gs is nilpotent), ds = (I - Gs)^-1 (Gx dx + E du):
A = Fx + Fs M_x, B = Fs M_u, and C, D the rows of M for the chosen outputs -- the chain rule that
the whole-diagram differences apply numerically (Simulink's block-by-block linearization).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .differences import Kink, central_jacobian

EXACT = "exact (the block's own Jacobian: FMU directional derivatives)"
DIFFERENCES = "central differences of the block"


def _indices(slices: list[slice]) -> np.ndarray:
    return np.concatenate([np.arange(sl.start, sl.stop) for sl in slices]) if slices else np.zeros(0, dtype=int)


def _local_differences(b: Any, t: float, x0: np.ndarray, u0: list[np.ndarray], step: float,
                       kinks: list[Kink]) -> tuple[np.ndarray, ...]:
    """(A_b, B_b, C_b, D_b) of one block by central differences of output then derivatives
    (in the engine's order: a fused block computes dx/dt in ``output``)."""
    nx, shapes = x0.size, [np.shape(v) for v in u0]
    sizes = [int(np.prod(sh)) for sh in shapes]

    def F(z: np.ndarray) -> np.ndarray:
        x, k, u = z[:nx].copy(), nx, []
        for sh, n in zip(shapes, sizes):
            u.append(z[k:k + n].reshape(sh).copy())
            k += n
        y = [np.array(v, dtype=float).ravel() for v in b.output(t, x, tuple(u), b.p)]
        dx = np.asarray(b.derivatives(t, x, tuple(u), b.p), dtype=float).ravel() if nx else np.zeros(0)
        return np.concatenate([dx, *y]) if y else dx

    z0 = np.concatenate([x0, *[np.asarray(v, dtype=float).ravel() for v in u0]])
    J = central_jacobian(F, z0, step, kinks)
    return J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]


def blockwise_jacobians(cut: Any, op: Any, step: float) -> tuple[Any, ...]:
    """(A, B, C, D, sources, kink messages) of ``cut`` (a ``linearize.Cut``, started) at ``op``."""
    from .linearize import _EXT, element_names

    sim, nx, nu = cut.sim, cut.nx, cut.nu
    k = 0
    for v, n in zip(cut.ext.values, cut.u_sizes):
        v[:] = op.u[k:k + n]
        k += n
    sim.evaluate(op.t, np.asarray(op.x, dtype=float))
    offsets = {s.path: slice(s.offset, s.offset + s.port.size) for s in sim.signals}
    nS = sim.S.size
    Gx, Gs, E = np.zeros((nS, nx)), np.zeros((nS, nS)), np.zeros((nS, nu))
    Fx, Fs = np.zeros((nx, nx)), np.zeros((nx, nS))
    k = 0
    for i, n in enumerate(cut.u_sizes):
        rows = _indices([offsets[f"{_EXT}.u{i}"]])
        E[rows, np.arange(k, k + n)] = 1.0
        k += n
    sources: dict[str, str] = {}
    messages: list[str] = []
    for s in sim.slots:
        if s.path == _EXT:
            continue
        b = s.block
        ins = [offsets[cut.diagram.drivers[f"{s.path}.{q.name}"]] for q in b.inputs]
        x0 = np.array(s.x_view, dtype=float)
        u0 = [np.array(v, dtype=float) for v in s.u]
        exact = b.jacobian(op.t, x0, tuple(u0), b.p)
        if exact is not None:
            Ab, Bb, Cb, Db = (np.asarray(m, dtype=float) for m in exact)
            sources[s.path] = EXACT
        else:
            kinks: list[Kink] = []
            Ab, Bb, Cb, Db = _local_differences(b, op.t, x0, u0, step, kinks)
            sources[s.path] = DIFFERENCES
            cols = [f"{s.path}.{n}" for n in b.state_names] + [e for q in b.inputs for e in element_names(f"{s.path}.{q.name}", q)]
            rows = [f"d/dt {s.path}.{n}" for n in b.state_names] + [e for q in b.outputs for e in element_names(f"{s.path}.{q.name}", q)]
            messages += [f"{cols[q.col]}: not differentiable here (one-sided slopes of {rows[q.row]}: {q.forward:.6g} and "
                         f"{q.backward:.6g}); the central difference is their mean" for q in kinks]
        xr, yr, uc = np.arange(s.xs.start, s.xs.stop), _indices(s.out), _indices(ins)
        Fx[np.ix_(xr, xr)] = Ab
        np.add.at(Fs, (xr[:, None], uc[None, :]), Bb)
        Gx[np.ix_(yr, xr)] = Cb
        np.add.at(Gs, (yr[:, None], uc[None, :]), Db)
    M = np.linalg.solve(np.eye(nS) - Gs, np.hstack([Gx, E]))
    sel = _indices(cut.out_slices)
    A, B = Fx + Fs @ M[:, :nx], Fs @ M[:, nx:]
    C, D = M[sel, :nx].reshape(sel.size, nx), M[sel, nx:].reshape(sel.size, nu)
    return A, B, C, D, sources, messages
