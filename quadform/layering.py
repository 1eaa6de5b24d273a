"""Scenario layering: a scenario file may build on others, and ``--set`` is the last layer.

A file names its bases and libraries at the top::

    extends: paper_iv_a.yaml        # one base or a list, relative to this file; chains allowed
    use: vehicles.yaml              # subsystems taken from a library file (one or a list)

The merged document is the bases (in order), then the libraries' ``subsystems``, then the file
itself, each layer deep-merged onto what came before:

* mappings merge key by key (new keys are added at the end, in the layer's order);
* lists and scalars are replaced;
* ``key: {$replace: VALUE}`` replaces the base's value whole (e.g. one block by another);
* ``key: {$delete: true}`` removes the key (a block, a parameter, ...); the key must exist;
* a list is extended or thinned with ``key: {$append: [...], $delete: [...]}``: for
  ``connections``, a deleted item names one wire (``"a.y -> b.u"``), also one destination of a
  fan-out line; a removed block takes the wires that reach it along;
* a mapping in one layer and a list or scalar in another is a type conflict (an error: say
  ``$replace`` to change a value's kind);
* ``name`` and ``description`` are not inherited: a scenario is named after its own file (its
  stem) unless it says otherwise.

Every value keeps the file and line of the layer that wrote it (``yamlio.origin``), so every
error names the layer at fault; ``format_resolved`` prints the merged scenario with origins.
"""
from __future__ import annotations

import os
import re
import time
from pathlib import Path
from typing import Any, Callable, Iterable, NamedTuple

import yaml

from .errors import ScenarioError, show
from .yamlio import LDict, LList, load_yaml, origin

REPLACE, DELETE, APPEND = "$replace", "$delete", "$append"
LAYER_KEYS = ("extends", "use")
#: the keys a library file (``use:``) may have
LIBRARY_KEYS = ("subsystems", "use", "description")
#: keys that belong to one file and are not inherited by the files that extend it
OWN_KEYS = ("name", "description")
MAX_DEPTH = 16

#: optional lookup of a bare name (``paper_iv_a``) among shipped scenarios, set by quadform.shipped
Finder = Callable[[str], "Path | None"]


class _Read(NamedTuple):
    """A file as ``read_file`` read it: the digest of its bytes, and its ``os.stat`` signature
    taken before the read -- None when the file had changed less than ``RACY_NS`` before, when
    an edit in the same tick of the file system's clock could leave the signature as it was."""

    path: str
    digest: bytes
    stat: tuple[int, ...] | None


#: while ``load_layers_cached`` loads: the files read
_reading: list[_Read] | None = None
#: ``load_layers_cached``: resolved path -> (files read, doc, text)
_CACHE: dict[str, tuple[tuple[_Read, ...], LDict, str]] = {}
_CACHE_MAX = 32
#: a file changed within this long before it was read is checked by its bytes (as git's "racy" entries)
RACY_NS = 2_000_000_000


def _digest(data: bytes) -> bytes:
    import hashlib

    return hashlib.blake2b(data, digest_size=16).digest()


def load_layers_cached(path: Path, find: Finder | None, text: Callable[[LDict], str]) -> tuple[LDict, str]:
    """``(load_layers(path, find), text(doc))``, the pair kept per process while none of the files
    it was read from changes: a sweep's cases and draws load the same files over and over. A file
    is unchanged when its ``os.stat`` signature (device, inode, size, modification and change
    times) is the one taken before it was read, or else when it has the same bytes; the signature
    is not trusted for a file changed less than ``RACY_NS`` before it was read (an edit within
    the same tick of the file system's clock would keep it). The caller gets a deep copy of the
    document (the loader mutates it)."""
    global _reading
    key = str(path.resolve())
    hit = _CACHE.get(key)
    if hit is not None and _unchanged(hit[0]):
        return copy_doc(hit[1]), hit[2]
    outer, _reading = _reading, []
    try:
        doc = load_layers(path, find)
        files = tuple(dict.fromkeys(_reading))
    finally:
        _reading = outer
    out = text(doc)
    if len(_CACHE) >= _CACHE_MAX:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (files, copy_doc(doc), out)
    return doc, out


