"""The scenario file format, defined once.

The loader (``quadform.scenario``) checks every document against these definitions (unknown
keys, required keys, numbers, enums — each error located at file:line), and
``scenario_schema()`` generates the JSON Schema from the same definitions (``quadform schema``;
it is never written by hand). Sections that a domain package registers (``quadform.sections``)
contribute their own ``schema`` fragment.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from .errors import show
from .integrators import ENGINES, IVP_METHODS, KERNEL_LINKS, METHODS, SolverOptions, whole_multiple
from .yamlio import eval_number

__all__ = ["METHODS", "IVP_METHODS", "ENGINES", "whole_multiple", "MAX_STEPS", "TIME", "SOLVER", "LOG", "scenario_schema"]

#: the most steps one run may take
MAX_STEPS = 50_000_000


@dataclass(frozen=True)
class Key:
    """One key of a fixed-key section: ``kind`` is number | bool | enum | patterns."""

    name: str
    kind: str
    doc: str
    required: bool = False
    default: Any = None
    choices: tuple[str, ...] = ()
    positive: bool = False

    def schema(self) -> dict:
        if self.kind == "number":
            out: dict = {"$ref": "#/$defs/number"}
        elif self.kind == "bool":
            out = {"type": "boolean"}
        elif self.kind == "enum":
            out = {"enum": list(self.choices)}
        elif self.kind == "patterns":
            out = {"anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}]}
        else:
            raise ValueError(self.kind)
        out["description"] = self.doc
        if self.default is not None and math.isfinite(self.default if isinstance(self.default, float) else 0.0):
            out["default"] = self.default
        return out


@dataclass(frozen=True)
class Table:
    """A top-level section that is a mapping with fixed keys (``time``, ``solver``, ``log``)."""

    name: str
    doc: str
    keys: tuple[Key, ...]
    example: str

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)

    def names(self) -> tuple[str, ...]:
        return tuple(k.name for k in self.keys)

    def schema(self) -> dict:
        out: dict = {"type": "object", "additionalProperties": False, "description": self.doc,
                     "properties": {k.name: k.schema() for k in self.keys}}
        req = [k.name for k in self.keys if k.required]
        if req:
            out["required"] = req
        return out

    def read(self, node: Any, err: Callable[..., Exception], required: bool = False) -> dict[str, Any]:
        """The section's values (defaults filled in), checked; ``err(msg, node, key)`` locates."""
        from .yamlio import LDict

        if node is None:
            if required:
                raise err(f"missing '{self.name}': expected {self.name}: {self.example}", None)
            node = LDict()
        if not isinstance(node, dict):
            raise err(f"'{self.name}' must be a mapping, e.g. {self.name}: {self.example}", node)
        for k in node:
            if k not in self.names():
                raise err(f"{self.name}: unknown key {k!r}; expected one of: {', '.join(self.names())}", node, k)
        out: dict[str, Any] = {}
        for k in self.keys:
            if k.name not in node:
                if k.required:
                    unit = " (seconds)" if k.kind == "number" else ""
                    raise err(f"{self.name}: missing '{k.name}'{unit}", node)
                out[k.name] = k.default
                continue
            out[k.name] = read_value(k, node[k.name], f"{self.name}.{k.name}", lambda m: err(m, node, k.name))
        return out


def read_value(k: Key, value: Any, what: str, fail: Callable[[str], Exception]) -> Any:
    """One checked value of key ``k`` (numbers may be arithmetic such as ``pi/3``)."""
    if k.kind == "number":
        return number(value, what, fail, positive=k.positive)
    if k.kind == "bool":
        if not isinstance(value, bool):
            raise fail(f"{what}: expected true or false, got {show(value)}")
        return value
    if k.kind == "enum":
        if value not in k.choices:
            want = " or ".join(repr(c) for c in k.choices) if len(k.choices) <= 3 else "one of " + ", ".join(k.choices) + ";"
            raise fail(f"{what}: expected {want} got {show(value)}" if want.endswith(";") else f"{what}: expected {want}, got {show(value)}")
        return value
    if k.kind == "patterns":
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not all(isinstance(p, str) for p in items):
            raise fail(f"{what}: expected a list of port patterns such as 'f1.plant.*'")
        return list(items)
    raise ValueError(k.kind)


