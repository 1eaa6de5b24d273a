"""``quadform fmu inspect``: what an FMU offers, and a block (and its input sources) that paste
into a scenario and run as printed.

The variables table gives each variable's type (with an enumeration's type name), causality,
variability, initial, unit, array dimensions, start and flags: ``state`` / ``der(..)``,
``discrete-input`` and ``tunable`` (Model Exchange sets them in event mode only; such a tunable
parameter can be mapped as an input port), ``no-port`` (String: a parameter or a String output
read into the run's metadata). ``--scenario`` prints a complete scenario: the block, a
``constant`` source at the start value for each input port (the loader rejects unconnected
inputs), ``time:`` from the FMU's default experiment.
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from . import values as V
from .loader import FmuFile, open_fmu, port_name, port_unit, suggest_port_map, variable_unit

_ORDER = {"input": 0, "output": 1, "parameter": 2, "structuralParameter": 2, "calculatedParameter": 3,
          "local": 4, "independent": 5}


def _yaml_name(s: str) -> str:
    """A YAML scalar for a port or variable name (quoted unless it is a plain identifier)."""
    return s if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", s) else json.dumps(s)


def port_map_yaml(pm: dict[str, dict[str, Any]], indent: int = 0, notes: dict[str, str] | None = None) -> str:
    """``pm`` as a YAML ``port_map:`` block; ``notes[port]`` becomes a trailing comment."""
    pad = " " * indent
    lines = [f"{pad}port_map:"]
    for section in ("inputs", "outputs"):
        entries = pm.get(section) or {}
        if not entries:
            lines.append(f"{pad}  {section}: {{}}")
            continue
        lines.append(f"{pad}  {section}:")
        for port, names in entries.items():
            val = "[" + ", ".join(_yaml_name(n) for n in names) + "]" if isinstance(names, list) else _yaml_name(names)
            note = f"  # {notes[port]}" if notes and port in notes else ""
            lines.append(f"{pad}    {_yaml_name(port)}: {val}{note}")
    return "\n".join(lines)


def _table(rows: list[list[str]]) -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]


def _shape(f: FmuFile, v: Any) -> tuple[int, ...]:
    return V.shape_of(v, {}, {w.valueReference: w for w in f.md.modelVariables})


def _flags(f: FmuFile, v: Any, states: set[str], ders: dict[str, str]) -> str:
    out = []
    if v.name in states:
        out.append("state")
    if v.name in ders:
        out.append(f"der({ders[v.name]})")
    if v.causality == "input" and v.variability == "discrete":
        out.append("discrete-input")
    if v.causality == "parameter" and v.variability == "tunable":
        out.append("tunable")
    if V.port_kind(v) is None and v.causality != "independent":
        out.append("no-port")
    return ",".join(out)


def _port_info(f: FmuFile, names: Any) -> tuple[tuple[int, ...], str, str, str, list[Any]]:
    """(shape, kind, enum, unit, variables) of a suggested port."""
    vs = [f.variables[n] for n in (names if isinstance(names, list) else [names])]
    shape = (len(vs),) if isinstance(names, list) else _shape(f, vs[0])
    return shape, V.port_kind(vs[0]) or "real", V.enum_name(vs[0]), port_unit(variable_unit(vs[0])), vs


def _start(v: Any, shape: tuple[int, ...]) -> Any:
    """A variable's start value as a number or nested lists of numbers (0 where none is given)."""
    import numpy as np

    n = V.size(shape)
    words = str(v.start).split() if v.start is not None else []
    if v.type == "Enumeration" and not words:
        items = list(V.enum_items(v).values())
        words = [str(items[0])] if items else []

    def num(w: str) -> Any:
        if w in ("true", "false"):
            return 1 if w == "true" else 0
        x = float(w)
        return int(x) if V.port_kind(v) != "real" else x

    vals = [num(w) for w in words] or [0]
    vals = (vals * n)[:n] if len(vals) < n else vals[:n]
    return vals[0] if shape == () else np.array(vals, dtype=object).reshape(shape).tolist()


