"""``quadform linearize SCENARIO``: the state-space model of a scenario at an operating point.

``--block PATH`` linearizes one block (all its inputs and outputs); ``--inputs a.u,b.v
--outputs c.y`` cuts the named input ports open as u and reads the named outputs as y, with
every continuous state of the diagram as x. The operating point is the state at ``--at T``
(default: the start) or the trim of ``--trim SPEC.yaml`` (``quadform.analysis.trim``). Prints
A, B, C, D with their row and column names; ``--json`` prints them as JSON, ``--out SYS.npz``
writes them (with the names) for numpy.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

NAME = "linearize"
HELP = "linearize a scenario at an operating point (state-space matrices)"
DESCRIPTION = ("Linearize a scenario (continuous blocks only) at time --at T or at the trim of --trim SPEC.yaml, "
               "by central finite differences; print A, B, C, D named after the diagram's paths.")


def _names(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario YAML file or shipped name")
    p.add_argument("--block", metavar="PATH", help="linearize this block alone (all its inputs and outputs)")
    p.add_argument("--inputs", type=_names, default=[], metavar="A.U,B.V", help="input ports cut open as the inputs u")
    p.add_argument("--outputs", type=_names, default=[], metavar="C.Y,...", help="output ports read as the outputs y")
    p.add_argument("--at", type=float, metavar="T", help="operating point: the state after running to T s (default: the start)")
    p.add_argument("--trim", metavar="SPEC.yaml", help="operating point: the trim of this spec (free, fix, guess, derivatives)")
    p.add_argument("--method", choices=("auto", "differences", "blockwise"), default="auto",
                   help="central differences of the whole diagram, or block by block (exact Jacobians where a block "
                        "gives them: FMU directional derivatives); auto: blockwise if a block can (default)")
    p.add_argument("--set", action="append", metavar="K=V", help="override a scenario value (repeatable)")
    p.add_argument("--json", action="store_true", help="print the matrices, names and operating point as JSON")
    p.add_argument("--out", metavar="SYS.npz", help="write A, B, C, D and the names to a numpy .npz file")


def run(args: argparse.Namespace) -> int:
    from ..analysis.linearize import Cut, load, operating_point
    from ..errors import ParamError
    from ..outputs import check_file

    if args.block is None and not args.inputs and not args.outputs and not args.trim:
        raise ParamError("linearize: give --block PATH, or --inputs/--outputs (ports as BLOCK.PORT, comma-separated)")
    if args.trim and args.at is not None:
        raise ParamError("linearize: --at and --trim exclude each other (give 'at:' in the trim spec)")
    from ..scenario import load_scenario

    sc = load_scenario(args.scenario, args.set or ())
    built, options = load(sc)
    if args.out:
        check_file(args.out, "--out")
    trim_info: dict[str, Any] | None = None
    if args.trim:
        from ..analysis.trim import trim_spec

        tr = trim_spec(sc, _read_spec(args.trim), inputs=args.inputs,
                       outputs=args.outputs, block=args.block, where=args.trim)
        if not tr.success:
            raise ParamError(f"{args.trim}: trim did not converge: largest residual {tr.residual:.3g} in {tr.worst} "
                             f"({tr.message}); free: {', '.join(tr.free) or '(none)'}")
        cut, op = tr.cut, tr.op
        trim_info = {"residual": tr.residual, "free": tr.free}
    else:
        cut = Cut(built, args.inputs, args.outputs, args.block)
        op = operating_point(cut, options, args.at)
    A, B, C, D = cut.jacobians(op, method=args.method)
    for k in cut.kinks:
        print(f"warning: {k}", file=sys.stderr)
    doc = {"name": built.name, "t": op.t, "states": cut.state_names, "inputs": cut.input_names, "outputs": cut.output_names,
           "A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(), "operating_point": op.as_dict(), "kinks": cut.kinks,
           "method": cut.method, "jacobians": cut.sources}
    if trim_info is not None:
        doc["trim"] = trim_info
    if args.out:
        _write_npz(args.out, A, B, C, D, cut, op)
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        print(format_system(doc))
    return 0


def _read_spec(path: str) -> Any:
    from ..errors import ParamError
    from ..yamlio import load_yaml

    try:
        text = Path(path).read_text()
    except OSError as e:
        raise ParamError(f"--trim {path}: cannot read: {e.strerror or e}") from None
    return load_yaml(text, path)


def _write_npz(path: str, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, cut: Any, op: Any) -> None:
    from ..outputs import WriteError

    try:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as f:
            np.savez(f, A=A, B=B, C=C, D=D, states=np.array(cut.state_names), inputs=np.array(cut.input_names),
                     outputs=np.array(cut.output_names), x0=op.x, u0=op.u, t=np.array(op.t))
    except OSError as e:
        raise WriteError(f"cannot write --out {path}: {e.strerror or e}") from None


def _matrix(name: str, M: list, rows: list[str], cols: list[str]) -> str:
    if not rows or not cols:
        return f"{name} = [] ({len(rows)} x {len(cols)})"
    w = max(10, *(len(c) for c in cols))
    rw = max(len(r) for r in rows)
    lines = [f"{name} =", " " * (rw + 2) + " ".join(c.rjust(w) for c in cols)]
    for r, row in zip(rows, M):
        lines.append(r.ljust(rw + 2) + " ".join(_num(v).rjust(w) for v in row))
    return "\n".join(lines)


def _num(v: float) -> str:
    return "0" if v == 0 or abs(v) < 1e-12 else f"{v:.6g}"


def format_system(doc: dict[str, Any]) -> str:
    """The matrices with their row and column names (entries below 1e-12 in magnitude print as 0)."""
    head = (f"{doc['name']}: linearized at t = {doc['t']:g} s: {len(doc['states'])} states, "
            f"{len(doc['inputs'])} inputs, {len(doc['outputs'])} outputs")
    if "trim" in doc:
        head += f" (trimmed, residual {doc['trim']['residual']:.2g}; free: {', '.join(doc['trim']['free'])})"
    op = doc["operating_point"]
    u0 = ", ".join(f"{k} = {v:.6g}" for k, v in op["u"].items())
    exact = [b for b, how in doc.get("jacobians", {}).items() if how.startswith("exact")]
    how = (f"method: {doc['method']}" + (f" (exact Jacobians from {', '.join(exact)})" if exact else "")) if doc.get("method") else ""
    parts = [head + (f"\n{how}" if how else ""), f"inputs at the operating point: {u0 or '(none)'}",
             _matrix("A", doc["A"], doc["states"], doc["states"]), _matrix("B", doc["B"], doc["states"], doc["inputs"]),
             _matrix("C", doc["C"], doc["outputs"], doc["states"]), _matrix("D", doc["D"], doc["outputs"], doc["inputs"])]
    return "\n\n".join(parts)
