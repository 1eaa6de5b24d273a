"""YAML loading that remembers line numbers, rejects duplicate keys, and evaluates numbers.

Mappings load as ``LDict`` and sequences as ``LList``; both carry ``line`` (1-based) and, for
each key/item, the line where it stands, so that every scenario error can be located.
"""
from __future__ import annotations

import ast
import math
import operator
import re
from typing import Any

import yaml

from .errors import ScenarioError, show


class LDict(dict):
    """A mapping that remembers where it and each of its keys were written (file, line)."""

    line: int = 0
    file: str | None = None
    key_lines: dict
    key_files: dict

    def line_of(self, key: Any) -> int:
        return getattr(self, "key_lines", {}).get(key, self.line)

    def file_of(self, key: Any) -> str | None:
        return getattr(self, "key_files", {}).get(key, self.file)

    def set_origin(self, key: Any, file: str | None, line: int) -> None:
        if not hasattr(self, "key_lines"):
            self.key_lines = {}
        if not hasattr(self, "key_files"):
            self.key_files = {}
        self.key_lines[key], self.key_files[key] = line, file


class LList(list):
    """A sequence that remembers where it and each of its items were written (file, line)."""

    line: int = 0
    file: str | None = None
    item_lines: list
    item_files: list

    def line_of(self, i: int) -> int:
        lines = getattr(self, "item_lines", [])
        return lines[i] if 0 <= i < len(lines) else self.line

    def file_of(self, i: int) -> str | None:
        files = getattr(self, "item_files", [])
        return files[i] if 0 <= i < len(files) else self.file


