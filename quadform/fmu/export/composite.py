"""A subsystem (or the whole scenario) as one kernel, for ``quadform fmu export --block SUB`` / ``--block .``.

The inner blocks' kernels are called in the engine's evaluation order (``BuiltDiagram.blocks``)
from one generated Python function (numba-compiled by ``native.py`` like a block's own kernel),
as the compiled loop calls them in one stage (``quadform.compiled``): every inner output goes to
a scratch signal buffer ``W`` (a kernel parameter copied per call), each inner input reads ``W``
or the composite's own input; then the derivatives (a fused kernel whose inputs change after its
call is called again, as in the loop). The composite is ``fused``: its ``output`` also writes dx.

``Composite`` is the Block-like view the table and the wrapper read: the subsystem's declared
inputs and outputs (the whole scenario: no inputs, every block output ``path.port``), the inner
states named ``<inner path>.<state>``, the float parameters named ``<inner path>.<param>``, and
the direct feedthrough from each input to each output traced through the inner blocks.
"""
from __future__ import annotations

import re
from collections import namedtuple
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from ...diagram import Diagram
from ...kernel import Kernel
from ...ports import Port

WHOLE = "."  # --block . : the whole scenario


@dataclass(frozen=True)
class VarPort:
    """A port of the composite: a Port's name (any FMU variable name, e.g. ``f1.plant.p``), shape, unit."""

    name: str
    shape: tuple[int, ...]
    unit: str
    description: str

    @property
    def size(self) -> int:
        return int(np.prod(self.shape)) if self.shape else 1


def _var(q: Port, name: str) -> VarPort:
    return VarPort(name, tuple(q.shape), q.unit, q.description)


@dataclass
class Composite:
    """The Block-like view of a subsystem: ports, states, feedthrough (no Python methods)."""

    name: str
    type_name: str
    inputs: list[VarPort]
    outputs: list[VarPort]
    state_names: list[str]
    deps: dict[str, tuple[str, ...]]
    n_indicators: int = 0
    is_discrete: bool = False
    p: Any = None
    params: ClassVar[list] = []  # no ParamSpecs (read as type(block).params)

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def depends_on(self, output: str) -> tuple[str, ...]:
        return self.deps[output]

    def with_port_names(self, names: dict[str, str]) -> "Composite":
        """A copy whose ports are renamed by ``names`` (display name -> identifier)."""
        return replace(self, inputs=[replace(q, name=names[q.name]) for q in self.inputs],
                       outputs=[replace(q, name=names[q.name]) for q in self.outputs],
                       deps={names[o]: tuple(names[i] for i in d) for o, d in self.deps.items()})


@dataclass
class Plan:
    """A composite kernel and what the export needs around it."""

    block: Composite  # display names (the FMU's variables)
    ident: Composite  # the same with identifier port names (the cfunc wrapper's arguments)
    kernel: Kernel
    param_names: dict[str, tuple[str, str, str]]  # params field -> (FMU name, unit, doc)
    members: list[tuple[str, Any]]  # (path, block) in evaluation order
    inputs: dict[str, str]  # exported input -> its driver signal outside
    outputs: dict[str, str]  # exported output -> inner signal


def find_diagram(root: Diagram, path: str) -> Diagram | None:
    """The sub-diagram at dotted ``path`` (None if there is none)."""
    d: Any = root
    for part in path.split("."):
        d = d.elements.get(part) if isinstance(d, Diagram) else None
        if d is None:
            return None
    return d if isinstance(d, Diagram) else None


def _ident(name: str, taken: set[str]) -> str:
    s = re.sub(r"\W", "_", name)
    s = s if re.match(r"[A-Za-z_]", s) else f"v_{s}"
    while s in taken:
        s += "_"
    taken.add(s)
    return s


def _spec(block: Any, name: str, value: Any) -> Any:
    """The block's float ``Param`` ``name`` if the kernel's value is that parameter's, else None."""
    spec = next((q for q in type(block).params if q.name == name), None)
    if spec is None or spec.kind != "float" or not isinstance(value, float):
        return None
    return spec if getattr(block.p, name, None) == value else None