def cached_unchanged(path: str | Path) -> bool:
    """Whether ``load_layers_cached`` holds ``path`` and none of the files it was read from has changed."""
    hit = _CACHE.get(str(Path(path).resolve()))
    return hit is not None and _unchanged(hit[0])


def _unchanged(files: tuple[_Read, ...]) -> bool:
    try:
        return all((f.stat is not None and _signature(os.stat(f.path)) == f.stat) or _digest(Path(f.path).read_bytes()) == f.digest
                   for f in files)
    except OSError:
        return False


def _signature(st: os.stat_result) -> tuple[int, ...]:
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns)


def _trusted_signature(path: Path) -> tuple[int, ...] | None:
    """``path``'s stat signature, taken now (before its read); None where it changed within ``RACY_NS``."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return _signature(st) if time.time_ns() - max(st.st_mtime_ns, st.st_ctime_ns) > RACY_NS else None


def copy_doc(node: Any) -> Any:
    """A deep copy of a parsed document: its LDict/LList nodes with their origins (and a merged
    mapping's ``deleted`` keys); the leaves (numbers, strings) are immutable and shared."""
    if isinstance(node, LDict):
        out = LDict((k, copy_doc(v)) for k, v in node.items())
        out.__dict__.update({k: (set(v) if k == "deleted" else dict(v) if isinstance(v, dict) else v)
                             for k, v in node.__dict__.items()})
        return out
    if isinstance(node, LList):
        out_l = LList(copy_doc(v) for v in node)
        out_l.__dict__.update({k: list(v) if isinstance(v, list) else v for k, v in node.__dict__.items()})
        return out_l
    if isinstance(node, dict):
        return {k: copy_doc(v) for k, v in node.items()}
    if isinstance(node, list):
        return [copy_doc(v) for v in node]
    return node


def read_file(path: Path, what: str = "scenario") -> LDict | Any:
    """Parse one YAML file (origins recorded); a missing or unreadable file is a ScenarioError."""
    file = str(path)
    if not path.is_file():
        raise ScenarioError(f"no such {what} file" if not path.exists() else "not a file", file)
    signature = _trusted_signature(path) if _reading is not None else None
    try:
        data = path.read_bytes()
        text = data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")  # as read_text's universal newlines
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"cannot read: {e}", file) from None
    if _reading is not None:
        _reading.append(_Read(str(path.resolve()), _digest(data), signature))
    return load_yaml(text, file)


def load_layers(path: Path, find: Finder | None = None) -> LDict:
    """The merged document of the scenario file ``path`` and all its layers."""
    return _resolve(path, (), find, "scenario")


def resolve_doc(doc: LDict, base_dir: Path, find: Finder | None = None, label: str = "<text>") -> LDict:
    """The merged document of an already-parsed top document (YAML text or a dict)."""
    return _layered(doc, base_dir, (label,), find)


def _resolve(path: Path, stack: tuple[str, ...], find: Finder | None, what: str) -> LDict:
    key = str(path.resolve())
    if key in stack:
        chain = " -> ".join([*(_short(s) for s in stack[stack.index(key):]), _short(key)])
        raise ScenarioError(f"layering cycle: {chain}", str(path))
    if len(stack) >= MAX_DEPTH:
        raise ScenarioError(f"layering deeper than {MAX_DEPTH} files (a cycle?)", str(path))
    doc = read_file(path, what)
    if not isinstance(doc, dict):
        raise ScenarioError(f"a {what} must be a mapping; got {type(doc).__name__}", str(path), getattr(doc, "line", 1))
    return _layered(doc, path.resolve().parent, (*stack, key), find)