def number(value: Any, what: str, fail: Callable[[str], Exception], positive: bool = False) -> float:
    """A finite float from a number or an arithmetic string; ``fail(message)`` otherwise."""
    if isinstance(value, str):
        try:
            value = eval_number(value)
        except ValueError as e:
            raise fail(f"{what}: expected a number, got {show(value)} ({e})") from None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise fail(f"{what}: expected a number, got {show(value)}")
    if positive and not value > 0:
        raise fail(f"{what}: expected a number > 0, got {show(value)}")
    return float(value)


TIME = Table("time", "simulated time span and the fixed step", (
    Key("stop", "number", "stop time in s", required=True, positive=True),
    Key("step", "number", "fixed step (RK4) / grid of held blocks and logging, in s", required=True, positive=True),
    Key("start", "number", "start time in s", default=0.0),
), "{stop: <s>, step: <s>}")

SOLVER = Table("solver", "how the diagram is integrated", (
    Key("method", "enum", "rk4 (fixed step) or solve_ivp (scipy, adaptive)", default=SolverOptions.method, choices=METHODS),
    Key("ivp_method", "enum", "the solve_ivp method", default=SolverOptions.ivp_method, choices=IVP_METHODS),
    Key("rtol", "number", "solve_ivp relative tolerance", default=SolverOptions.rtol, positive=True),
    Key("atol", "number", "solve_ivp absolute tolerance", default=SolverOptions.atol, positive=True),
    Key("max_step", "number", "solve_ivp largest step in s", default=SolverOptions.max_step, positive=True),
    Key("check_finite", "bool", "stop with an error naming the first non-finite state", default=SolverOptions.check_finite),
    Key("event_tol", "number", "width in s of the bracket a zero crossing is located to (quadform.events)",
        default=SolverOptions.event_tol, positive=True),
    Key("engine", "enum", "auto: the compiled fast path (numba) when every block has a kernel and the method "
        "is rk4, else Python; compiled: require it; python: the interpreted engine", default=SolverOptions.engine, choices=ENGINES),
    Key("kernels", "enum", "compiled path: by_address (each kernel compiled once per argument types and cached "
        "apart from any diagram: a new diagram compiles only its loop) or inline (the kernels compiled into each "
        "diagram's loop; same results)", default=SolverOptions.kernels, choices=KERNEL_LINKS),
), "{method: rk4}")

LOG = Table("log", "what is logged and how often", (
    Key("every", "number", "log interval in s (a multiple of the step)", positive=True),
    Key("rate", "number", "log rate in Hz", positive=True),
    Key("ports", "patterns", "glob patterns of block.port to log (default all)", default=["*"]),
), "{every: 0.01, ports: ['*']}")

TABLES = (TIME, SOLVER, LOG)
#: keys of a block entry; an instance of a subsystem may also patch its blocks/connections
BLOCK_KEYS = ("type", "params", "sample_time", "description")
INSTANCE_KEYS = ("blocks", "connections")
SUBSYSTEM_KEYS = ("inputs", "outputs", "params", "blocks", "connections", "description")
#: the engine's own top-level keys, in the order the docs list them
ENGINE_KEYS = ("name", "description", "extends", "use", "time", "solver", "blocks", "connections", "subsystems", "log")

IDENTIFIER = r"^[A-Za-z_][A-Za-z0-9_]*$"
PORTREF = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+$"