def origin(node: Any, key: Any = None) -> tuple[str | None, int | None]:
    """(file, line) where ``node[key]`` (or ``node`` itself) was written; (None, None) if unknown."""
    if isinstance(node, LDict):
        return (node.file_of(key), node.line_of(key)) if key is not None else (node.file, node.line)
    if isinstance(node, LList):
        return (node.file_of(key), node.line_of(key)) if isinstance(key, int) else (node.file, node.line)
    return None, None


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 booleans: only true/false (any case form) are booleans, so that
    ``guards: off`` or ``--set x.mode=on`` stay the strings a choice parameter expects."""


def _yaml12_booleans(loader: type[yaml.SafeLoader]) -> None:
    bool_tag = "tag:yaml.org,2002:bool"
    table = {ch: [r for r in rs if r[0] != bool_tag] for ch, rs in yaml.SafeLoader.yaml_implicit_resolvers.items()}
    loader.yaml_implicit_resolvers = table
    loader.add_implicit_resolver(bool_tag, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))


_yaml12_booleans(_Loader)


class _ScalarLoader(yaml.SafeLoader):
    """The same booleans for a single value (``--set K=V``); plain dicts and lists."""


_yaml12_booleans(_ScalarLoader)


def _on_libyaml(loader: type[yaml.SafeLoader]) -> type | None:
    """``loader`` on libyaml's parser (``yaml.CSafeLoader``), where PyYAML has it: its Python
    resolvers and constructors, so the same values, types and origins, parsed ~10x faster."""
    if not getattr(yaml, "__with_libyaml__", False):
        return None
    return type(f"C{loader.__name__}", (yaml.CSafeLoader,), {"yaml_implicit_resolvers": loader.yaml_implicit_resolvers,
                                                         "yaml_constructors": loader.yaml_constructors})


#: a sweep case sets ~20 values with ``parse_value``: the Python parser took ~0.4 ms each
_CScalarLoader = _on_libyaml(_ScalarLoader)


#: a float as ``repr`` writes it (with the dot PyYAML's YAML 1.1 resolver needs, ``values._yaml_float``),
#: or a flow list of them: what a sweep's draws are written as, read without the parser
_REPR_FLOAT = r"-?(?:0|[1-9][0-9]*)\.[0-9]+(?:e[-+][0-9]+)?"
_REPR_FLOATS = re.compile(rf"(?P<one>{_REPR_FLOAT})|\[(?P<list>{_REPR_FLOAT}(?:, {_REPR_FLOAT})*)\]")


def parse_value(text: str) -> Any:
    """A value written on the command line, read as YAML (1.2 booleans). Raises yaml.YAMLError
    (the Python parser's: a text libyaml rejects is parsed again by it). A float or a flow list
    of floats as ``repr`` writes them is read by ``float`` (the same values: tests/scenario/test_yamlio.py)."""
    m = _REPR_FLOATS.fullmatch(text)
    if m is not None:
        return float(m["one"]) if m["one"] is not None else [float(x) for x in m["list"].split(", ")]
    if _CScalarLoader is not None:
        try:
            return yaml.load(text, Loader=_CScalarLoader)  # noqa: S506 - a SafeLoader's resolvers and constructors
        except Exception:  # noqa: BLE001 - the Python parser says what is wrong
            pass
    return yaml.load(text, Loader=_ScalarLoader)  # noqa: S506 - a SafeLoader subclass


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> LDict:
    # YAML merge keys (``<<: *base``): keys written in the mapping itself override merged ones
    # (and later merged mappings override earlier ones); a key written twice is an error.
    own = {id(k) for k, _ in node.value if k.tag != "tag:yaml.org,2002:merge"}
    loader.flatten_mapping(node)
    out = LDict()
    out.line, out.file = node.start_mark.line + 1, loader.name
    out.key_lines, out.key_files = {}, {}
    written: set[Any] = set()  # keys written in the mapping itself (not merged in)
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise ScenarioError(f"a mapping key must be a plain value, got {show(key)}", loader.name, key_node.start_mark.line + 1) from None
        if key in written:
            raise ScenarioError(f"duplicate key {key!r} (first at line {out.key_lines[key]})", loader.name, key_node.start_mark.line + 1)
        if id(key_node) in own:
            written.add(key)
        out.pop(key, None)  # a merged key is overridden by a later writer
        out[key] = loader.construct_object(value_node, deep=True)
        out.set_origin(key, loader.name, key_node.start_mark.line + 1)
    return out


def _construct_sequence(loader: _Loader, node: yaml.SequenceNode) -> LList:
    out = LList(loader.construct_object(child, deep=True) for child in node.value)
    out.line, out.file = node.start_mark.line + 1, loader.name
    out.item_lines = [child.start_mark.line + 1 for child in node.value]
    out.item_files = [loader.name] * len(node.value)
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_SEQUENCE_TAG, _construct_sequence)

#: the Python parser and composer take ~5 ms per scenario file, libyaml a tenth of that; a
#: document libyaml rejects is parsed again by ``_Loader``, whose error is the one given
_CLoader = _on_libyaml(_Loader)


#: bounds of one YAML document: its size in characters, and the number of nodes it has once
#: every alias is expanded (an "alias bomb" of 800 bytes expands to billions). The largest
#: shipped document has 314 expanded nodes and 4 kB; the bounds leave room for a swarm of a
#: thousand followers written out one by one.
MAX_DOCUMENT_CHARS = 1_000_000
MAX_EXPANDED_NODES = 100_000


def load_yaml(text: str, file: str) -> Any:
    """Parse YAML text; syntax errors and oversize documents become a located ScenarioError."""
    if len(text) > MAX_DOCUMENT_CHARS:
        raise ScenarioError(f"document too large: {len(text):,} characters (at most {MAX_DOCUMENT_CHARS:,})", file)
    if _CLoader is not None:
        try:
            return _parse(_CLoader, text, file)
        except Exception:  # noqa: BLE001 - the Python parser says what is wrong, as it always has
            pass
    try:
        return _parse(_Loader, text, file)
    except ScenarioError:
        raise
    except yaml.MarkedYAMLError as e:
        mark = e.problem_mark or e.context_mark
        line = mark.line + 1 if mark is not None else None
        raise ScenarioError(f"invalid YAML: {e.problem or e.context}", file, line) from None
    except yaml.YAMLError as e:
        raise ScenarioError(f"invalid YAML: {' '.join(str(e).split())}", file) from None
    except RecursionError:
        raise ScenarioError("invalid YAML: nesting too deep", file) from None


def _parse(loader_class: type, text: str, file: str) -> Any:
    loader = loader_class(text)
    try:
        loader.name = file
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expanded_size(node, file)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _check_expanded_size(root: yaml.Node, file: str) -> None:
    """Count the nodes of ``root`` with every alias expanded (memoised per node: linear time)."""
    size: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in size:
            continue
        if isinstance(node, yaml.ScalarNode):
            size[id(node)] = 1
            continue
        kids = [c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode) else list(node.value)
        if not children_done:
            stack.append((node, True))
            stack.extend((c, False) for c in kids if id(c) not in size)
            continue
        n = 1 + sum(size.get(id(c), 0) for c in kids)  # a node inside itself (a recursive alias) counts 0
        size[id(node)] = n
        if n > MAX_EXPANDED_NODES:
            raise ScenarioError(f"document too large once its aliases are expanded: more than {MAX_EXPANDED_NODES:,} "
                                "values (an alias bomb?)", file, node.start_mark.line + 1)


# -- numeric expressions in parameter values ("pi/3", "-pi/3", "2*sqrt(2)") ----------------
_BIN = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
        ast.Pow: operator.pow}
_UN = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_NAMES = {"pi": math.pi, "e": math.e, "g": 9.8}
_FUNCS = {"sqrt": math.sqrt, "sin": math.sin, "cos": math.cos, "tan": math.tan, "radians": math.radians,
          "deg": math.radians, "exp": math.exp, "log": math.log, "atan": math.atan}


def eval_number(text: str) -> float:
    """Evaluate a small arithmetic expression (numbers, pi, e, + - * / **, sqrt, sin, cos, ...).

    Raises ValueError with a short reason for anything else.
    """
    if len(text) > 200:
        raise ValueError("expression too long")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise ValueError(f"not a number or arithmetic expression: {text!r}") from None

    def ev(n: ast.AST) -> float:
        if isinstance(n, ast.Expression):
            return ev(n.body)
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)) and not isinstance(n.value, bool):
            return float(n.value)
        if isinstance(n, ast.Name) and n.id in _NAMES:
            return _NAMES[n.id]
        if isinstance(n, ast.BinOp) and type(n.op) in _BIN:
            a, b = ev(n.left), ev(n.right)
            if isinstance(n.op, ast.Pow) and abs(b) > 64:
                raise ValueError("exponent too large")
            return _BIN[type(n.op)](a, b)
        if isinstance(n, ast.UnaryOp) and type(n.op) in _UN:
            return _UN[type(n.op)](ev(n.operand))
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in _FUNCS and len(n.args) == 1 and not n.keywords:
            return _FUNCS[n.func.id](ev(n.args[0]))
        raise ValueError(f"not a number or arithmetic expression: {text!r}")

    try:
        value = float(ev(tree))
    except (ZeroDivisionError, OverflowError, ValueError) as e:
        raise ValueError(str(e) or f"cannot evaluate {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not finite")
    return value