def _layered(doc: LDict, base_dir: Path, stack: tuple[str, ...], find: Finder | None) -> LDict:
    merged: Any = None
    for ref, node, i in _refs(doc, "extends"):
        merged = merge(merged, _resolve(_locate(ref, base_dir, node, i, "extends", find), stack, find, "scenario"), "")
    for ref, node, i in _refs(doc, "use"):
        lib = _resolve(_locate(ref, base_dir, node, i, "use", find), stack, find, "library")
        for k in lib:
            if k not in LIBRARY_KEYS:
                f, line = origin(lib, k)
                raise ScenarioError(f"library {ref!r}: unknown key {k!r}; a library (use:) holds only: {', '.join(LIBRARY_KEYS)}", f, line)
        if "subsystems" in lib:
            merged = merge(merged, _only(lib, "subsystems"), "")
    if isinstance(merged, dict):  # a file's name and description are its own, not its base's
        for k in OWN_KEYS:
            merged.pop(k, None)
    own = LDict({k: v for k, v in doc.items() if k not in LAYER_KEYS})
    _copy_origins(doc, own)
    return merge(merged, own, "")


def _refs(doc: LDict, key: str) -> Iterable[tuple[str, Any, Any]]:
    if key not in doc:
        return
    value = doc[key]
    items = value if isinstance(value, list) else [value]
    for i, ref in enumerate(items):
        node, k = (value, i) if isinstance(value, list) else (doc, key)
        if not isinstance(ref, str) or not ref:
            f, line = origin(node, k)
            raise ScenarioError(f"{key}: expected a file name (or a list of them), got {show(ref)}", f, line)
        yield ref, node, k


def _locate(ref: str, base_dir: Path, node: Any, key: Any, what: str, find: Finder | None) -> Path:
    path = (base_dir / ref) if not Path(ref).is_absolute() else Path(ref)
    if path.is_file():
        return path
    shipped = find(ref) if find is not None and "/" not in ref else None
    if shipped is not None:
        return shipped
    f, line = origin(node, key)
    raise ScenarioError(f"{what}: no such file {ref!r} (looked in {base_dir})", f, line)


def _only(doc: LDict, key: str) -> LDict:
    out = LDict({key: doc[key]})
    out.line, out.file = doc.line, doc.file
    out.set_origin(key, *origin(doc, key))
    return out


def _copy_origins(src: LDict, dst: LDict) -> None:
    dst.line, dst.file = src.line, src.file
    for k in dst:
        dst.set_origin(k, *origin(src, k))


def _short(path: str) -> str:
    return Path(path).name


def _where(node: Any, key: Any = None) -> str:
    f, line = origin(node, key)
    return f"{f}:{line}" if f and line else (f or "?")


def _kind(v: Any) -> str:
    return "a mapping" if isinstance(v, dict) else "a list" if isinstance(v, list) else f"a {type(v).__name__}"


# -- the merge -------------------------------------------------------------------------------
class _Deleted:
    """Marker: the layer removes this key."""


DELETED = _Deleted()


def merge(base: Any, layer: Any, path: str, base_node: Any = None, base_key: Any = None,
          layer_node: Any = None, layer_key: Any = None) -> Any:
    """``layer`` deep-merged onto ``base`` (see the module docstring); returns a new value."""
    directive = _directive(layer, path)
    if directive == REPLACE:
        return materialize(layer[REPLACE], path)
    if directive == DELETE:
        return DELETED
    if directive == APPEND:
        return _list_edit(base, layer, path, base_node, base_key)
    if isinstance(layer, dict):
        if base is not None and not isinstance(base, dict):
            raise _conflict(path, base, layer, base_node, base_key, layer_node, layer_key)
        out = LDict()
        src = base if isinstance(base, LDict) else LDict(base or {})
        out.line, out.file = (layer.line, layer.file) if isinstance(layer, LDict) else (src.line, src.file)
        # keys removed by a layer (see prune_wires), also those a merged layer (a file with its own
        # ``extends:``) removed from its bases: their wires are still in its connections
        out.deleted = set(getattr(src, "deleted", ())) | set(getattr(layer, "deleted", ()))
        for k, v in src.items():
            out[k] = v
            out.set_origin(k, *origin(src, k))
        for k, v in layer.items():
            sub = f"{path}.{k}" if path else str(k)
            value = merge(src.get(k), v, sub, src, k, layer, k)
            if value is DELETED:
                if k not in src:
                    raise ScenarioError(f"cannot delete {sub!r}: no such key in the layers below"
                                        f"{_known(src)}", *origin(layer, k))
                del out[k]
                out.deleted.add(k)
                continue
            out.deleted.discard(k)
            out[k] = value
            out.set_origin(k, *origin(layer, k))
        return out
    if isinstance(base, dict) and layer is not None:
        raise _conflict(path, base, layer, base_node, base_key, layer_node, layer_key)
    return materialize(layer, path)


