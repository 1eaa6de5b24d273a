"""SSP import: an archive's SystemStructure.ssd (+ .ssv, .ssm, FMUs) as a scenario document.

Components become ``fmu`` blocks whose port map comes from their connectors (one scalar port
per connector, or quadform's own port map where an export wrote it in an annotation); nested
systems become subsystems; connections with a ``LinearTransformation`` or a unit conversion get
a ``ssp_linear`` block (``quadform.ssp.blocks``); parameter sets and mappings bound to a
component or a system become the FMU blocks' ``parameters``; ``DefaultExperiment`` the ``time``.
Whatever SSP element this does not carry over is refused at its file and line (``unsupported``).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import QuadformError, ScenarioError
from ..fmu.loader import open_fmu, port_name, port_unit, variable_unit
from .archive import ANNOTATION, NS, QF_NS, SSD, Archive, qname
from .blocks import TYPE as LINEAR
from .parameters import Parameters, _bool, _f

FMU_TYPE = "application/x-fmu-sharedlibrary"
SSV_TYPE = "application/x-ssp-parameter-set"
SSM_TYPE = "application/x-ssp-parameter-mapping"
DEFAULT_STOP = 1.0  # s, when the DefaultExperiment gives no stopTime (as fmpy's simulate_ssp)
DEFAULT_STEP = 1e-3  # s, when no quadform annotation gives one (SSP 1.0 has no step)


def _annotation(el: Any) -> dict:
    """quadform's annotation of ``el`` (JSON in ``<qf:data>``), or {}."""
    for a in el.findall("ssd:Annotations/ssc:Annotation", NS) + el.findall("ssc:Annotations/ssc:Annotation", NS):
        if a.get("type") == ANNOTATION:
            d = a.find(f"{{{QF_NS}}}data")
            if d is not None and d.text:
                return json.loads(d.text)
    return {}


@dataclass
class _Comp:
    """A component as a block: its FMU, its connectors -> (port, index), its parameters."""

    name: str  # the block name (an identifier)
    el: Any
    fmu: Any  # quadform.fmu.loader.FmuFile
    path: str  # the FMU path as the scenario gives it
    conn: dict[str, tuple[str, int | None]] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)  # connector -> its SSP unit
    port_units: dict[str, str] = field(default_factory=dict)  # port -> quadform unit
    port_sizes: dict[str, int] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    block: dict = field(default_factory=dict)


@dataclass
class _Link:
    """One SSP connection into entry ``didx`` of the port ``dst`` of a system (its key in the groups)."""

    didx: int | None
    src: str  # "block.port", or "<in>name" (the system's own input)
    sidx: int | None
    factor: float
    offset: float
    changed: bool  # a transformation or unit conversion: an ssp_linear block between
    el: Any
    block: str | None  # the ssp_linear block's name an export wrote
    sunit: str
    dunit: str
    dsize: int  # 0 for a scalar port


@dataclass
class _Sys:
    name: str
    el: Any
    template: str = ""
    conns: dict[str, tuple[str, str]] = field(default_factory=dict)  # connector -> (kind, unit)
    in_units: dict[str, str] = field(default_factory=dict)  # input connector -> unit of the inner port it drives
    out_units: dict[str, str] = field(default_factory=dict)  # output connector -> unit of the inner port behind it
    children: dict[str, Any] = field(default_factory=dict)  # SSP element name -> _Comp | _Sys


