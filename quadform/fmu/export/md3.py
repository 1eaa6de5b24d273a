"""FMI 3 ``modelDescription.xml`` of an exported block, with its vector ports and array parameters as
FMI 3 arrays (``<Dimension>``): one value reference per variable (``Table.groups``; the C side maps
it to its table entries through ``ModelInfo.fmi3_first`` / ``fmi3_count``)."""
from __future__ import annotations

from xml.sax.saxutils import quoteattr

from .. import build as fb
from .cmodel import Table


def _num(x: float) -> str:
    return "INF" if x == float("inf") else "-INF" if x == float("-inf") else "NaN" if x != x else repr(float(x))


def description3(mt: fb.ModelTable, t: Table) -> str:
    """The FMI 3 description: the header of ``quadform.fmu.build.model_description`` (units,
    interfaces, default experiment), the variables grouped as ``t.groups``."""
    head = fb.model_description(mt, 3, [])
    head = head[:head.index("  <ModelVariables>")]
    group_of: dict[int, int] = {}
    for g, (_, first, shape) in enumerate(t.groups):
        n = 1
        for d in shape:
            n *= d
        for i in range(first, first + n):
            group_of[i] = g
    by_name = {v.name: v.vr for v in mt.variables}
    lines = [head.rstrip("\n"), "  <ModelVariables>"]
    outputs, derivs, initial = [], [], []
    for g, (name, first, shape) in enumerate(t.groups):
        v = mt.variables[first]
        n = 1
        for d in shape:
            n *= d
        elements = mt.variables[first:first + n]
        start = " ".join(_num(e.start) for e in elements) if v.causality in ("parameter", "input") else None
        attrs = fb._attrs(name=name, valueReference=g, description=v.description, causality=v.causality,
                          variability=v.variability, initial=v.initial, start=start, unit=v.unit,
                          derivative=group_of[v.derivative_of] if v.derivative_of >= 0 else None)
        if shape:
            dims = "".join(f'<Dimension start="{d}"/>' for d in shape)
            lines.append(f"    <Float64{attrs}>{dims}</Float64>")
        else:
            lines.append(f"    <Float64{attrs}/>")
        if v.causality == "output":
            deps = None if v.depends is None else sorted({group_of[by_name[d]] for d in v.depends})
            outputs.append((g, deps))
        if v.vr in mt.derivatives:
            derivs.append(g)
        if v.initial == "calculated" and (v.causality == "output" or v.vr in mt.states or v.vr in mt.derivatives):
            initial.append(g)
    lines.append("  </ModelVariables>")
    lines.append("  <ModelStructure>")
    for g, deps in outputs:
        d = "" if deps is None else f" dependencies={quoteattr(' '.join(map(str, deps)))}"
        lines.append(f'    <Output valueReference="{g}"{d}/>')
    lines += [f'    <ContinuousStateDerivative valueReference="{g}"/>' for g in derivs]
    lines += [f'    <InitialUnknown valueReference="{g}"/>' for g in initial]
    lines += ["  </ModelStructure>", "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"
