"""The generated ``model.c`` of an exported block: its variable table and the calls into its kernel.

The table follows ``fmus/common/model_api.h`` (one Float64 per scalar, value reference = index):
time; the kernel's float parameters (fixed); the initial states ``x0.<state>``; the
Co-Simulation step ``cs_step``; the inputs (vector ports as ``u[0]``, ``u[1]``, ...; FMI 3 groups them into arrays, ``md3.py``); the
outputs; the states and their derivatives (locals). ``model_derivatives`` calls the kernel's
``output`` (which also writes dx when the kernel is fused) and ``derivatives``, writing the
outputs into the table, so that every refresh of ``instance.c`` computes the outputs too and
``model_outputs`` has nothing left to do.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..build import base_units
from .native import Layout


@dataclass
class Var:
    name: str
    causality: str
    variability: str
    unit: str
    start: float
    description: str
    derivative_of: int = -1
    depends: str | None = None  # outputs: the inputs and states they depend on (space-separated)


@dataclass
class Table:
    """The variable table, with the value references the generated calls need."""

    vars: list[Var] = field(default_factory=lambda: [Var("time", "independent", "continuous", "s", 0.0, "simulation time")])
    ps: int = 0  # first vr of the float scalar parameters (contiguous, in params order)
    arrays: dict[int, int] = field(default_factory=dict)  # params index -> first vr (exposed arrays)
    x0: int = 0
    cs_step: int = 0
    inputs: list[int] = field(default_factory=list)
    outputs: list[int] = field(default_factory=list)
    states: list[int] = field(default_factory=list)
    derivatives: list[int] = field(default_factory=list)
    #: FMI 3 variables: (name, first table index, shape); vector ports and array parameters are arrays
    groups: list[tuple[str, int, tuple[int, ...]]] = field(default_factory=lambda: [("time", 0, ())])

    def add(self, v: Var, group: tuple[str, tuple[int, ...]] | None = None) -> int:
        """Append ``v``; it starts a new FMI 3 variable unless ``group`` continues the last one."""
        self.vars.append(v)
        i = len(self.vars) - 1
        if group is None:
            self.groups.append((v.name, i, ()))
        elif group[1] == () or not self.groups or self.groups[-1][0] != group[0]:
            self.groups.append((group[0], i, group[1]))
        return i


def fmi_unit(unit: str | None) -> str:
    """``unit`` if it can be written as SI base units in <UnitDefinitions>, else "" (no unit)."""
    if not unit or unit == "mixed":
        return ""
    try:
        base_units(unit)
    except Exception:
        return ""
    return unit


def _element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    if shape == ():
        return [name]
    return [f"{name}[{','.join(map(str, ix))}]" for ix in np.ndindex(*shape)]


def build_table(block: Any, layout: Layout, x0: np.ndarray, u0: list[np.ndarray], cs_step: float) -> Table:
    """The variable table of ``block`` with the kernel parameters of ``layout``, initial state ``x0``
    and input start values ``u0`` (the scenario's values at t0)."""
    specs = {p.name: p for p in type(block).params}
    t = Table()

    def param_doc(name: str, value: Any) -> tuple[str, str]:
        spec = specs.get(name)
        if spec is not None and spec.kind in ("float", "vector", "matrix") and np.array_equal(np.asarray(getattr(block.p, name, np.nan), dtype=float), np.asarray(value, dtype=float)):
            return fmi_unit(spec.unit), spec.doc
        return "", "kernel constant (derived from the block's parameters at export)"

    t.ps = len(t.vars)
    for _, name, value in layout.scalars:
        unit, doc = param_doc(name, value)
        t.add(Var(name, "parameter", "fixed", unit, value, doc))
    for i, name, value in layout.arrays:
        spec = specs.get(name)
        if spec is None:
            continue  # derived arrays and scratch space: compiled in, copied per call
        unit, doc = param_doc(name, value)
        t.arrays[i] = len(t.vars)
        for el, v in zip(_element_names(name, value.shape), value.ravel()):
            t.add(Var(el, "parameter", "fixed", unit, float(v), doc), (name, value.shape))
    names = list(block.state_names) if block.n_states else []
    port_names = {q.name for q in [*block.inputs, *block.outputs]} | {v.name for v in t.vars}
    state_names = [n if n not in port_names else f"state.{n}" for n in names]
    t.x0 = len(t.vars)
    for n, v in zip(state_names, x0):
        t.add(Var(f"x0.{n}", "parameter", "fixed", "", float(v), f"initial value of the state {n} (the scenario's, at t0)"))
    t.cs_step = t.add(Var("cs_step", "parameter", "fixed", "s", cs_step,
                          "Co-Simulation: largest internal RK4 step (sub-steps cover each communication step)"))
    for q, val in zip(block.inputs, u0):
        t.inputs.append(len(t.vars))
        for el, v in zip(_element_names(q.name, tuple(q.shape)), np.ravel(val)):
            t.add(Var(el, "input", "continuous", fmi_unit(q.unit), float(v), q.description or f"input {q.name}"),
                  (q.name, tuple(q.shape)))
    by_port = {q.name: _element_names(q.name, tuple(q.shape)) for q in block.inputs}
    for q in block.outputs:
        t.outputs.append(len(t.vars))
        deps = " ".join([*(el for d in block.depends_on(q.name) for el in by_port[d]), *state_names])
        for el in _element_names(q.name, tuple(q.shape)):
            t.add(Var(el, "output", "continuous", fmi_unit(q.unit), 0.0, q.description or f"output {q.name}",
                      depends=deps), (q.name, tuple(q.shape)))
    for n in state_names:
        t.states.append(t.add(Var(n, "local", "continuous", "", 0.0, f"continuous state {n}")))
    for n, s in zip(state_names, t.states):
        t.derivatives.append(t.add(Var(f"der({n})", "local", "continuous", "", 0.0, f"time derivative of {n}", s)))
    return t


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ") + '"'


def _c_double(x: float) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(float(x))


def model_c(t: Table, layout: Layout, entries: dict[str, str], fused: bool, model_name: str, token: str,
            description: str, path: str, block: Any) -> str:
    """The source of ``model.c``."""
    nx = len(t.states)
    out = [f"/* model.c of {model_name}: generated by quadform fmu export from block {path}; do not edit. */",
           "#include <math.h>", "#include <stdint.h>", "#include <stdio.h>", "#include <string.h>", "",
           '#include "model_api.h"', "",
           "void qf_rt_clear(void);", "const char *qf_rt_error(void);", ""]
    rows = []
    for v in t.vars:
        depends = "NULL" if v.depends is None else _c_string(v.depends)
        rows.append(f"    {{{_c_string(v.name)}, {_c_string(v.causality)}, {_c_string(v.variability)}, {_c_string(v.unit)}, "
                    f"{_c_double(v.start)}, {v.derivative_of}, {depends}, {_c_string(v.description)}}},")
    out += [f"static const ModelVariable VARS[{len(t.vars)}] = {{", *rows, "};"]
    out.append(f"static const unsigned STATES[{max(nx, 1)}] = {{{', '.join(map(str, t.states)) or '0'}}};")
    out.append(f"static const unsigned DERIVATIVES[{max(nx, 1)}] = {{{', '.join(map(str, t.derivatives)) or '0'}}};")
    first = ", ".join(str(g[1]) for g in t.groups)
    count = ", ".join(str(int(np.prod(g[2])) if g[2] else 1) for g in t.groups)
    out.append(f"static const unsigned FMI3_FIRST[{len(t.groups)}] = {{{first}}};")
    out.append(f"static const unsigned FMI3_COUNT[{len(t.groups)}] = {{{count}}};")
    out.append(f"static const ModelInfo INFO = {{{_c_string(model_name)}, {_c_string(token)}, {_c_string(description)}, "
               f"\"structured\", {len(t.vars)}, {nx}, VARS, STATES, DERIVATIVES, {t.cs_step}, {len(t.groups)}, "
               "FMI3_FIRST, FMI3_COUNT};")
    out += ["", "const ModelInfo *qfModelInfo(void) { return &INFO; }", ""]
    hidden = [(i, name, v) for i, name, v in layout.arrays if i not in t.arrays]
    for i, name, v in hidden:
        vals = ", ".join(_c_double(x) for x in v.ravel())
        out.append(f"/* {name}: compiled in (a derived constant or the kernel's scratch space), copied per call */")
        out.append(f"static const double K{i}[{v.size}] = {{{vals}}};")
    out.append("")
    dp = "double *"
    nin, nout = len(block.inputs), len(block.outputs)
    for what, sym in entries.items():
        n = 1 + nin + 1 + len(layout.arrays) + (nout if what == "output" else 0) + (1 if what == "derivatives" or fused else 0)
        out.append(f"extern int32_t {sym}(double t{''.join(', ' + dp.strip() for _ in range(n))});")
    out += ["", "void model_initialize(double *v) {", "    int i;",
            f"    for (i = 0; i < {nx}; i++) v[{t.states[0] if nx else 0} + i] = v[{t.x0} + i];" if nx else "    (void)i;",
            "}", "",
            "static _Thread_local char failure[400];", "",
            "/* Every evaluation computes the outputs too (written into v): instance.c refreshes the",
            " * derivatives before the outputs, always with the same (t, x). */",
            "const char *model_derivatives(const double *vc, double t, const double *x, double *dx) {",
            "    double *v = (double *)vc; /* the outputs are written here, see above */",
            "    double *xx = (double *)x;", "    int32_t status;"]
    for i, name, v in hidden:
        out.append(f"    double a{i}[{v.size}];")
    for i, name, v in hidden:
        out.append(f"    memcpy(a{i}, K{i}, sizeof a{i});")
    ins = [f"&v[{vr}]" for vr in t.inputs]
    arrays = [f"&v[{t.arrays[i]}]" if i in t.arrays else f"a{i}" for i, _, _ in layout.arrays]
    outs = [f"&v[{vr}]" for vr in t.outputs]
    call_out = ["t", "xx", *ins, f"&v[{t.ps}]", *arrays, *outs, *(["dx"] if fused else [])]
    out += ["    qf_rt_clear();", f"    status = {entries['output']}({', '.join(call_out)});"]
    if "derivatives" in entries:
        call_d = ["t", "xx", *ins, f"&v[{t.ps}]", *arrays, "dx"]
        out.append(f"    if (!status && !qf_rt_error()) status = {entries['derivatives']}({', '.join(call_d)});")
    where = f"block '{path}' ({getattr(block, 'type_name', '') or type(block).__name__})"
    out += ["    if (qf_rt_error()) {",
            f"        snprintf(failure, sizeof failure, \"{where}: the kernel raised: %s\", qf_rt_error());",
            "        return failure;", "    }",
            "    if (status) {",
            f"        snprintf(failure, sizeof failure, \"{where}: the kernel returned status %d (no value here, e.g. "
            "outside the block's domain)\", (int)status);",
            "        return failure;", "    }",
            "    return NULL;", "}", "",
            "void model_outputs(double *v, double t, const double *x, const double *dx) {",
            "    (void)v; (void)t; (void)x; (void)dx; /* written by model_derivatives */", "}", ""]
    return "\n".join(out)


def identifier(stem: str) -> str:
    """A modelIdentifier (a C identifier and file name) from a file stem."""
    s = re.sub(r"\W", "_", stem)
    return s if re.match(r"[A-Za-z_]", s) else f"m_{s}"
