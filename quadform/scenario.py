"""Scenario files: one YAML document describes a run (blocks, wiring, time, solver, logging).

Format (defined in ``quadform.formats``; ``quadform schema`` prints its JSON Schema)::

    name: paper_iv_a
    time: {stop: 20, step: 0.001}
    solver: {method: rk4}                 # or solve_ivp with rtol/atol/ivp_method/max_step;
                                          # engine: auto (default) | compiled | python
    subsystems:                           # reusable diagrams, used as block types below
      vehicle:
        inputs:  {p_leader: [ctrl.p_leader, sensor.p_leader]}
        outputs: {p: plant.p}
        blocks:  {plant: {type: quadrotor}, ...}
        connections: ["ctrl.F -> sat.F", ...]
    blocks:
      leader: {type: leader_iv_a}
      f1: {type: vehicle, params: {plant.p0: [15, 5, 0], ctrl.alpha_d: pi/3}}
    connections: ["leader.p -> f1.p_leader"]
    log: {every: 0.01, ports: ["*"]}

Further top-level keys are the sections that domain packages register (``quadform.sections``,
see ``quadform.plugins.Section``); their loaded values are in ``Scenario.sections``.

Every error names the file, the line where it is known, the block/port/parameter at fault
and what was expected.
"""
from __future__ import annotations

import fnmatch
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Collection, Iterable, NamedTuple, Sequence

import numpy as np
import yaml

from . import blocktypes, formats, sections
from .block import Block
from .diagram import BuiltDiagram, Diagram
from .errors import BuildError, ParamError, PortError, QuadformError, ScenarioError, show
from .formats import whole_multiple
from .layering import copy_doc, format_resolved, load_layers_cached, merge, override_layer, prune_wires, replace_block_layer, resolve_doc
from .params import Param
from .result import Result
from .simulator import Simulator, Sink, SolverOptions
from .yamlio import LDict, LList, eval_number, load_yaml, origin, parse_value

TOP_KEYS = tuple(k for k in formats.ENGINE_KEYS if k not in ("extends", "use"))
BLOCK_KEYS, INSTANCE_KEYS, SUBSYSTEM_KEYS = formats.BLOCK_KEYS, formats.INSTANCE_KEYS, formats.SUBSYSTEM_KEYS
_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass
class Scenario:
    """A loaded, checked scenario: the diagram plus how to run and log it."""

    name: str
    file: str
    text: str
    doc: dict
    diagram: Diagram
    built: BuiltDiagram
    options: SolverOptions
    log_ports: list[str]
    sections: dict[str, Any] = field(default_factory=dict)  # each registered section's loaded value, by key
    meta: dict = field(default_factory=dict)
    #: how the loader built the leaf blocks (a sweep's case rebuilds some with other values: ``sweep.patch``)
    build: "BuildRecord | None" = None

    def simulator(self, sinks: Sequence[Sink] = ()) -> Simulator:
        sim = Simulator(self.built, self.options, sinks)
        _check_memory(sim, self.options, self.file)
        return sim


class Recipe(NamedTuple):
    """How the loader built one leaf block: ``cls(name, **kwargs)``, wrapped by ``sampled`` when
    ``sample_time`` is given, labelled ``type_label``."""

    cls: type
    kwargs: dict
    sample_time: float | None
    type_label: str


@dataclass
class BuildRecord:
    """The loader's context (file, base folder: what sections load with) and each leaf block's Recipe."""

    ctx: Any
    recipes: dict[str, Recipe]


def _check_memory(sim: Simulator, opt: SolverOptions, file: str) -> None:
    """Refuse a run whose in-memory record (every output, every logged step, as float64, held
    once as rows and once as the result's array) would not fit in the memory available."""
    rows = int(round((opt.t_stop - opt.t_start) / opt.dt)) // max(int(opt.log_every), 1) + 1
    need = 2 * 8 * rows * (sim.S.size + 1)
    avail = _available_memory()
    if avail is not None and need > 0.8 * avail:
        raise ScenarioError(f"the run would record {need / 2**30:.1f} GiB in memory ({sim.S.size:,} output values x "
                            f"{rows:,} logged steps) and {avail / 2**30:.1f} GiB are available: log less often "
                            "(log: {every: ...}), run for less time, or use fewer blocks", file)