_DEFS: dict[str, Any] = {
    "identifier": {"type": "string", "pattern": IDENTIFIER},
    "number": {"anyOf": [{"type": "number"}, {"type": "string", "description": "arithmetic such as pi/3"}]},
    "portref": {"type": "string", "pattern": PORTREF},
    "block": {
        "type": "object", "additionalProperties": False, "required": ["type"],
        "properties": {
            "type": {"type": "string", "description": "registered type, subsystem name, or package.module:Class"},
            "params": {"type": "object"},
            "sample_time": {"$ref": "#/$defs/number", "description": "run this block sampled at this period (s)"},
            "description": {"type": "string"},
            "blocks": {"type": "object", "description": "an instance's own changes to its subsystem's blocks"},
            "connections": {"description": "an instance's own changes to its subsystem's connections"},
        },
    },
    "blocks": {"type": "object", "minProperties": 1, "propertyNames": {"$ref": "#/$defs/identifier"},
               "additionalProperties": {"$ref": "#/$defs/block"}},
    "connections": {"type": "array", "items": {"anyOf": [
        {"type": "string", "pattern": "->"},
        {"type": "array", "items": {"$ref": "#/$defs/portref"}, "minItems": 2, "maxItems": 2},
        {"type": "object", "additionalProperties": False, "required": ["from", "to"],
         "properties": {"from": {"$ref": "#/$defs/portref"},
                        "to": {"anyOf": [{"$ref": "#/$defs/portref"}, {"type": "array", "items": {"$ref": "#/$defs/portref"}}]}}},
    ]}},
    "subsystem": {
        "type": "object", "additionalProperties": False, "required": ["blocks"],
        "properties": {
            "description": {"type": "string"},
            "params": {"type": "object", "description": "instance parameters of the subsystem, each bound to inner 'block.param' paths",
                       "additionalProperties": {"anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}]}},
            "inputs": {"type": "object", "additionalProperties": {"anyOf": [{"$ref": "#/$defs/portref"}, {"type": "array", "items": {"$ref": "#/$defs/portref"}}]}},
            "outputs": {"type": "object", "additionalProperties": {"$ref": "#/$defs/portref"}},
            "blocks": {"$ref": "#/$defs/blocks"},
            "connections": {"$ref": "#/$defs/connections"},
        },
    },
    "files": {"anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}]},
}


def scenario_schema(sections: dict[str, Any] | None = None) -> dict:
    """The JSON Schema (draft 2020-12) of a *resolved* scenario (all layers merged), generated
    from this module's definitions plus each registered section's ``schema`` fragment."""
    if sections is None:
        from . import plugins

        sections = plugins.load_all(plugins.SECTIONS)
    props: dict[str, Any] = {
        "name": {"type": "string", "minLength": 1, "description": "scenario name (defaults to the file name)"},
        "description": {"type": "string"},
        "extends": {"$ref": "#/$defs/files", "description": "base scenario file(s), relative to this file"},
        "use": {"$ref": "#/$defs/files", "description": "library file(s) whose subsystems this scenario uses"},
        **{t.name: t.schema() for t in TABLES},
        "subsystems": {"type": "object", "description": "reusable diagrams, usable as block types",
                       "propertyNames": {"$ref": "#/$defs/identifier"}, "additionalProperties": {"$ref": "#/$defs/subsystem"}},
        "blocks": {"$ref": "#/$defs/blocks"},
        "connections": {"$ref": "#/$defs/connections"},
    }
    for key, section in sorted(sections.items()):
        props[key] = dict(getattr(section, "schema", None) or {"description": f"section {key!r} (no schema given)"})
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "https://quadform.invalid/scenario.schema.json",
        "title": "quadform scenario",
        "description": "One run of a quadform block diagram: blocks, wiring, time, solver, logging "
                       "(generated by quadform.formats; it describes a resolved scenario: all layers merged).",
        "type": "object",
        "additionalProperties": False,
        "required": ["time", "blocks"],
        "properties": props,
        "$defs": _DEFS,
    }