def materialize(value: Any, path: str) -> Any:
    """A layer value on its own (no base): directives inside it are errors, except ``$replace``."""
    if isinstance(value, dict):
        d = _directive(value, path)
        if d == REPLACE:
            return materialize(value[REPLACE], path)
        if d is not None:
            raise ScenarioError(f"{path}: {d} has nothing to act on (no such key in the layers below)", *origin(value))
        out = LDict()
        out.line, out.file = getattr(value, "line", 0), getattr(value, "file", None)
        for k, v in value.items():
            out[k] = materialize(v, f"{path}.{k}" if path else str(k))
            out.set_origin(k, *origin(value, k))
        return out
    if isinstance(value, list):
        out_l = LList(materialize(v, f"{path}[{i}]") for i, v in enumerate(value))
        out_l.line, out_l.file = getattr(value, "line", 0), getattr(value, "file", None)
        out_l.item_lines = [origin(value, i)[1] or out_l.line for i in range(len(value))]
        out_l.item_files = [origin(value, i)[0] or out_l.file for i in range(len(value))]
        return out_l
    return value


def _directive(value: Any, path: str) -> str | None:
    if not isinstance(value, dict) or not any(isinstance(k, str) and k.startswith("$") for k in value):
        return None
    keys = set(value)
    unknown = [k for k in keys if k not in (REPLACE, DELETE, APPEND)]
    if unknown:
        raise ScenarioError(f"{path}: unknown directive {unknown[0]!r}; directives are {REPLACE}, {DELETE}, {APPEND}", *origin(value, unknown[0]))
    if REPLACE in keys:
        if len(keys) > 1:
            raise ScenarioError(f"{path}: {REPLACE} stands alone (it replaces the whole value)", *origin(value, REPLACE))
        return REPLACE
    if APPEND in keys or (DELETE in keys and isinstance(value[DELETE], list)):
        return APPEND
    if value[DELETE] is not True:
        raise ScenarioError(f"{path}: expected {DELETE}: true (to remove this key) or {DELETE}: [items] on a list, got {value[DELETE]!r}", *origin(value, DELETE))
    if len(keys) > 1:
        raise ScenarioError(f"{path}: {DELETE}: true stands alone", *origin(value, DELETE))
    return DELETE


def _list_edit(base: Any, layer: dict, path: str, base_node: Any, base_key: Any) -> LList:
    if base is not None and not isinstance(base, list):
        raise ScenarioError(f"{path}: {APPEND}/{DELETE} edit a list, but the layers below give {_kind(base)}"
                            f" ({_where(base_node, base_key)})", *origin(layer))
    items = LList(base or [])
    items.line, items.file = getattr(base, "line", 0), getattr(base, "file", None)
    items.item_lines = [origin(base, i)[1] for i in range(len(items))] if base else []
    items.item_files = [origin(base, i)[0] for i in range(len(items))] if base else []
    for key, op in ((DELETE, _delete_item), (APPEND, _append_item)):
        if key not in layer:
            continue
        values = layer[key]
        if not isinstance(values, list):
            raise ScenarioError(f"{path}: {key} expects a list", *origin(layer, key))
        for i, v in enumerate(values):
            op(items, v, path, values, i)
    return items