def _tuple_names(block: Any, params: tuple) -> list[str]:
    """Names for a plain-tuple kernel's params: the block's float Param of the same value where
    exactly one has it (e.g. the plant's m, g), else ``P<i>``."""
    floats = [q.name for q in type(block).params if q.kind == "float"]
    out: list[str] = []
    for i, v in enumerate(params):
        same = [n for n in floats if isinstance(v, float) and getattr(block.p, n, None) == v]
        out.append(same[0] if len(same) == 1 and same[0] not in out else f"P{i}")
    return out


def plan(scenario: Any, path: str, check: Any) -> Plan:
    """The composite of subsystem ``path`` (``.``: the whole scenario); ``check(block, path)``
    returns an inner block's kernel or raises (``exportable``)."""
    built = scenario.built
    if path == WHOLE:
        members = list(built.blocks)
        ext_in: dict[str, str] = {}  # inner input "blk.port" -> exported input
        in_ports: dict[str, VarPort] = {}
        outputs = {f"{p}.{q.name}": f"{p}.{q.name}" for p, b in members for q in b.outputs}
        out_ports = {f"{p}.{q.name}": _var(q, f"{p}.{q.name}") for p, b in members for q in b.outputs}
        title, kind = scenario.name, "scenario"
    else:
        sub = find_diagram(scenario.diagram, path)
        assert sub is not None
        prefix = path + "."
        members = [(p, b) for p, b in built.blocks if p.startswith(prefix)]
        ext_in, in_ports = {}, {}
        for name, targets in sub.exported_inputs.items():
            for ref, _ in sub._resolve_in_all(targets, "", prefix):
                ext_in[ref] = name
            in_ports[name] = _var(sub._input_port(name), name)
        outputs, out_ports = {}, {}
        for name, ref in sub.exported_outputs.items():
            sig, port = sub._resolve_out(ref, "", prefix)
            outputs[name], out_ports[name] = sig, _var(port, name)
        title, kind = path, "subsystem"
    inside = {p for p, _ in members}
    kernels = [check(b, p) for p, b in members]
    rel = (lambda p: p) if path == WHOLE else (lambda p: p[len(path) + 1:])

    # the scratch signal buffer W: every inner output
    offs: dict[str, tuple[int, int]] = {}
    n = 0
    for p, b in members:
        for q in b.outputs:
            offs[f"{p}.{q.name}"] = (n, n + q.size)
            n += q.size
    # the composite's inputs: their drivers outside (one per exported input)
    drivers_out: dict[str, str] = {}
    for p, b in members:
        for q in b.inputs:
            ref, src = f"{p}.{q.name}", built.drivers[f"{p}.{q.name}"]
            if src.rsplit(".", 1)[0] in inside:
                continue
            if ref not in ext_in:
                from . import ExportError

                raise ExportError(f"cannot export {kind} {path!r}: input {ref} is driven by {src} from outside, "
                                  f"not through an input of the {kind}")
            drivers_out.setdefault(ext_in[ref], src)
    in_names = list(in_ports)
    taken: set[str] = set()
    idents = {nm: _ident(nm, taken) for nm in [*in_names, *out_ports]}

    # feedthrough: the exported inputs each inner signal depends on directly
    sig_deps: dict[str, set[str]] = {}
    for p, b in members:
        for q in b.outputs:
            d: set[str] = set()
            for i in b.depends_on(q.name):
                ref = f"{p}.{i}"
                src = built.drivers[ref]
                d |= {ext_in[ref]} if ref in ext_in else sig_deps.get(src, set())
            sig_deps[f"{p}.{q.name}"] = d
    deps = {o: tuple(i for i in in_names if i in sig_deps[outputs[o]]) for o in out_ports}

    # parameters: every inner kernel's params, flattened; the scratch buffer last
    fields, values, names, pmap = [], [], {}, []
    states: list[str] = []
    xs = []
    nx = 0
    for (p, b), k in zip(members, kernels):
        own = list(getattr(k.params, "_fields", ())) or _tuple_names(b, k.params)
        first = len(values)
        for f, v in zip(own, k.params):
            fid = _ident(f"{p}__{f}", taken)
            fields.append(fid)
            values.append(v)
            spec = _spec(b, f, v)
            doc = "" if spec is None else spec.doc + ("" if getattr(k.params, "_fields", None) else " (matched by value)")
            names[fid] = (f"{rel(p)}.{f}", spec.unit if spec else "", doc)
        pmap.append((first, len(own), type(k.params) if getattr(k.params, "_fields", None) else None))
        xs.append((nx, nx + b.n_states))
        nx += b.n_states
        states += [f"{rel(p)}.{s}" for s in b.state_names]
    scratch = max([b.n_states for (_, b) in members] + [q.size for _, b in members for q in b.outputs] + [1])
    iw = len(values)
    fields.append(_ident("W", taken))
    values.append(np.zeros(n + sum(q.size for _, b in members for q in b.outputs) + scratch))
    ptype = namedtuple("CompositeParams", fields)  # noqa: PYI024
    params = ptype(*values)

    source, ns = _source(built.drivers, members, kernels, offs, xs, ext_in, pmap, iw, n, scratch, [idents[i] for i in in_names],
                         [(idents[o], offs[outputs[o]]) for o in out_ports], in_ports, in_names)
    fn = ns["qf_composite_output"]
    fn.__quadform_source__ = source  # type: ignore[attr-defined]
    k = Kernel(params=params, output=fn, fused=True)
    block = Composite(title, f"{kind} of {len(members)} blocks", [in_ports[i] for i in in_names], list(out_ports.values()),
                      states, deps, sum(b.n_indicators for _, b in members))
    return Plan(block, block.with_port_names(idents), k, names, members, drivers_out, outputs)