def _available_memory() -> int | None:
    """MemAvailable of /proc/meminfo in bytes (None where there is no such file)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


# ----------------------------------------------------------------------------------------
# loading
# ----------------------------------------------------------------------------------------
def load_scenario(source: str | Path | dict, overrides: Iterable[str] | dict = (), *, base_dir: str | Path | None = None) -> Scenario:
    """Load a scenario from a file path, a shipped scenario's name, YAML text (containing a
    newline) or a dict, with all its layers (``extends:``, ``use:``; see ``quadform.layering``).

    ``overrides`` are ``"path=value"`` strings as given to ``--set`` (or a dict path -> value):
    each is one more layer on top. An SSP archive (``SYSTEM.ssp``) is imported first
    (``quadform.ssp.load``) and then loaded the same way.
    """
    from .shipped import find_scenario
    from .ssp import is_ssp

    if is_ssp(source):
        from .ssp import load as load_ssp

        return load_ssp(source, overrides)  # type: ignore[arg-type]
    if isinstance(source, dict):
        file = "<dict>"
        top = load_yaml(yaml.safe_dump(_plain(source), sort_keys=False), file)  # located like a file
        base = Path(base_dir) if base_dir else Path.cwd()
        doc = resolve_doc(_top_mapping(top, file), base, find_scenario, file)
        text = _log_text(doc)
    elif isinstance(source, str) and "\n" in source:
        file = "<text>"
        base = Path(base_dir) if base_dir else Path.cwd()
        doc = resolve_doc(_top_mapping(load_yaml(source, file), file), base, find_scenario, file)
        text = _log_text(doc)
    else:
        path = Path(source)
        if not path.exists() and find_scenario(str(source)) is not None:
            path = find_scenario(str(source))  # type: ignore[assignment]
        file = str(path)
        base = Path(base_dir) if base_dir else path.resolve().parent
        doc, text = load_layers_cached(path, find_scenario, _log_text)  # a sweep loads one file again and again
    # the log records the scenario as its files give it (layers merged), ``text``; the --set values
    # reach it through the resolved parameters (so that, e.g., solver.engine leaves the log unchanged)
    items = list(overrides.items()) if isinstance(overrides, dict) else [parse_override(o, file) for o in overrides]
    for key, value in items:
        doc = merge(doc, _override_layer(key, value, doc), "")
    for spec in [doc, *((doc.get("subsystems") or {}).values() if isinstance(doc.get("subsystems"), dict) else ())]:
        prune_wires(spec)
    return _build_scenario(doc, _Ctx(file, base), text)


def _log_text(doc: Any) -> str:
    return format_resolved(doc, with_origins=False)


def _top_mapping(doc: Any, file: str) -> Any:
    if not isinstance(doc, dict):
        raise ScenarioError(f"a scenario must be a mapping with keys {', '.join(TOP_KEYS)}; got {type(doc).__name__}", file, getattr(doc, "line", 1))
    return doc


def _override_layer(key: str, value: Any, doc: dict) -> dict:
    label = f"--set {key}={_short_value(value)}"
    tops = (*TOP_KEYS, *sections.registered())
    if "." not in key and not any(c in key for c in "*?") and key not in tops:
        if not (isinstance(value, dict) and "type" in value):
            raise ScenarioError("expected block.param (e.g. f1.ctrl.k1_bar=5), section.key (time.stop=5) "
                                "or block={type: ..., params: ...} to replace a block", label)
        return replace_block_layer(key, value, doc, label)
    return override_layer(key, value, doc, label, tops)


def _short_value(value: Any) -> str:
    text = json.dumps(_plain(value), default=str)
    return text if len(text) <= 40 else text[:37] + "..."


def parse_override(item: str, file: str = "--set") -> tuple[str, Any]:
    """``"ctrl1.k1=5"`` -> ("ctrl1.k1", 5); the value is parsed as YAML."""
    if "=" not in item:
        raise ScenarioError(f"--set {item!r}: expected KEY=VALUE, e.g. f1.ctrl.k1_bar=5", "--set")
    key, _, raw = item.partition("=")
    key = key.strip()
    if not key or not all(_NAME_RE.fullmatch(part) or "*" in part or "?" in part for part in key.split(".")):
        raise ScenarioError(f"--set {item!r}: {key!r} is not a dotted path like block.param", "--set")
    try:
        value = parse_value(raw) if raw.strip() else ""
    except yaml.YAMLError:
        raise ScenarioError(f"--set {item!r}: cannot parse the value {raw!r}", "--set") from None
    return key, value


@dataclass
class _Ctx:
    """Where the top file is; errors are located at the layer that wrote the value at fault."""

    file: str
    base: Path

    def err(self, msg: str, node: Any = None, key: Any = None) -> ScenarioError:
        if isinstance(node, int) and not isinstance(node, bool):
            return ScenarioError(msg, self.file, node)
        f, line = origin(node, key)
        return ScenarioError(msg, f or self.file, line or None)

    def where(self, node: Any, key: Any = None) -> str:
        f, line = origin(node, key)
        return f"{f or self.file}:{line}" if line else (f or self.file)


def _build_scenario(doc: dict, ctx: _Ctx, text: str) -> Scenario:
    known = (*TOP_KEYS, *sections.registered())
    for key in doc:
        if key not in known:
            raise ctx.err(f"unknown top-level key {key!r}; expected one of: {', '.join(known)}", doc, key)
    name = doc.get("name", Path(ctx.file).stem if ctx.file[0] != "<" else "scenario")
    if not isinstance(name, str) or not name:
        raise ctx.err("'name' must be a non-empty string", doc, "name")
    options = _solver_options(doc, ctx)
    templates = doc.get("subsystems") or LDict()
    if not isinstance(templates, dict):
        raise ctx.err("'subsystems' must be a mapping of name -> diagram", doc, "subsystems")
    for tname, tspec in templates.items():
        if not isinstance(tname, str) or not _NAME_RE.fullmatch(tname):
            raise ctx.err(f"subsystem name {tname!r} must be an identifier", templates, tname)
        if not isinstance(tspec, dict):
            raise ctx.err(f"subsystem {tname!r}: expected a mapping with {', '.join(SUBSYSTEM_KEYS)}", templates, tname)
    if "blocks" not in doc:
        raise ctx.err("missing 'blocks': a scenario needs at least one block", doc)
    diagram = Diagram(name)
    builder = _Builder(ctx, templates)
    try:
        builder.fill(diagram, doc, path="", stack=())
        built = diagram.build()
    except (BuildError, PortError, ParamError) as e:
        raise _located(str(e), ctx) from None
    _check_sample_times(built, options, builder.located, ctx)
    log_every, log_ports = _log_spec(doc, ctx, options)
    _check_log_ports(log_ports, built, doc, ctx)
    options.log_every = log_every
    loaded = sections.load_all(doc, ctx, built, reserved=TOP_KEYS)
    sc = Scenario(name, ctx.file, text, doc, diagram, built, options, log_ports, loaded, build=BuildRecord(ctx, builder.recipes))
    sc.meta = _meta(sc)
    return sc


def _located(msg: str, ctx: _Ctx) -> ScenarioError:
    """A ScenarioError from a message that may already start with 'file:line: ' (or '--set ...: ')."""
    m = re.match(r"(?P<file>[^\n]+?):(?P<line>\d+): (?P<msg>.*)", msg, re.S)
    if m:
        return ScenarioError(m.group("msg"), m.group("file"), int(m.group("line")))
    m = re.match(r"(?P<file>--set [^:\n]*): (?P<msg>.*)", msg, re.S)
    if m:
        return ScenarioError(m.group("msg"), m.group("file"))
    return ScenarioError(msg, ctx.file)


def _number(value: Any, ctx: _Ctx, node: Any, key: Any, what: str, positive: bool = False) -> float:
    return formats.number(value, what, lambda m: ctx.err(m, node, key), positive=positive)


def _solver_options(doc: dict, ctx: _Ctx) -> SolverOptions:
    """``time:`` and ``solver:`` (formats.TIME, formats.SOLVER) as SolverOptions."""
    if not isinstance(doc.get("time"), dict) and "time" in doc:
        raise ctx.err(f"'time' must be a mapping, e.g. time: {formats.TIME.example}", doc, "time")
    if "time" not in doc:
        raise ctx.err(f"missing 'time': expected time: {formats.TIME.example}", doc)
    time = formats.TIME.read(doc["time"], ctx.err)
    stop, step, start = time["stop"], time["step"], time["start"]
    if not stop > start:
        raise ctx.err(f"time: stop ({stop}) must be after start ({start})", doc["time"], "stop")
    n = whole_multiple(stop - start, step)
    if n is None:
        raise ctx.err(f"time: stop - start = {stop - start} s is not a whole number of steps of {step} s", doc["time"], "step")
    if n > formats.MAX_STEPS:
        raise ctx.err(f"time: {n} steps is more than the {formats.MAX_STEPS // 1_000_000} million quadform allows in one run", doc["time"], "step")
    solver = formats.SOLVER.read(doc.get("solver"), ctx.err)
    return SolverOptions(t_stop=stop, dt=step, t_start=start, method=solver["method"], ivp_method=solver["ivp_method"],
                         check_finite=solver["check_finite"], engine=solver["engine"], kernels=solver["kernels"], rtol=solver["rtol"],
                         atol=solver["atol"], max_step=solver["max_step"],
                         event_tol=solver["event_tol"])


def _log_spec(doc: dict, ctx: _Ctx, opt: SolverOptions) -> tuple[int, list[str]]:
    """``log:`` (formats.LOG): the logging interval in steps and the port patterns."""
    node = doc.get("log")
    log = formats.LOG.read(node, ctx.err)
    if log["every"] is not None and log["rate"] is not None:
        raise ctx.err("log: give either 'every' (s) or 'rate' (Hz), not both", node, "rate")
    every = log["every"] if log["every"] is not None else (1.0 / log["rate"] if log["rate"] is not None else opt.dt)
    k = whole_multiple(every, opt.dt)
    if k is None or k < 1:
        raise ctx.err(f"log: interval {every} s is not a whole multiple of the step {opt.dt} s", node, "every" if log["every"] is not None else "rate")
    return k, log["ports"]


def _check_sample_times(built: Any, opt: SolverOptions, located: dict[str, str], ctx: _Ctx) -> None:
    """Every held block's sample time is a whole multiple of the step (as the simulator needs),
    reported at the line of the block (its ``sample_time`` where the file gives one)."""
    for path, b in built.blocks:
        st = getattr(b, "sample_time", None)
        if st and whole_multiple(st, opt.dt) is None:
            where = located.get(path)
            msg = f"block {path!r}: sample time {st} s is not a whole multiple of the step {opt.dt} s"
            raise _located(f"{where}: {msg}" if where else msg, ctx)


def _check_log_ports(patterns: list[str], built: Any, doc: dict, ctx: _Ctx) -> None:
    """Every ``log.ports`` pattern matches at least one output ``block.port`` of the diagram."""
    signals = [f"{path}.{q.name}" for path, b in built.blocks for q in b.outputs]
    node = doc.get("log")
    ports = node.get("ports") if isinstance(node, dict) else None
    for i, pat in enumerate(patterns):
        if not any(fnmatch.fnmatchcase(sig, pat) for sig in signals):
            shown = ", ".join(signals[:12]) + (f", ... ({len(signals)} in all)" if len(signals) > 12 else "")
            at = (ports, i) if isinstance(ports, list) else (node, "ports")
            raise ctx.err(f"log.ports: pattern {show(pat)} matches no output port; ports are: {shown}", *at)


class _Builder:
    """Turns the 'blocks'/'connections' of a document (or subsystem) into a Diagram."""

    def __init__(self, ctx: _Ctx, templates: dict) -> None:
        self.ctx, self.templates = ctx, templates
        #: leaf block path -> where it is declared ("file:line", its sample_time's line if given)
        self.located: dict[str, str] = {}
        #: leaf block path -> how it was built
        self.recipes: dict[str, Recipe] = {}

    def fill(self, diagram: Diagram, spec: dict, path: str, stack: tuple[str, ...]) -> None:
        ctx = self.ctx
        blocks = spec.get("blocks")
        if not isinstance(blocks, dict) or not blocks:
            raise ctx.err(f"{'subsystem ' + stack[-1] + ': ' if stack else ''}'blocks' must be a non-empty mapping of name -> {{type, params}}", spec, "blocks" if "blocks" in spec else None)
        for name, bspec in blocks.items():
            if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
                raise ctx.err(f"block name {name!r} must be an identifier (letters, digits, _)", blocks, name)
            diagram.add(self.element(name, bspec, blocks, path, stack), ctx.where(blocks, name))
        conns = spec.get("connections") or LList()
        if not isinstance(conns, list):
            raise ctx.err("'connections' must be a list like ['a.y -> b.u']", spec, "connections")
        for i, c in enumerate(conns):
            src, dsts = self.connection(c, conns, i)
            for dst in dsts:
                diagram.connect(src, dst, ctx.where(conns, i))

    def connection(self, c: Any, conns: LList, i: int) -> tuple[str, list[str]]:
        ctx = self.ctx
        form = "'a.y -> b.u', [a.y, b.u] or {from: a.y, to: [b.u, c.u]}"
        if isinstance(c, str) and "->" in c:
            src, _, dst = c.partition("->")
            dsts = [d.strip() for d in dst.split(",")]
            src = src.strip()
        elif isinstance(c, list) and len(c) == 2 and all(isinstance(x, str) for x in c):
            src, dsts = c[0], [c[1]]
        elif isinstance(c, dict) and set(c) == {"from", "to"}:
            src, dst = c["from"], c["to"]
            dsts = dst if isinstance(dst, list) else [dst]
        else:
            raise ctx.err(f"connection {c!r}: expected {form}", conns, i)
        for ref in [src, *dsts]:
            if not isinstance(ref, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+", ref):
                raise ctx.err(f"connection {c!r}: {ref!r} is not a 'block.port' reference", conns, i)
        return src, dsts

    def element(self, name: str, bspec: Any, parent: LDict, path: str, stack: tuple[str, ...]) -> Block | Diagram:
        ctx = self.ctx
        full = f"{path}{name}"
        if not isinstance(bspec, dict):
            raise ctx.err(f"block {full!r}: expected a mapping with 'type' (and 'params'), got {show(bspec)}", parent, name)
        btype = bspec.get("type")
        allowed = BLOCK_KEYS + (INSTANCE_KEYS if isinstance(btype, str) and btype in self.templates else ())
        for k in bspec:
            if k not in allowed:
                extra = f" ({', '.join(INSTANCE_KEYS)} only on an instance of a subsystem)" if k in INSTANCE_KEYS else ""
                raise ctx.err(f"block {full!r}: unknown key {k!r}; expected one of: {', '.join(allowed)}{extra}", bspec, k)
        if "type" in bspec and (not isinstance(btype, str) or not btype):
            raise ctx.err(f"block {full!r}: 'type' must be a block type name (a registered block type, a subsystem name "
                          f"or 'package.module:Class'), got {show(btype)}", bspec, "type")
        if not isinstance(btype, str) or not btype:
            raise ctx.err(f"block {full!r}: missing 'type' (a registered block type, a subsystem name or 'package.module:Class')", bspec, None)
        params = bspec.get("params") or LDict()
        if not isinstance(params, dict):
            raise ctx.err(f"block {full!r}: 'params' must be a mapping of name -> value", bspec, "params")
        if btype in self.templates:
            if btype in stack:
                raise ctx.err(f"subsystem {btype!r} contains itself ({' -> '.join(stack + (btype,))})", bspec, "type")
            if "sample_time" in bspec:
                raise ctx.err(f"block {full!r}: sample_time applies to leaf blocks, not to subsystem {btype!r}", bspec, "sample_time")
            return self.subsystem(name, btype, params, bspec, full, stack)
        try:
            cls = blocktypes.resolve(btype)
        except LookupError as e:
            extra = f"; subsystems: {', '.join(self.templates)}" if self.templates else ""
            raise ctx.err(f"block {full!r}: {e}{extra}", bspec, "type") from None
        if not (isinstance(cls, type) and issubclass(cls, Block)):
            raise ctx.err(f"block {full!r}: {btype!r} is not a quadform Block class", bspec, "type")
        values = self.param_values(cls, params, full)
        if "sample_time" in bspec:
            values_st = _number(bspec["sample_time"], ctx, bspec, "sample_time", f"block {full!r}: sample_time", positive=True)
        else:
            values_st = None
        try:
            block = cls(name, **values)
        except QuadformError as e:
            key = _param_in_message(str(e), params)
            raise ctx.err(str(e), params if key is not None else bspec, key if key is not None else "type") from None
        except Exception as e:  # a user's block that fails in its constructor
            raise ctx.err(f"block {full!r} ({btype}) failed to initialise: {type(e).__name__}: {e}", bspec, "type") from None
        if values_st is not None:
            from .sampled import sampled

            try:
                block = sampled(block, values_st)
            except QuadformError as e:
                raise ctx.err(str(e), bspec, "sample_time") from None
        block.type_label = btype  # type: ignore[attr-defined]
        self.located[full] = ctx.where(bspec, "sample_time" if "sample_time" in bspec else "type")
        self.recipes[full] = Recipe(cls, values, values_st, btype)
        return block

    def param_values(self, cls: type, params: dict, full: str) -> dict:
        ctx = self.ctx
        specs = {s.name: s for s in cls.params}
        out = {}
        for key, value in params.items():
            if not isinstance(key, str):
                raise ctx.err(f"block {full!r}: parameter names must be strings, got {show(key)}", params, key)
            s = specs.get(key)
            if s is None:
                raise ctx.err(f"block {full!r} ({cls.type_name or cls.__name__}): unknown parameter {key!r}; known parameters: {', '.join(specs) or '(none)'}", params, key)
            try:
                out[key] = _numeric(value, s)
            except ValueError as e:
                raise ctx.err(f"block {full!r}: parameter {key!r} expects {s.expected()}: {e}", params, key) from None
        if "base_dir" in specs and "base_dir" not in out:
            out["base_dir"] = str(self.base_dir(params, "path"))
        return out

    def base_dir(self, node: Any, key: str) -> Path:
        """The folder relative paths in ``node[key]`` are relative to: the file of the layer that
        wrote it (the working folder for --set, the top file's folder for text and dicts)."""
        f = origin(node, key)[0] if key in node else origin(node)[0]
        if f is None or f.startswith("<"):
            return self.ctx.base
        if f.startswith("--set"):
            return Path.cwd()
        return Path(f).resolve().parent

    def subsystem(self, name: str, tname: str, params: dict, bspec: dict, full: str, stack: tuple[str, ...]) -> Diagram:
        ctx = self.ctx
        tspec = copy_doc(self.templates[tname])
        patch = {k: bspec[k] for k in INSTANCE_KEYS if k in bspec}
        if patch:  # this instance's own changes to the subsystem (e.g. --set f1.plant={type: fmu})
            layer = LDict(patch)
            for k in patch:
                layer.set_origin(k, *origin(bspec, k))
            tspec = merge(tspec, layer, f"{full}")
            prune_wires(tspec)
        for k in tspec:
            if k not in SUBSYSTEM_KEYS:
                raise ctx.err(f"subsystem {tname!r}: unknown key {k!r}; expected one of: {', '.join(SUBSYSTEM_KEYS)}", self.templates[tname], k)
        inner = tspec.get("blocks")
        if not isinstance(inner, dict):
            raise ctx.err(f"subsystem {tname!r}: 'blocks' must be a non-empty mapping", self.templates[tname])
        aliases = tspec.get("params") or LDict()
        if not isinstance(aliases, dict):
            raise ctx.err(f"subsystem {tname!r}: 'params' must map a name to inner 'block.param' paths", self.templates[tname], "params")
        expanded: list[tuple[str, Any]] = []
        for key, value in _flatten_params(params):
            if "." not in key and key in aliases:
                targets = aliases[key] if isinstance(aliases[key], list) else [aliases[key]]
                if not all(isinstance(x, str) and "." in x for x in targets):
                    raise ctx.err(f"subsystem {tname!r}: parameter {key!r} must name inner 'block.param' paths", aliases, key)
                expanded += [(target, value) for target in targets]
            else:
                expanded.append((key, value))
        for key, value in expanded:
            head, _, rest = key.partition(".")
            if not rest:
                names = ", ".join([*aliases, *(f"{b}.<param>" for b in inner)])
                raise ctx.err(f"block {full!r} (subsystem {tname}): unknown parameter {key!r}; expected one of: {names}", params, key.split(".")[0])
            if head not in inner:
                raise ctx.err(f"block {full!r} (subsystem {tname}): no inner block {head!r}; inner blocks: {', '.join(inner)}", params, key.split(".")[0])
            ispec = inner[head]
            if not isinstance(ispec, dict):
                raise ctx.err(f"subsystem {tname!r}: block {head!r} must be a mapping", inner, head)
            ip = ispec.get("params")
            where = origin(params, key.split(".")[0])
            if ip is None:
                ip = ispec["params"] = LDict()
                ip.file, ip.line = where[0], where[1] or 0
            ip[rest] = value
            if isinstance(ip, LDict):  # the instance's value is located where the instance wrote it
                ip.set_origin(rest, *where)
        d = Diagram(name)
        self.fill(d, tspec, f"{full}.", stack + (tname,))
        for kind, section in (("inputs", tspec.get("inputs") or LDict()), ("outputs", tspec.get("outputs") or LDict())):
            if not isinstance(section, dict):
                raise ctx.err(f"subsystem {tname!r}: '{kind}' must be a mapping of name -> port(s)", tspec, kind)
            for ename, target in section.items():
                if not isinstance(ename, str) or not _NAME_RE.fullmatch(ename):
                    raise ctx.err(f"subsystem {tname!r}: {kind[:-1]} name {ename!r} must be an identifier", section, ename)
                refs = target if isinstance(target, list) else [target]
                if not refs or not all(isinstance(r, str) and "." in r for r in refs) or (kind == "outputs" and len(refs) != 1):
                    want = "'block.port'" if kind == "outputs" else "'block.port' or a list of them"
                    raise ctx.err(f"subsystem {tname!r}: {kind[:-1]} {ename!r} must be {want}", section, ename)
                where = ctx.where(section, ename)
                if kind == "inputs":
                    d.expose_input(ename, refs, where)
                else:
                    d.expose_output(ename, refs[0], where)
        return d


def _flatten_params(params: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """``{ctrl: {k1: 3}, plant.p0: [..]}`` -> [("ctrl.k1", 3), ("plant.p0", [..])]."""
    out = []
    for k, v in params.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and "." not in str(k) and not prefix:
            out.extend(_flatten_params(v, key + "."))
        else:
            out.append((key, v))
    return out


def _numeric(value: Any, spec: Param) -> Any:
    """Evaluate arithmetic strings ("pi/3") where the parameter expects numbers."""
    if spec.kind == "float" and isinstance(value, str):
        return eval_number(value)
    if spec.kind == "vector":
        if isinstance(value, str) and spec.broadcast:
            return eval_number(value)
        if isinstance(value, list):
            return [eval_number(v) if isinstance(v, str) else v for v in value]
    if spec.kind == "matrix" and isinstance(value, list):
        return [[eval_number(v) if isinstance(v, str) else v for v in row] if isinstance(row, list) else row for row in value]
    return value


def _param_in_message(msg: str, params: dict) -> str | None:
    m = re.search(r"parameter '([^']+)'", msg)
    return m.group(1) if m and m.group(1) in params else None


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return repr(v)


def _meta(sc: Scenario, same: tuple[dict, Collection[str]] | None = None) -> dict:
    """The run's metadata; ``same``: (a metadata, the blocks whose ``params`` and ``guards``
    entries it holds for this scenario too: blocks that have not changed)."""
    from . import __version__

    old, keep = same if same is not None else ({}, ())
    kept = lambda entry: {p: v for p, v in old.get(entry, {}).items() if p in keep}  # noqa: E731
    known_params, known_guards = kept("params"), kept("guards")
    blocks = {p: getattr(b, "type_label", b.type_name or type(b).__name__) for p, b in sc.built.blocks}
    params = {p: known_params[p] if p in known_params else {k: _jsonable(v) for k, v in b.p._asdict().items() if k != "base_dir"}
              for p, b in sc.built.blocks}
    guards = {p: known_guards[p] if p in known_guards else _jsonable(b.guard_settings())
              for p, b in sc.built.blocks if hasattr(b, "guard_settings")}
    return {
        "scenario": sc.name,
        "scenario_file": Path(sc.file).name,
        "scenario_text": sc.text,
        "blocks": blocks,
        "params": params,
        "guards": guards,
        **sections.meta(sc.sections),
        "aliases": dict(sc.built.aliases),
        "time": {"start": sc.options.t_start, "stop": sc.options.t_stop, "step": sc.options.dt,
                 "log_every_s": sc.options.dt * sc.options.log_every},
        "solver": sc.options.method if sc.options.method == "rk4" else f"solve_ivp/{sc.options.ivp_method}",
        "quadform_version": __version__,
    }


# ----------------------------------------------------------------------------------------
# running
# ----------------------------------------------------------------------------------------
def summarize(sc: Scenario) -> Callable[[Result], dict]:
    """The summary of a run: scenario facts and guards, then what each section adds."""

    def make(res: Result) -> dict:
        err = res.error
        out: dict[str, Any] = {
            "scenario": sc.name,
            "completed": err is None,
            "error": None if err is None else str(err),
            "t_end": float(res.t[-1]) if res.t.size else None,
            "samples": int(res.t.size),
            "step": sc.options.dt,
            "solver": sc.meta["solver"],
            "guards": sc.meta["guards"],
        }
        out.update(sections.summarize(sc.sections, res, sc))
        return _jsonable(out)

    return make


def run(
    source: str | Path | dict | Scenario,
    overrides: Iterable[str] | dict = (),
    *,
    out: str | Path | None = None,
    sinks: Sequence[Sink] = (),
    progress: Callable[[float], None] | None = None,
) -> Result:
    """Load (unless given a Scenario) and run a scenario; return its Result with ``summary``.

    ``out`` writes an MCAP log of the run. On failure a SimulationError is raised whose
    ``.result`` holds the run up to the failure (and the log is finished properly).
    """
    sc = source if isinstance(source, Scenario) else load_scenario(source, overrides)
    all_sinks = list(sinks)
    if out is not None:
        from .mcaplog.writer import McapSink

        all_sinks.append(McapSink(out, ports=sc.log_ports))
    sim = sc.simulator(all_sinks)
    return sim.run(sc.meta, progress=progress, summarize=summarize(sc))
