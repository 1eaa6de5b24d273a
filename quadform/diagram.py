"""Diagrams: blocks wired port to port; a diagram is itself usable as a block (subsystem).

``Diagram.build()`` flattens nested diagrams into leaf blocks with dotted paths
(``vehicle1.plant``), checks every connection (shape, unit and value kind), reports unconnected inputs
and unknown ports by name, orders evaluation by direct feedthrough and reports algebraic loops
with their cycle. Every wiring error surfaces here, before anything runs (as in Drake).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Union

from .block import Block
from .errors import BuildError, PortError
from .ports import Port, check_compatible

Element = Union[Block, "Diagram"]


@dataclass
class _Conn:
    src: str
    dst: str
    where: str = ""  # e.g. "scenario.yaml:12" to prefix errors


class Diagram:
    """A set of named blocks/sub-diagrams and the connections between their ports.

    ``expose_input(name, targets)`` makes ``name`` an input of the diagram that feeds the
    listed inner inputs; ``expose_output(name, source)`` makes an inner output visible outside.
    """

    def __init__(self, name: str) -> None:
        self.name = name
        self.elements: dict[str, Element] = {}
        self.connections: list[_Conn] = []
        self.exported_inputs: dict[str, list[str]] = {}
        self.exported_outputs: dict[str, str] = {}
        self.where: dict[str, str] = {}  # element/export name -> location, for messages

    # -- construction -------------------------------------------------------------------
    def add(self, element: Element, where: str = "") -> Element:
        if "." in element.name or not element.name:
            raise BuildError(_at(where, f"block name {element.name!r} must be non-empty and contain no '.'"))
        if element.name in self.elements:
            raise BuildError(_at(where, f"duplicate block name {element.name!r} in diagram {self.name!r}"))
        self.elements[element.name] = element
        self.where[element.name] = where
        return element

    def connect(self, src: str, dst: str, where: str = "") -> None:
        """Wire output ``src`` ("block.port") to input ``dst``."""
        self.connections.append(_Conn(src, dst, where))

    def expose_input(self, name: str, targets: list[str], where: str = "") -> None:
        if name in self.exported_inputs:
            raise BuildError(_at(where, f"diagram {self.name!r}: duplicate input {name!r}"))
        self.exported_inputs[name] = list(targets)
        self.where["in:" + name] = where

    def expose_output(self, name: str, source: str, where: str = "") -> None:
        if name in self.exported_outputs:
            raise BuildError(_at(where, f"diagram {self.name!r}: duplicate output {name!r}"))
        self.exported_outputs[name] = source
        self.where["out:" + name] = where

    # -- block-like view ----------------------------------------------------------------
    @property
    def inputs(self) -> list[Port]:
        return [self._input_port(n) for n in self.exported_inputs]

    @property
    def outputs(self) -> list[Port]:
        return [self._output_port(n) for n in self.exported_outputs]

    def _output_port(self, name: str) -> Port:
        path, port = self._resolve_out(self.exported_outputs[name], self.where.get("out:" + name, ""))
        return replace(port, name=name)

    def _input_port(self, name: str) -> Port:
        ends = self._resolve_in_all(self.exported_inputs[name], self.where.get("in:" + name, ""))
        if not ends:
            raise BuildError(f"diagram {self.name!r}: input {name!r} feeds nothing")
        first_path, first = ends[0]
        for path, port in ends[1:]:
            try:
                check_compatible(first, first_path, port, path)
            except PortError as e:
                raise BuildError(f"diagram {self.name!r}: input {name!r} fans out to ports that disagree: {e}") from None
        return replace(first, name=name)

    # -- resolution of endpoints to leaf ports -------------------------------------------
    def _split(self, ref: str, where: str) -> tuple[Element, str, str]:
        if not isinstance(ref, str) or "." not in ref:
            raise BuildError(_at(where, f"port reference {ref!r} must be 'block.port'"))
        elem_name, port = ref.rsplit(".", 1)
        if "." in elem_name:  # reach into a sub-diagram: "vehicle1.plant.p"
            head, rest = elem_name.split(".", 1)
            sub = self.elements.get(head)
            if not isinstance(sub, Diagram):
                raise BuildError(_at(where, f"{ref!r}: {head!r} is not a sub-diagram of {self.name!r}"))
            return sub, rest + "." + port, head
        if elem_name not in self.elements:
            known = ", ".join(self.elements) or "(none)"
            raise BuildError(_at(where, f"{ref!r}: no block named {elem_name!r} in {self.name!r}; blocks are: {known}"))
        return self.elements[elem_name], port, elem_name

    def _resolve_out(self, ref: str, where: str, prefix: str = "") -> tuple[str, Port]:
        elem, port, head = self._split(ref, where)
        if isinstance(elem, Diagram):
            if "." in port:
                return elem._resolve_out(port, where, prefix + head + ".")
            if port not in elem.exported_outputs:
                raise BuildError(_at(where, f"sub-diagram {prefix + head!r} has no output {port!r}; outputs: {', '.join(elem.exported_outputs) or '(none)'}"))
            return elem._resolve_out(elem.exported_outputs[port], elem.where.get("out:" + port, where), prefix + head + ".")
        try:
            return f"{prefix}{head}.{port}", elem.output_port(port)
        except PortError as e:
            raise BuildError(_at(where, f"{ref!r}: {e}")) from None

    def _resolve_in_all(self, refs: list[str], where: str, prefix: str = "") -> list[tuple[str, Port]]:
        out: list[tuple[str, Port]] = []
        for ref in refs:
            out.extend(self._resolve_in(ref, where, prefix))
        return out

    def _resolve_in(self, ref: str, where: str, prefix: str = "") -> list[tuple[str, Port]]:
        elem, port, head = self._split(ref, where)
        if isinstance(elem, Diagram):
            if "." in port:
                return elem._resolve_in(port, where, prefix + head + ".")
            if port not in elem.exported_inputs:
                raise BuildError(_at(where, f"sub-diagram {prefix + head!r} has no input {port!r}; inputs: {', '.join(elem.exported_inputs) or '(none)'}"))
            return elem._resolve_in_all(elem.exported_inputs[port], elem.where.get("in:" + port, where), prefix + head + ".")
        try:
            return [(f"{prefix}{head}.{port}", elem.input(port))]
        except PortError as e:
            raise BuildError(_at(where, f"{ref!r}: {e}")) from None

    # -- flattening ---------------------------------------------------------------------
    def _flatten(self, prefix: str, leaves: dict[str, Block], drivers: dict[str, tuple[str, str]],
                 wheres: dict[str, str]) -> None:
        for name, elem in self.elements.items():
            if isinstance(elem, Diagram):
                elem._flatten(prefix + name + ".", leaves, drivers, wheres)
            else:
                leaves[prefix + name] = elem
                wheres[prefix + name] = self.where.get(name, "")
        for c in self.connections:
            src_path, src_port = self._resolve_out(c.src, c.where, prefix)
            for dst_path, dst_port in self._resolve_in(c.dst, c.where, prefix):
                try:
                    check_compatible(src_port, src_path, dst_port, dst_path)
                except PortError as e:
                    raise BuildError(_at(c.where, str(e))) from None
                if dst_path in drivers:
                    first, first_where = drivers[dst_path]
                    also = f" (first at {_short_where(first_where, c.where)})" if first_where and first_where != c.where else ""
                    if first == src_path:
                        raise BuildError(_at(c.where, f"input {dst_path} is connected to {src_path} twice{also}"))
                    raise BuildError(_at(c.where, f"input {dst_path} is driven twice: by {first}{also} and by {src_path}"))
                drivers[dst_path] = (src_path, c.where)

    def build(self) -> "BuiltDiagram":
        """Flatten, check and order the diagram. Raises BuildError naming what is wrong."""
        leaves: dict[str, Block] = {}
        drivers: dict[str, tuple[str, str]] = {}
        wheres: dict[str, str] = {}  # leaf path -> where it was declared
        self._flatten("", leaves, drivers, wheres)
        missing = [(path, q.name) for path, b in leaves.items() for q in b.inputs if f"{path}.{q.name}" not in drivers]
        if self.exported_inputs:
            raise BuildError(f"diagram {self.name!r} has open inputs {', '.join(self.exported_inputs)}; connect them before running")
        if missing:  # located at the (first) block that has one
            names = ", ".join(f"{path}.{port}" for path, port in missing)
            raise BuildError(_at(wheres.get(missing[0][0], ""), "unconnected input" + ("s" if len(missing) > 1 else "") + ": " + names))
        order = _order(leaves, drivers)
        aliases: dict[str, str] = {}
        self._collect_aliases("", aliases)
        return BuiltDiagram(self.name, [(p, leaves[p]) for p in order], {k: v[0] for k, v in drivers.items()}, aliases)

    def _collect_aliases(self, prefix: str, aliases: dict[str, str]) -> None:
        """Exported outputs of sub-diagrams: "vehicle1.p" -> "vehicle1.plant.p"."""
        for name, elem in self.elements.items():
            if isinstance(elem, Diagram):
                for out in elem.exported_outputs:
                    aliases[f"{prefix}{name}.{out}"] = self._resolve_out(f"{name}.{out}", "", prefix)[0]
                elem._collect_aliases(prefix + name + ".", aliases)


def _at(where: str, msg: str) -> str:
    return f"{where}: {msg}" if where else msg


def _short_where(where: str, relative_to: str) -> str:
    """``line 9`` for ``f.yaml:9`` seen from ``f.yaml:10``; the whole location from another file."""
    file, _, line = where.rpartition(":")
    return f"line {line}" if file and relative_to.rpartition(":")[0] == file else where


def _order(leaves: dict[str, Block], drivers: dict[str, tuple[str, str]]) -> list[str]:
    """Topological order of leaf blocks by direct feedthrough; BuildError with the cycle, located
    at the connection that closes it (``drivers``: input path -> (output path, where))."""
    deps: dict[str, set[str]] = {p: set() for p in leaves}
    why: dict[tuple[str, str], str] = {}  # (before, after) -> "a.y -> b.u"
    where: dict[tuple[str, str], str] = {}
    for path, b in leaves.items():
        direct = {name for q in b.outputs for name in b.depends_on(q.name)}
        for name in sorted(direct):
            src, at = drivers[f"{path}.{name}"]
            src_block = src.rsplit(".", 1)[0]
            deps[path].add(src_block)
            why.setdefault((src_block, path), f"{src} -> {path}.{name}")
            where.setdefault((src_block, path), at)
    order: list[str] = []
    state: dict[str, int] = {}  # 1 = on stack, 2 = done

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for d in sorted(deps[node]):
            if state.get(d) == 1:
                flow = (stack[stack.index(d):] + [d])[::-1]  # each feeds the next
                pairs = [(flow[i], flow[i + 1]) for i in range(len(flow) - 1)]
                at = next((where[pr] for pr in pairs if where.get(pr)), "")
                raise BuildError(_at(at, "algebraic loop: " + ", ".join(why[pr] for pr in pairs)))
            if d not in state:
                visit(d, stack)
        stack.pop()
        state[node] = 2
        order.append(node)

    for p in leaves:
        if p not in state:
            visit(p, [])
    return order


@dataclass
class BuiltDiagram:
    """A flat, checked, ordered diagram: what the simulator runs."""

    name: str
    blocks: list[tuple[str, Block]]  # in evaluation order
    drivers: dict[str, str]  # "path.input" -> "path.output"
    aliases: dict[str, str] = field(default_factory=dict)

    def block(self, path: str) -> Block:
        for p, b in self.blocks:
            if p == path:
                return b
        raise KeyError(path)