#: an inner block's nonzero status s is returned as (index + 1) * STRIDE + s (``failure_messages``)
STRIDE = 1000


def _fail(j: int) -> list[str]:
    return ["    if st != 0:", f"        return {(j + 1) * STRIDE} + (st if 0 < st < {STRIDE} else {STRIDE - 1})"]


def failure_messages(source: str, members: list[tuple[str, Any]], what: str) -> str:
    """``model.c`` (``cmodel.model_c``) with its kernel-status message naming the inner block that failed."""
    names = ", ".join('"' + f"block '{p}' ({getattr(b, 'type_name', '') or type(b).__name__})" + '"' for p, b in members)
    pat = re.compile(r'        snprintf\(failure, sizeof failure, "[^\n]*the kernel returned status %d[^\n]*\(int\)status\);')
    line = ("        { static const char *INNER[] = {" + names + "}; int j = (int)status / " + str(STRIDE) + " - 1;\n"
            f"          snprintf(failure, sizeof failure, \"{what}: %s: its kernel returned status %d (no value here, e.g. "
            f"outside the block's domain)\", j >= 0 && j < {len(members)} ? INNER[j] : \"an inner block\", "
            f"(int)status % {STRIDE}); }}")
    out, n = pat.subn(lambda m: line, source)
    assert n == 1, "model.c: the kernel-status message was not found"
    return out