def _append_item(items: LList, v: Any, path: str, values: Any, i: int) -> None:
    items.append(materialize(v, f"{path}[+{i}]"))
    f, line = origin(values, i)
    items.item_lines.append(line or 0)
    items.item_files.append(f)


def _delete_item(items: LList, v: Any, path: str, values: Any, i: int) -> None:
    if path.endswith("connections") and isinstance(v, str) and "->" in v:
        if remove_wire(items, v):
            return
    else:
        for j, it in enumerate(items):
            if it == v:
                _drop(items, j)
                return
    known = "; ".join(str(x) for x in items[:8]) or "(none)"
    raise ScenarioError(f"{path}: cannot delete {v!r}: not in the layers below (they have: {known})", *origin(values, i))


def _drop(items: LList, j: int) -> None:
    del items[j]
    del items.item_lines[j]
    del items.item_files[j]


def _wire(c: Any) -> tuple[str, list[str]] | None:
    if isinstance(c, str) and "->" in c:
        src, _, dst = c.partition("->")
        return src.strip(), [d.strip() for d in dst.split(",")]
    if isinstance(c, list) and len(c) == 2 and all(isinstance(x, str) for x in c):
        return c[0], [c[1]]
    if isinstance(c, dict) and set(c) == {"from", "to"} and isinstance(c["from"], str):
        return c["from"], list(c["to"]) if isinstance(c["to"], list) else [c["to"]]
    return None


def remove_wire(items: LList, wire: str, keep: Callable[[str], bool] | None = None) -> bool:
    """Remove the wire ``"a.y -> b.u[, c.u]"`` from a connection list (also one destination of
    a fan-out line); with ``keep``, instead drop every endpoint for which keep() is false.
    Returns whether anything was removed."""
    removed = False
    want = _wire(wire) if keep is None else None
    for j in range(len(items) - 1, -1, -1):
        w = _wire(items[j])
        if w is None:
            continue
        src, dsts = w
        if keep is not None:
            if not keep(src):
                _drop(items, j)
                removed = True
                continue
            rest = [d for d in dsts if keep(d)]
        else:
            assert want is not None
            if src != want[0] or not set(want[1]) & set(dsts):
                continue
            rest = [d for d in dsts if d not in want[1]]
        if rest == dsts:
            continue
        removed = True
        if rest:
            items[j] = f"{src} -> {', '.join(rest)}"
        else:
            _drop(items, j)
    return removed


def _conflict(path: str, base: Any, layer: Any, base_node: Any, base_key: Any, layer_node: Any, layer_key: Any) -> ScenarioError:
    f, line = origin(layer_node, layer_key) if layer_node is not None else origin(layer)
    return ScenarioError(f"type conflict at {path!r}: the layers below give {_kind(base)} ({_where(base_node, base_key)}), "
                         f"this layer {_kind(layer)}; write {{{REPLACE}: ...}} to replace it", f, line)


def _known(d: dict) -> str:
    keys = [str(k) for k in d]
    return f"; there: {', '.join(keys[:12])}" if keys else ""


def prune_wires(spec: Any) -> None:
    """Drop the wires of ``spec["connections"]`` that reach a block a layer removed
    (``{$delete: true}``); a wire to a block that never existed stays, to be reported."""
    if not isinstance(spec, dict) or not isinstance(spec.get("connections"), LList) or not isinstance(spec.get("blocks"), dict):
        return
    gone = set(getattr(spec["blocks"], "deleted", ())) - set(spec["blocks"])
    if gone:
        remove_wire(spec["connections"], "", lambda ref: ref.split(".", 1)[0] not in gone)