class Importer(Parameters):
    """Reads an archive into a scenario document (``doc``); the FMUs go to ``fmu_dir``."""

    def __init__(self, ssp: str | Path, fmu_dir: Path, rel_to: Path) -> None:
        self.a = Archive(ssp)
        self.fmu_dir, self.rel_to = fmu_dir, rel_to
        self.root = self.a.xml(SSD, "ssd")
        self.units = self._units(self.root)
        self.templates: dict[str, dict] = {}

    # -- helpers -----------------------------------------------------------------------------
    def err(self, el: Any, msg: str, name: str = SSD) -> ScenarioError:
        return self.a.error(name, el, msg)

    def unsupported(self, el: Any, what: str, name: str = SSD) -> ScenarioError:
        return self.err(el, f"unsupported SSP element {qname(el)}{f' ({what})' if what else ''}: quadform imports "
                            "components (FMUs), nested systems, connections with linear transformations and unit "
                            "conversions, parameter sets (.ssv) and mappings (.ssm)", name)

    def _units(self, root: Any, tag: str = "ssd:Units") -> dict[str, tuple[tuple[int, ...], float, float]]:
        out = {}
        for u in root.findall(f"{tag}/ssc:Unit", NS):
            b = u.find("ssc:BaseUnit", NS)
            dims = tuple(int(b.get(k, 0)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"))
            out[u.get("name")] = (dims, _f(b, "factor", 1.0), _f(b, "offset", 0.0))
        return out

    def convert(self, el: Any, src: str, dst: str, name: str = SSD) -> tuple[float, float]:
        """(factor, offset) taking a value in unit ``src`` to unit ``dst`` (SSP Units)."""
        if src == dst or not src or not dst:
            return 1.0, 0.0
        a, b = self.units.get(src), self.units.get(dst)
        if a is None or b is None:
            missing = src if a is None else dst
            raise self.err(el, f"{qname(el)}: cannot convert unit {src!r} to {dst!r}: {missing!r} is not defined in the "
                               "SSD's <ssd:Units> (define it, or set suppressUnitConversion=\"true\")", name)
        if a[0] != b[0]:
            raise self.err(el, f"{qname(el)}: cannot convert unit {src!r} to {dst!r}: they measure different "
                               "quantities (base units differ); set suppressUnitConversion=\"true\" to pass the value as is", name)
        return a[1] / b[1], (a[2] - b[2]) / b[1]

    def check_unsupported(self) -> None:
        for el in self.root.iter():
            if not isinstance(el.tag, str):
                continue
            q = qname(el)
            if q in ("ssd:SignalDictionaries", "ssd:SignalDictionaryReference"):
                raise self.unsupported(el, "signal dictionaries")
            if q.endswith("MappingTransformation") and qname(el.getparent()) == "ssd:Connection":
                raise self.unsupported(el, "a mapping transformation on a connection")
            if q == "ssd:Component" and (el.get("type") or FMU_TYPE) != FMU_TYPE:
                raise self.unsupported(el, f"a component of type {el.get('type')!r}; only FMUs ({FMU_TYPE})")
            if q == "ssd:Connector" and el.get("kind") == "inout":
                raise self.unsupported(el, f"connector {el.get('name')!r} of kind 'inout'")
            if q == "ssd:ParameterBinding":
                if (el.get("type") or SSV_TYPE) != SSV_TYPE:
                    raise self.unsupported(el, f"a parameter binding of type {el.get('type')!r}")
                if el.get("sourceBase") == "component":
                    raise self.unsupported(el, "a parameter binding with sourceBase='component'")
            if q == "ssd:ParameterMapping" and (el.get("type") or SSM_TYPE) != SSM_TYPE:
                raise self.unsupported(el, f"a parameter mapping of type {el.get('type')!r}")

    # -- the document ------------------------------------------------------------------------
    def doc(self) -> dict:
        self.check_unsupported()
        sys_el = self.root.find("ssd:System", NS)
        top = _Sys(sys_el.get("name"), sys_el)
        spec = self.system(top, root=True)
        self.bind_parameters(sys_el, top, [])
        self.finish_blocks(top)
        doc: dict[str, Any] = {"name": port_name(self.root.get("name") or "ssp", set()),
                               "description": f"imported from {self.a.path.name} (SSP {self.root.get('version')})"}
        doc["time"] = self.time()
        ann = _annotation(self.root)
        for key in ("solver", "log"):
            if key in ann:
                doc[key] = ann[key]
        if self.templates:
            doc["subsystems"] = self.templates
        doc["blocks"], doc["connections"] = spec["blocks"], spec["connections"]
        if not doc["connections"]:
            del doc["connections"]
        return doc

    def time(self) -> dict:
        de = self.root.find("ssd:DefaultExperiment", NS)
        start = _f(de, "startTime", 0.0) if de is not None else 0.0
        stop = _f(de, "stopTime", start + DEFAULT_STOP) if de is not None else start + DEFAULT_STOP
        if not stop > start:
            raise self.err(de, f"ssd:DefaultExperiment: stopTime ({stop}) must be after startTime ({start})")
        step = _annotation(self.root).get("time", {}).get("step")
        if step is None:  # 1 ms, or the nearest shorter step that divides the experiment
            from math import ceil

            from ..formats import whole_multiple

            step = DEFAULT_STEP if whole_multiple(stop - start, DEFAULT_STEP) else (stop - start) / ceil((stop - start) / DEFAULT_STEP)
        out = {"start": start, "stop": stop, "step": step} if start else {"stop": stop, "step": step}
        return out

    def system(self, s: _Sys, root: bool = False) -> dict:
        """The blocks and connections of system ``s`` (and, nested, its inputs/outputs)."""
        el = s.el
        for c in el.findall("ssd:Connectors/ssd:Connector", NS):
            t = c.find("ssc:Real", NS)
            s.conns[c.get("name")] = (c.get("kind"), t.get("unit", "") if t is not None else "")
        blocks: dict[str, Any] = {}
        taken: set[str] = set()
        for child in el.findall("ssd:Elements/*", NS):
            name = port_name(child.get("name"), taken)
            taken.add(name)
            if qname(child) == "ssd:Component":
                comp = self.component(child, name)
                s.children[child.get("name")] = comp
                blocks[name] = comp.block
            else:  # a nested system
                sub = _Sys(name, child)
                from ..blocktypes import known

                # a subsystem's name must not hide a block type (a system called 'fmu')
                sub.template = port_name(f"{s.template + '_' if s.template else ''}{name}", set(self.templates) | set(known()))
                self.templates[sub.template] = {}  # reserve the name (nested systems below add theirs)
                self.templates[sub.template] = self.system(sub)
                s.children[child.get("name")] = sub
                blocks[name] = {"type": sub.template}
        spec: dict[str, Any] = {"blocks": blocks, "connections": []}
        self.connections(s, spec, taken, root)
        return spec

    def component(self, el: Any, name: str) -> _Comp:
        src = el.get("source")
        if Path(src).is_absolute() or ".." in Path(src).parts:
            raise self.err(el, f"component {el.get('name')!r}: source {src!r} must be a path inside the archive")
        if src not in self.a.names:
            raise self.err(el, f"component {el.get('name')!r}: source {src!r} is not in the archive")
        dest = self.a.extract(src, self.fmu_dir / src)
        try:
            fmu = open_fmu(dest)
        except QuadformError as e:
            raise self.err(el, f"component {el.get('name')!r} ({src}): {e}") from None
        path = str(Path(dest).resolve().relative_to(self.rel_to.resolve())) if _inside(dest, self.rel_to) else str(dest.resolve())
        comp = _Comp(name, el, fmu, path)
        ann = _annotation(el)
        variables = {v.name: v for v in fmu.md.modelVariables}
        port_map: dict[str, dict] = {"inputs": {}, "outputs": {}}
        taken: set[str] = set()
        for c in el.findall("ssd:Connectors/ssd:Connector", NS):
            cname, kind = c.get("name"), c.get("kind")
            if cname not in variables:
                raise self.err(c, f"component {el.get('name')!r}: connector {cname!r} is not a variable of {Path(src).name}")
            v = variables[cname]
            fits = {"input": ("input",) + (("parameter",) if v.variability == "tunable" else ()), "output": ("output", "local")}
            if kind in fits and v.causality not in fits[kind]:
                raise self.err(c, f"component {el.get('name')!r}: connector {cname!r} is an {kind}, but {Path(src).name} "
                                  f"declares {cname!r} with causality {v.causality!r}")
            t = c.find("ssc:Real", NS)
            comp.units[cname] = (t.get("unit") if t is not None else None) or variable_unit(v)
            if kind in ("input", "output") and "port_map" not in ann:
                port = port_name(cname, taken)
                taken.add(port)
                port_map["inputs" if kind == "input" else "outputs"][port] = cname
                comp.conn[cname] = (port, None)
        if "port_map" in ann:
            port_map = ann["port_map"]
            for section in ("inputs", "outputs"):
                for port, names in (port_map.get(section) or {}).items():
                    for i, n in enumerate(names if isinstance(names, list) else [names]):
                        comp.conn[n] = (port, i if isinstance(names, list) else None)
        for section in ("inputs", "outputs"):
            for port, names in (port_map.get(section) or {}).items():
                first = names[0] if isinstance(names, list) else names
                if first in variables:
                    comp.port_units[port] = port_unit(variable_unit(variables[first]))
                comp.port_sizes[port] = len(names) if isinstance(names, list) else 0
        params: dict[str, Any] = {"path": comp.path}
        impl = el.get("implementation") or "any"
        if impl != "any":
            params["kind"] = "me" if impl == "ModelExchange" else "cs"
        params["port_map"] = port_map
        if "step" in ann:
            params["step"] = ann["step"]
        comp.block = {"type": "fmu", "params": params}
        return comp

    def finish_blocks(self, s: _Sys) -> None:
        for child in s.children.values():
            if isinstance(child, _Comp):
                if child.params:
                    child.block["params"]["parameters"] = child.params
            else:
                self.finish_blocks(child)

    # -- connections ---------------------------------------------------------------------------
    def endpoint(self, s: _Sys, c: Any, which: str) -> tuple[Any, str, str]:
        """(element or None for the system itself, connector, unit) of a connection's end."""
        elem, conn = c.get(f"{which}Element"), c.get(f"{which}Connector")
        if elem is None:
            if conn not in s.conns:
                raise self.err(c, f"connection: system {s.el.get('name')!r} has no connector {conn!r}")
            self._direction(c, which, f"system {s.el.get('name')!r}", conn, s.conns[conn][0], inner=True)
            return None, conn, s.conns[conn][1]
        child = s.children.get(elem)
        if child is None:
            raise self.err(c, f"connection: system {s.el.get('name')!r} has no element {elem!r}")
        if isinstance(child, _Comp):
            kinds = {x.get("name"): x.get("kind") for x in child.el.findall("ssd:Connectors/ssd:Connector", NS)}
            if kinds.get(conn) in ("parameter", "calculatedParameter"):
                raise self.unsupported(c, f"a connection of the {kinds[conn]} connector {elem}.{conn}; "
                                          "set parameters with a parameter set (.ssv)")
            if conn not in child.conn:
                raise self.err(c, f"connection: component {elem!r} has no input/output connector {conn!r}")
            self._direction(c, which, f"component {elem!r}", conn, kinds.get(conn), inner=False)
            return child, conn, child.units.get(conn, "")
        if conn not in child.conns:
            raise self.err(c, f"connection: system {elem!r} has no connector {conn!r}")
        self._direction(c, which, f"system {elem!r}", conn, child.conns[conn][0], inner=False)
        return child, conn, child.conns[conn][1]

    def _direction(self, c: Any, which: str, owner: str, conn: str, kind: str | None, inner: bool) -> None:
        """A connection starts at an output (inside a system: at its input) and ends at an input."""
        want = ("input" if inner else "output") if which == "start" else ("output" if inner else "input")
        if kind is not None and kind != want:
            raise self.err(c, f"connection: it {which}s at {owner}'s {kind} connector {conn!r}; a connection "
                              f"{which}s at an {want} here")

    def connections(self, s: _Sys, spec: dict, taken: set[str], root: bool) -> None:
        # destination port -> the connections into its entries
        groups: dict[str, list[_Link]] = {}
        inputs: dict[str, list[str]] = {}
        outputs: dict[str, str] = {}
        for c in s.el.findall("ssd:Connections/ssd:Connection", NS):
            (se, sc, su), (de, dc, du) = self.endpoint(s, c, "start"), self.endpoint(s, c, "end")
            f, o = 1.0, 0.0
            suppress = _bool(c.get("suppressUnitConversion"))
            if not suppress:
                f, o = self.convert(c, su, du)
            lt = c.find("ssc:LinearTransformation", NS)
            if lt is not None:
                F, O = _f(lt, "factor", 1.0), _f(lt, "offset", 0.0)
                f, o = F * f, F * o + O
            if se is None:  # from the system's own input connector
                if root:
                    raise self.err(c, f"connection from the top system's connector {sc!r}: quadform runs closed systems "
                                      "(no external inputs); drive it from a component")
                src, sidx, sunit = f"<in>{sc}", None, port_unit(su)
            elif isinstance(se, _Comp):
                port, sidx = se.conn[sc]
                src, sunit = f"{se.name}.{port}", se.port_units.get(port, port_unit(su))
            else:
                src, sidx, sunit = f"{se.name}.{sc}", None, se.out_units.get(sc, port_unit(su))
            if de is None:
                if root:
                    continue  # the top system's outputs: every port is logged anyway
                dst, didx, dunit, dsize = f"<out>{dc}", None, port_unit(du), 0
            elif isinstance(de, _Comp):
                port, didx = de.conn[dc]
                dst, dunit, dsize = f"{de.name}.{port}", de.port_units.get(port, port_unit(du)), de.port_sizes.get(port, 0)
            else:
                dst, didx, dunit, dsize = f"{de.name}.{dc}", None, de.in_units.get(dc, port_unit(du)), 0
            if src.startswith("<in>"):
                sunit = dunit  # the system's input takes the unit of what it drives (converted outside)
            if dst.startswith("<out>"):
                dunit = sunit
            changed = (f, o) != (1.0, 0.0) or (suppress and sunit != dunit)
            groups.setdefault(dst, []).append(_Link(didx, src, sidx, f, o, changed, c, _annotation(c).get("block"),
                                                    sunit, dunit, dsize))
        for dst, links in groups.items():
            if dst.startswith("<out>"):
                s.out_units[dst[5:]] = links[0].sunit
            for k in links:
                if k.src.startswith("<in>"):
                    s.in_units.setdefault(k.src[4:], k.dunit)
        for child in s.children.values():  # an input connector that nothing drives keeps its start value
            if isinstance(child, _Comp):
                ins = child.block["params"]["port_map"].get("inputs") or {}
                for port in [p for p in ins if f"{child.name}.{p}" not in groups]:
                    del ins[port]
        made: dict[str, tuple] = {}  # linear blocks by name -> (source, params): one block may feed several ports
        for dst, links in groups.items():
            size = links[0].dsize
            if len({k.src for k in links}) > 1 or any(k.didx != k.sidx for k in links) or (size and len(links) != size):
                raise self.err(links[0].el, f"connections into {dst.replace('<out>', '')}: a vector port must be driven "
                                            "entry by entry from one source port, in order")
            src = links[0].src
            if any(k.changed for k in links):
                links.sort(key=lambda k: k.didx or 0)
                params: dict[str, Any] = {"factor": links[0].factor if not size else [k.factor for k in links],
                                          "offset": links[0].offset if not size else [k.offset for k in links],
                                          "unit_in": links[0].sunit, "unit_out": links[0].dunit}
                if size:
                    params["size"] = size
                lname = links[0].block
                reuse = lname is not None and (made.get(lname) == (src, params) if lname in made else lname not in spec["blocks"])
                if not reuse:
                    lname = port_name(f"{dst.replace('<out>', '').replace('.', '_')}_lt", taken)
                taken.add(lname)
                if lname not in made:
                    made[lname] = (src, params)
                    spec["blocks"][lname] = {"type": LINEAR, "params": params}
                    self._wire(spec, src, f"{lname}.u", inputs, outputs)
                src = f"{lname}.y"
            self._wire(spec, src, dst, inputs, outputs)
        if not root:
            spec["inputs"] = inputs
            spec["outputs"] = outputs

    @staticmethod
    def _wire(spec: dict, src: str, dst: str, inputs: dict, outputs: dict) -> None:
        if src.startswith("<in>"):
            inputs.setdefault(src[4:], []).append(dst)
        elif dst.startswith("<out>"):
            outputs[dst[5:]] = src
        else:
            spec["connections"].append(f"{src} -> {dst}")


def _inside(p: Path, folder: Path) -> bool:
    try:
        Path(p).resolve().relative_to(folder.resolve())
        return True
    except ValueError:
        return False