def _source(drivers, members, kernels, offs, xs, ext_in, pmap, iw, n, scratch, in_args, outs, in_ports, in_names):
    """Python source of the composite ``output(t, x, <inputs>, P, <outputs>, dx)`` and its namespace."""
    from numba import njit

    ns: dict[str, Any] = {}
    order = {p: i for i, (p, _) in enumerate(members)}
    arg_of = dict(zip(in_names, in_args))
    L = [f"def qf_composite_output(t, x, {''.join(a + ', ' for a in in_args)}P, {''.join(a + ', ' for a, _ in outs)}dx):",
         f"    W = P[{iw}]"]
    extra = n  # second copies of outputs (a fused kernel called again), then scratch dx
    tail = n + sum(b - a for a, b in offs.values())
    calls_again = []
    for j, ((p, b), k) in enumerate(zip(members, kernels)):
        first, count, typ = pmap[j]
        items = ", ".join(f"P[{first + i}]" for i in range(count))
        if typ is not None:
            ns[f"_T{j}"] = typ
            L.append(f"    P{j} = _T{j}({items})")
        else:
            L.append(f"    P{j} = ({items}{',' if count == 1 else ''})")
        ins, fused_ok = [], True
        for q in b.inputs:
            ref = f"{p}.{q.name}"
            if ref in ext_in:
                ins.append(arg_of[ext_in[ref]])
                continue
            src = drivers[ref]
            a, e = offs[src]
            ins.append(f"W[{a}]" if q.shape == () else f"W[{a}:{e}]")
            if order[src.rsplit(".", 1)[0]] >= j:
                fused_ok = False
        fo = k.output
        ns[f"K{j}o"] = fo if getattr(fo, "__quadform_jitable__", False) else njit(fo)
        outv = [f"W[{offs[f'{p}.{q.name}'][0]}:{offs[f'{p}.{q.name}'][1]}]" for q in b.outputs]
        xa, xb = xs[j]
        if k.fused:
            outv.append(f"dx[{xa}:{xb}]" if fused_ok else f"W[{tail}:{tail + b.n_states}]")
        L += [f"    st = K{j}o(t, x[{xa}:{xb}], {''.join(a + ', ' for a in ins)}P{j}{''.join(', ' + o for o in outv)})",
              *_fail(j)]
        if k.fused and not fused_ok and b.n_states:
            again = []
            for q in b.outputs:
                again.append(f"W[{extra}:{extra + q.size}]")
                extra += q.size
            calls_again.append((j, f"    st = K{j}o(t, x[{xa}:{xb}], {''.join(a + ', ' for a in ins)}P{j}, "
                                   f"{''.join(o + ', ' for o in again)}dx[{xa}:{xb}])"))
        elif not k.fused and b.n_states:
            fd = k.derivatives
            ns[f"K{j}d"] = fd if getattr(fd, "__quadform_jitable__", False) else njit(fd)
            calls_again.append((j, f"    st = K{j}d(t, x[{xa}:{xb}], {''.join(a + ', ' for a in ins)}P{j}, dx[{xa}:{xb}])"))
    for j, c in calls_again:
        L += [c, *_fail(j)]
    for a, (s, e) in outs:
        L += [f"    for i in range({e - s}):  # a loop: a slice assignment would check shapes (a Python error path)",
              f"        {a}[i] = W[{s} + i]"]
    L.append("    return 0")
    source = "\n".join(L) + "\n"
    ns["__name__"] = "quadform_composite"
    exec(compile(source, "<quadform composite kernel>", "exec"), ns)
    return source, ns


def initialized(scenario: Any) -> tuple[Any, np.ndarray]:
    """The scenario's simulator and its state after the initialisation at t0 (every block started
    for it, and stopped after; the signal buffer ``sim.S`` keeps the values of that evaluation)."""
    sim = scenario.simulator()
    started = []
    try:
        for _, b in scenario.built.blocks:
            b.start(scenario.options.t_start)
            started.append(b)
        X = sim.X0.copy()
        sim.initialize(X)
        return sim, X
    finally:
        for b in reversed(started):
            b.stop()


def initial_point(scenario: Any, pl: Plan) -> tuple[np.ndarray, list[np.ndarray]]:
    """The inner states (concatenated) and the composite's inputs after the scenario's initialisation at t0."""
    sim, X = initialized(scenario)
    slots = {s.path: s for s in sim.slots}
    x0 = np.concatenate([np.array(X[slots[p].xs], dtype=float) for p, _ in pl.members] + [np.zeros(0)])
    sig = {s.path: s.slice for s in sim.signals}
    return x0, [np.array(sim.S[sig[pl.inputs[q.name]]], dtype=float) for q in pl.block.inputs]
