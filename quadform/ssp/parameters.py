"""SSP parameters: the parameter bindings of components and systems (``.ssv`` files or inline
sets, with a ``prefix``, through ``.ssm`` mappings with linear or mapping transformations) as the
FMU blocks' ``parameters``; a Real value's unit converted to the variable's (SSP ``<Units>``)."""
from __future__ import annotations

from typing import Any

from ..fmu.loader import variable_unit
from .archive import NS, SSD, qname, schema


def _f(el: Any, key: str, default: float) -> float:
    v = el.get(key)
    return default if v is None else float(v)


def _bool(v: str | None) -> bool:
    return (v or "false").strip() in ("true", "1")


class Parameters:
    """The parameter side of ``quadform.ssp.reader.Importer`` (which gives ``a``, ``err``,
    ``unsupported``, ``convert``, ``units`` and ``_units``)."""

    a: Any  # quadform.ssp.archive.Archive
    units: dict[str, tuple[tuple[int, ...], float, float]]
    err: Any
    unsupported: Any
    convert: Any
    _units: Any

    def bind_parameters(self, el: Any, s: Any, prefix: list[str]) -> None:
        """Apply the parameter bindings of ``el`` (and of its children) to the components."""
        for b in el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            values = self.parameter_values(b)
            mapping = self.parameter_mapping(b)
            for name, (value, vtype, unit, at) in values.items():
                full = (b.get("prefix") or "") + name
                targets = mapping.get(full, [(full, None)])
                for target, transform in targets:
                    v = transform(value) if transform else value
                    self.assign(s, target, v, vtype, unit, at)
        if hasattr(s, "children"):  # a system
            for child in s.children.values():
                self.bind_parameters(child.el, child, prefix + [s.name])

    def parameter_values(self, b: Any) -> dict[str, tuple[Any, str, str, tuple[str, Any]]]:
        src = b.get("source")
        if src is not None:
            name, pset = src, self.a.xml(src, "ssv", at=(SSD, b))
            self.units.update({k: v for k, v in self._units(pset, "ssv:Units").items() if k not in self.units})
        else:
            name = SSD
            pv = b.find("ssd:ParameterValues", NS)
            pset = pv.find("ssv:ParameterSet", NS) if pv is not None else None
            if pset is None:
                return {}
            sch = schema("ssv")
            if not sch.validate(pset):
                e = sch.error_log.last_error
                raise self.err(pset, f"inline parameter set does not conform to the SSP 1.0 schema: {e.message}")
        out = {}
        for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
            t = p[0]
            kind = qname(t).split(":")[1]
            raw = t.get("value")
            if kind == "Binary":
                raise self.unsupported(t, f"a Binary parameter value ({p.get('name')!r})", name)
            value: Any = {"Real": float, "Integer": int, "Boolean": _bool, "String": str, "Enumeration": str}[kind](raw)
            out[p.get("name")] = (value, kind, t.get("unit") or "", (name, t))
        return out

    def parameter_mapping(self, b: Any) -> dict[str, list[tuple[str, Any]]]:
        m = b.find("ssd:ParameterMapping", NS)
        if m is None:
            return {}
        src = m.get("source")
        if src is not None:
            root, name = self.a.xml(src, "ssm", at=(SSD, m)), src
        else:
            root, name = m.find("ssm:ParameterMapping", NS), SSD
            if root is None:
                return {}
        out: dict[str, list[tuple[str, Any]]] = {}
        for e in root.findall("ssm:MappingEntry", NS):
            out.setdefault(e.get("source"), []).append((e.get("target"), self._transform(e, name)))
        return out

    def _transform(self, e: Any, name: str) -> Any:
        lt = e.find("ssc:LinearTransformation", NS)
        if lt is not None:
            F, O = _f(lt, "factor", 1.0), _f(lt, "offset", 0.0)
            return lambda v: F * v + O
        for kind in ("Boolean", "Integer", "Enumeration"):
            mt = e.find(f"ssc:{kind}MappingTransformation", NS)
            if mt is not None:
                conv = {"Boolean": _bool, "Integer": int, "Enumeration": str}[kind]
                table = {conv(me.get("source")): conv(me.get("target")) for me in mt.findall("ssc:MapEntry", NS)}
                return lambda v: table.get(v, v)
        return None

    def assign(self, s: Any, target: str, value: Any, vtype: str, unit: str, at: tuple[str, Any]) -> None:
        """Set parameter ``target`` (a variable of a component, or ``element.rest`` in a system)."""
        if hasattr(s, "children"):  # a system: 'element.rest'
            head, _, rest = target.partition(".")
            child = s.children.get(head)
            if child is None or not rest:
                names = ", ".join(s.children)
                raise self.err(at[1], f"parameter {target!r}: system {s.el.get('name')!r} has no element {head!r} "
                                      f"(expected 'element.parameter'; elements: {names})", at[0])
            return self.assign(child, rest, value, vtype, unit, at)
        v = next((x for x in s.fmu.md.modelVariables if x.name == target), None)
        if v is None:
            raise self.err(at[1], f"parameter {target!r}: component {s.el.get('name')!r} ({s.fmu.path.name}) has no such variable", at[0])
        if vtype == "Real" and unit and unit != variable_unit(v):
            f, o = self.convert(at[1], unit, variable_unit(v), at[0])
            value = f * value + o if (f, o) != (1.0, 0.0) else value
        s.params[target] = value