def suggestion(path: str | Path, name: str = "fmu", indent: int = 2) -> tuple[list[str], list[str], list[str]]:
    """(block lines, source block lines, connection lines) for the FMU at ``path``: the block as it
    goes under a scenario's ``blocks:`` (indented by ``indent``; ``path`` printed as given), one
    ``constant`` per input port at the start value, and the wires (not indented)."""
    f = open_fmu(path)
    pm = suggest_port_map(f)
    notes: dict[str, str] = {}
    for section in ("inputs", "outputs"):
        for port, names in pm[section].items():
            shape, kind, enum, unit, vs = _port_info(f, names)
            what = "scalar" if shape == () else f"vector[{shape[0]}]" if len(shape) == 1 else f"matrix[{shape[0]}x{shape[1]}]"
            k = "" if kind == "real" else f" {kind}" + (f" {enum}" if enum else "")
            ev = " (discrete input: set in event mode)" if section == "inputs" and any(v.variability == "discrete" for v in vs) else ""
            notes[port] = f"{what}{k} in {unit}{ev}"
    pad = " " * indent
    block = [f"{pad}{name}:", f"{pad}  type: fmu", f"{pad}  params:", f"{pad}    path: {json.dumps(str(path))}",
             f"{pad}    kind: {'me' if 'me' in f.kinds else 'cs'}", port_map_yaml(pm, indent=indent + 4, notes=notes)]
    tunables = [v.name for v in f.md.modelVariables if v.causality == "parameter" and v.variability == "tunable"]
    if tunables:
        block.append(f"{pad}    # tunable parameters, which may be mapped as input ports too: {', '.join(tunables)}")
    sources, wires = [], []
    taken = {name}
    for port, names in pm["inputs"].items():
        shape, kind, enum, unit, vs = _port_info(f, names)
        src = port_name(f"{name}_{port}", taken)
        value = [_start(v, ()) for v in vs] if isinstance(names, list) else _start(vs[0], shape)
        extra = "" if kind == "real" else f", kind: {kind}" + (f", enum: {_yaml_name(enum)}" if enum else "")
        sources.append(f"{src}: {{type: constant, params: {{value: {json.dumps(value)}, unit: {json.dumps(unit)}{extra}}}}}")
        wires.append(f"- {src}.y -> {name}.{port}")
    return block, sources, wires


def scenario_yaml(path: str | Path, name: str = "fmu") -> str:
    """A complete scenario that runs the FMU at ``path`` with its inputs at their start values."""
    f = open_fmu(path)
    de = f.md.defaultExperiment
    stop = float(de.stopTime) if de is not None and de.stopTime is not None else 1.0
    step = float(de.stepSize) if de is not None and de.stepSize is not None else 1e-3
    block, sources, wires = suggestion(path, name)
    lines = [f"# generated by quadform fmu inspect --scenario {f.path.name}", f"name: {_yaml_name(f.md.modelName)}",
             f"time: {{stop: {stop!r}, step: {step!r}}}", "blocks:", *block, *("  " + x for x in sources)]
    if wires:
        lines += ["connections:", *("  " + x for x in wires)]
    return "\n".join(lines) + "\n"


def inspect_text(path: str | Path) -> str:
    """A description of the FMU at ``path``: FMI version, kinds, variables and a block to paste."""
    f: FmuFile = open_fmu(path)
    md = f.md
    kinds = ", ".join({"me": "Model Exchange", "cs": "Co-Simulation"}[k] for k in f.kinds)
    ident = {k: f.interface(k).modelIdentifier for k in f.kinds}
    states = {d.variable.derivative.name for d in md.derivatives if d.variable.derivative is not None}
    ders = {d.variable.name: d.variable.derivative.name for d in md.derivatives if d.variable.derivative is not None}
    lines = [
        f"{f.path.name}: {md.modelName}" + (f" -- {md.description}" if md.description else ""),
        f"  FMI {md.fmiVersion}; {kinds}; model identifier {', '.join(sorted(set(ident.values())))}",
        f"  generated by {md.generationTool or '(unknown)'}; naming convention {md.variableNamingConvention}",
        f"  continuous states: {len(md.derivatives)}; event indicators: {md.numberOfEventIndicators or 0}",
        f"  binaries: {', '.join(f.binaries) or '(none)'} (this platform: {f.platform_dir()})",
    ]
    if md.defaultExperiment is not None:
        de = md.defaultExperiment
        lines.append(f"  default experiment: start {de.startTime}, stop {de.stopTime}, step {de.stepSize}")
    lines.append("")
    lines.append("variables:")
    rows = [["name", "causality", "variability", "initial", "type", "unit", "dims", "start", "flags", "description"]]
    for v in sorted(md.modelVariables, key=lambda v: (_ORDER.get(v.causality, 9), v.valueReference)):
        typ = v.type + (f" {V.enum_name(v)}" if V.enum_name(v) else "")
        try:
            dims = "x".join(str(n) for n in _shape(f, v)) or "-"
        except (ValueError, TypeError):
            dims = "?"
        rows.append([v.name, v.causality or "", v.variability or "", v.initial or "", typ, variable_unit(v) or "-", dims,
                     "" if v.start is None else str(v.start), _flags(f, v, states, ders), v.description or ""])
    lines += _table(rows)
    lines.append("")
    block, sources, wires = suggestion(path)
    lines.append("suggested block (paste under a scenario's blocks:; comments: each port's shape, kind and unit):")
    lines += block
    if sources:
        lines.append("")
        lines.append("sources for its inputs at their start values (`quadform fmu inspect --scenario` prints a "
                     "complete scenario):")
        lines += ["  blocks:", *("    " + x for x in sources), "  connections:", *("    " + x for x in wires)]
    return "\n".join(lines) + "\n"