# -- --set as the last layer -----------------------------------------------------------------
def override_layer(key: str, value: Any, doc: dict, label: str, sections: Iterable[str]) -> LDict:
    """The layer that ``--set key=value`` stands for, given the merged document so far.

    ``time.stop=5`` sets a key of a top-level section; ``f1.ctrl.k1_bar=5`` a block parameter
    (globs in the block name: ``f*.ctrl.k1_bar``); a mapping with ``type`` at a block path
    (``f1.plant={type: fmu, ...}``) replaces that block whole (inside a subsystem instance, for
    that instance only).
    """
    head, _, rest = key.partition(".")
    blocks = doc.get("blocks") if isinstance(doc.get("blocks"), dict) else {}
    if head in sections and head not in blocks:
        if not rest:
            return _layer({head: value}, label)
        return _layer({head: _nest(rest.split("."), value)}, label)
    if not rest:
        raise ScenarioError("expected block.param (e.g. f1.ctrl.k1_bar=5) or section.key (e.g. time.stop=5)", label)
    matched = [n for n in blocks if _glob(str(n), head)]
    if not matched:
        known = ", ".join(map(str, blocks)) or "(none)"
        raise ScenarioError(f"no block matches {head!r}; blocks are: {known}", label)
    replace = isinstance(value, dict) and "type" in value
    out: dict[str, Any] = {}
    subsystems = doc.get("subsystems") if isinstance(doc.get("subsystems"), dict) else {}
    for name in matched:
        spec = blocks[name]
        if replace:
            parts = rest.split(".")
            if isinstance(spec, dict) and spec.get("type") in subsystems:
                out[name] = {"blocks": _nest_blocks(parts, {REPLACE: value})}
            else:
                raise ScenarioError(f"{name!r} is a leaf block; replace it with --set {name}=" + "'{type: ...}'", label)
        else:
            out[name] = {"params": {rest: value}}
    return _layer({"blocks": out}, label)


def replace_block_layer(name: str, value: Any, doc: dict, label: str) -> LDict:
    """``--set f1={type: ...}``: block ``f1`` replaced whole."""
    blocks = doc.get("blocks") if isinstance(doc.get("blocks"), dict) else {}
    matched = [n for n in blocks if _glob(str(n), name)]
    if not matched:
        raise ScenarioError(f"no block matches {name!r}; blocks are: {', '.join(map(str, blocks)) or '(none)'}", label)
    return _layer({"blocks": {n: {REPLACE: value} for n in matched}}, label)


def _nest(parts: list[str], value: Any) -> Any:
    out: Any = value
    for p in reversed(parts):
        out = {p: out}
    return out


def _nest_blocks(parts: list[str], value: Any) -> dict:
    """``["sub", "plant"]`` -> ``{sub: {blocks: {plant: value}}}`` (an inner block of an instance)."""
    out: Any = value
    for p in reversed(parts[1:]):
        out = {"blocks": {p: out}}
    return {parts[0]: out}


def _glob(name: str, pattern: str) -> bool:
    import fnmatch

    return fnmatch.fnmatchcase(name, pattern)


def _layer(value: Any, label: str) -> LDict:
    """A plain dict as a layer whose every value was written by ``label`` (no line)."""
    def tag(v: Any) -> Any:
        if isinstance(v, dict):
            out = LDict()
            out.file, out.line = label, 0
            for k, x in v.items():
                out[k] = tag(x)
                out.set_origin(k, label, 0)
            return out
        if isinstance(v, list):
            lst = LList(tag(x) for x in v)
            lst.file, lst.line = label, 0
            lst.item_lines, lst.item_files = [0] * len(lst), [label] * len(lst)
            return lst
        return v
    return tag(value)


# -- printing the merged scenario --------------------------------------------------------------
def format_resolved(doc: Any, with_origins: bool = True) -> str:
    """The merged scenario as YAML; with ``with_origins`` each line ends in ``# file:line``."""
    lines: list[str] = []
    _emit(doc, 0, lines, with_origins)
    width = max((len(t) for t, _ in lines), default=0)
    width = min(width, 78)
    return "\n".join(f"{t:<{width}}  # {o}" if (o and with_origins) else t for t, o in lines) + "\n"


