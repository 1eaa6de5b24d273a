"""Trim: an operating point whose state derivatives take given values (hover, steady climb).

The unknowns are the ``free`` states and cut inputs (by name: ``plant.phi``, ``plant.u``, a whole
vector port ``plant.tau``, or a glob ``plant.*``); every other variable is fixed, at ``fix``'s
value or at the operating point of time ``at``. The residual is dx/dt - target over the
constrained derivatives: ``derivatives`` maps state names to targets (default 0 for every state;
``None`` leaves one unconstrained), e.g. a steady climb fixes ``plant.vz: 1`` and asks
``derivatives: {plant.z: 1}``. Solved by ``scipy.optimize.least_squares`` with the Jacobian of
``central_jacobian``; converged when max |residual| <= ``tol``.

A spec file (``quadform linearize --trim SPEC.yaml``) holds the same keys: ``inputs``,
``outputs``, ``free``, ``fix``, ``guess``, ``derivatives``, ``at``, ``tol``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from ..errors import ParamError
from .differences import central_jacobian
from .linearize import Cut, OperatingPoint, load, operating_point

SPEC_KEYS = ("inputs", "outputs", "free", "fix", "guess", "derivatives", "at", "tol")


@dataclass
class TrimResult:
    """The trimmed operating point, its largest residual (named) and whether it converged."""

    op: OperatingPoint
    residual: float
    worst: str
    success: bool
    message: str
    cut: Cut = field(repr=False)
    free: list[str] = field(default_factory=list)

    def linearize(self, step: float | None = None) -> Any:
        """The python-control ``StateSpace`` at the trimmed point."""
        return self.cut.state_space(self.op) if step is None else self.cut.state_space(self.op, step)


def expand(pattern: str, names: list[str], what: str) -> list[str]:
    """Names matching ``pattern``: itself, its elements (``plant.tau`` -> ``plant.tau[i]``), or a glob."""
    pattern = str(pattern).strip()
    rx = re.compile(re.escape(pattern).replace(r"\*", ".*").replace(r"\?", ".") + r"(\[\d+\])?")
    out = [n for n in names if rx.fullmatch(n)]
    if not out:
        shown = ", ".join(names[:16]) + (", ..." if len(names) > 16 else "")
        raise ParamError(f"{what}: {pattern!r} names no state or cut input; they are: {shown or '(none)'}")
    return out


def _assign(values: Mapping[str, Any] | None, names: list[str], what: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, v in (values or {}).items():
        hit = expand(key, names, what)
        try:
            arr = np.atleast_1d(np.asarray(v, dtype=float)).reshape(-1)
        except (TypeError, ValueError):
            raise ParamError(f"{what}: {key!r} needs a number or a list of numbers, got {v!r}") from None
        if arr.size not in (1, len(hit)):
            raise ParamError(f"{what}: {key!r} names {len(hit)} values but {arr.size} are given")
        for i, n in enumerate(hit):
            out[n] = float(arr[0] if arr.size == 1 else arr[i])
    return out


def trim(target: Any, *, inputs: Iterable[str] = (), outputs: Iterable[str] = (), free: Iterable[str] = (),
         fix: Mapping[str, Any] | None = None, guess: Mapping[str, Any] | None = None,
         derivatives: Mapping[str, Any] | None = None, at: float | None = None, overrides: Iterable[str] = (),
         tol: float = 1e-9, block: str | None = None) -> TrimResult:
    """Solve for the ``free`` variables so that dx/dt meets ``derivatives`` (module docstring)."""
    from scipy.optimize import least_squares

    built, options = load(target, overrides)
    cut = Cut(built, inputs, outputs, block)
    op0 = operating_point(cut, options, at)
    names = cut.state_names + cut.input_names
    z = np.concatenate([op0.x, op0.u]).astype(float)
    fixed = _assign(fix, names, "fix")
    free_names = [n for pat in free for n in expand(pat, names, "free") if n not in fixed]
    free_names = list(dict.fromkeys(free_names))
    for n, v in {**fixed, **_assign(guess, names, "guess")}.items():
        z[names.index(n)] = v
    target_dx = np.zeros(cut.nx)
    constrained = np.ones(cut.nx, dtype=bool)
    for key, v in (derivatives or {}).items():
        for n in expand(key, cut.state_names, "derivatives"):
            i = cut.state_names.index(n)
            if v is None or (isinstance(v, str) and v.strip().lower() == "free"):
                constrained[i] = False
            else:
                try:
                    target_dx[i] = float(v)
                except (TypeError, ValueError):
                    raise ParamError(f"derivatives: {key!r} needs a number (or null: unconstrained), got {v!r}") from None
    idx = np.array([names.index(n) for n in free_names], dtype=int)
    nx = cut.nx

    def resid(zf: np.ndarray) -> np.ndarray:
        zz = z.copy()
        zz[idx] = zf
        dx, _ = cut.evaluate(op0.t, zz[:nx], zz[nx:])
        return (dx - target_dx)[constrained]

    with cut.started():
        if idx.size:
            sol = least_squares(resid, z[idx], jac=lambda zf: central_jacobian(resid, zf), method="trf",
                                xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200)
            z[idx] = sol.x
            message = sol.message
        else:
            message = "no free variables"
        r = resid(z[idx]) if constrained.any() else np.zeros(0)
    cnames = [n for n, c in zip(cut.state_names, constrained) if c]
    k = int(np.argmax(np.abs(r))) if r.size else 0
    res = float(np.abs(r).max()) if r.size else 0.0
    op = OperatingPoint(op0.t, z[:nx].copy(), z[nx:].copy(), list(cut.state_names), list(cut.input_names))
    return TrimResult(op, res, f"d/dt {cnames[k]}" if r.size else "", res <= tol, message, cut, free_names)


def trim_spec(target: Any, spec: Mapping[str, Any], *, inputs: Iterable[str] = (), outputs: Iterable[str] = (),
              overrides: Iterable[str] = (), block: str | None = None, where: str = "trim spec") -> TrimResult:
    """``trim`` from a spec mapping (a ``--trim`` file); ``inputs``/``outputs`` given here win over the spec's."""
    if not isinstance(spec, Mapping):
        raise ParamError(f"{where}: expected a mapping with keys {', '.join(SPEC_KEYS)}")
    unknown = [k for k in spec if k not in SPEC_KEYS]
    if unknown:
        raise ParamError(f"{where}: unknown key {unknown[0]!r}; expected {', '.join(SPEC_KEYS)}")
    for k in ("fix", "guess", "derivatives"):
        if spec.get(k) is not None and not isinstance(spec[k], Mapping):
            raise ParamError(f"{where}: {k!r} must map names to values")
    for k in ("inputs", "outputs", "free"):
        if spec.get(k) is not None and not isinstance(spec[k], (list, str)):
            raise ParamError(f"{where}: {k!r} must be a list of names")
    seq = lambda v: [v] if isinstance(v, str) else list(v or ())
    return trim(target, inputs=list(inputs) or seq(spec.get("inputs")), outputs=list(outputs) or seq(spec.get("outputs")),
                free=seq(spec.get("free")), fix=spec.get("fix"), guess=spec.get("guess"), derivatives=spec.get("derivatives"),
                at=spec.get("at"), overrides=overrides, tol=float(spec.get("tol", 1e-9)), block=block)