def _where_short(f: str | None, line: int | None) -> str:
    if not f:
        return ""
    name = f if f.startswith("--set") or f.startswith("<") else Path(f).name
    return f"{name}:{line}" if line else name


def _flow(v: Any) -> str:
    """``v`` in YAML flow style, as ``yaml.safe_dump`` writes it (``_flow_yaml``); the plain
    scalars and flat lists of them that make up most of a scenario without the emitter, which
    costs ~30 us a value (``tests/scenario/test_layering.py`` checks the two agree)."""
    fast = _flow_fast(v)
    return fast if fast is not None else _flow_yaml(v)


_YAML_STR = "tag:yaml.org,2002:str"
_resolver = yaml.resolver.Resolver()


#: strings the emitter writes plain (and YAML reads back as strings, ``_resolver``): in a flow list
#: (no flow indicators such as ","), and as a value of its own (spaces between words, "->", ",")
_PLAIN_IN_LIST = re.compile(r"[A-Za-z_][A-Za-z0-9_./*-]{0,200}")
_PLAIN_VALUE = re.compile(r"[A-Za-z_](?:[A-Za-z0-9_./*>,-]| (?! )){0,200}(?<! )")


def _flow_fast(v: Any, in_list: bool = False) -> str | None:
    """What ``yaml.safe_dump`` writes for a bool, None, int, finite float, a string of the plain
    forms above that YAML reads back as a string, or a flat list of those; None for anything else."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v != v or v in (float("inf"), float("-inf")):
            return None
        text = repr(v).lower()  # yaml's SafeRepresenter.represent_float
        return text.replace("e", ".0e", 1) if "." not in text and "e" in text else text
    if isinstance(v, str):
        plain = _PLAIN_IN_LIST if in_list else _PLAIN_VALUE
        if plain.fullmatch(v) and _resolver.resolve(yaml.ScalarNode, v, (True, False)) == _YAML_STR:
            return v
        return None
    if isinstance(v, list) and v:
        items = [_flow_fast(x, True) if not isinstance(x, (list, dict)) else None for x in v]
        return None if None in items else "[" + ", ".join(items) + "]"  # type: ignore[arg-type]
    return None


def _flow_yaml(v: Any) -> str:
    text = yaml.safe_dump(_plain(v), default_flow_style=True, width=10_000, sort_keys=False).strip()
    return text[:-4].strip() if text.endswith("\n...") or text.endswith(" ...") else text.removesuffix("...").strip()


def _emit(node: Any, indent: int, lines: list[tuple[str, str]], with_origins: bool) -> None:
    pad = "  " * indent
    if isinstance(node, dict):
        for k, v in node.items():
            where = _where_short(*origin(node, k))
            key = _flow(k)
            if isinstance(v, dict) and v and not _short_flow(v):
                lines.append((f"{pad}{key}:", where))
                _emit(v, indent + 1, lines, with_origins)
            elif isinstance(v, list) and v and not _short_flow(v):
                lines.append((f"{pad}{key}:", where))
                for i, item in enumerate(v):
                    iw = _where_short(*origin(v, i))
                    if isinstance(item, dict) and item and not _short_flow(item):
                        lines.append((f"{pad}  -", iw))
                        _emit(item, indent + 2, lines, with_origins)
                    else:
                        lines.append((f"{pad}  - {_flow(item)}", iw))
            else:
                lines.append((f"{pad}{key}: {_flow(v)}", where))


def _short_flow(v: Any) -> bool:
    if isinstance(v, list):  # (strings written flow are never shorter than they are: no emitter needed for long ones)
        if not all(not isinstance(x, (dict, list)) for x in v):
            return False
        return sum(len(x) for x in v if isinstance(x, str)) + 2 * len(v) <= 60 and len(_flow(v)) <= 60
    if isinstance(v, dict):
        return False
    return True


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj

