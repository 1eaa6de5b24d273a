"""Scenario sections: the top-level keys that domain packages add (group ``quadform.sections``).

Every registered Section (protocol in ``quadform.plugins``) takes part in every scenario: it is
loaded with the scenario's value of its key (None when absent), its ``meta`` joins the run's
metadata and its ``summarize`` the run summary; ``quadform run`` and sweeps use the other hooks.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Collection

from . import plugins


def registered() -> dict[str, Any]:
    """Every registered Section by its ``key`` (sorted), each checked to have ``key`` and ``load``."""
    out: dict[str, Any] = {}
    names: dict[str, str] = {}
    for name, obj in plugins.load_all(plugins.SECTIONS).items():
        key = getattr(obj, "key", None)
        if not isinstance(key, str) or not key or not callable(getattr(obj, "load", None)):
            raise plugins.PluginError(f"section {name!r} is not a Section: it needs 'key' (a string) and "
                                      f"'load(value, loc, built)'; got {obj!r}")
        if key in out:
            raise plugins.PluginError(f"sections {names[key]!r} and {name!r} both claim the top-level key {key!r}")
        out[key], names[key] = obj, name
    return dict(sorted(out.items()))


def with_hook(hook: str) -> list[Any]:
    """The registered sections that define ``hook`` (a method or attribute name), by key."""
    return [s for s in registered().values() if getattr(s, hook, None) is not None]


@dataclass
class SectionLoc:
    """The ``Loc`` a section loads with: errors at a line of the scenario, by default its key's."""

    ctx: Any  # the scenario loader's context: ``file`` and ``err(message, node, key)``
    doc: Any  # the scenario document (a mapping that knows the lines of its keys)
    key: str

    @property
    def file(self) -> str:
        return self.ctx.file

    def err(self, message: str, node: Any = None, key: Any = None) -> Exception:
        if node is None:
            return self.ctx.err(message, self.doc, self.key if self.key in self.doc else None)
        return self.ctx.err(message, node, key)

    def number(self, value: Any, node: Any = None, key: Any = None, what: str = "", positive: bool = False) -> float:
        from .formats import number  # the one number check of scenario files

        if node is None:
            node, key = self.doc, self.key
        return number(value, what or self.key, lambda m: self.ctx.err(m, node, key), positive=positive)


def load_all(doc: Any, ctx: Any, built: Any, reserved: Collection[str]) -> dict[str, Any]:
    """Each registered section's loaded value, by key; ``reserved``: the engine's own keys."""
    secs = registered()
    for key in secs:
        if key in reserved:
            raise plugins.PluginError(f"a registered section claims the engine's top-level key {key!r}")
    return {key: sec.load(doc.get(key), SectionLoc(ctx, doc, key), built) for key, sec in secs.items()}


def meta(loaded: dict[str, Any]) -> dict[str, Any]:
    """The metadata entries of the sections (``Section.meta``), merged in key order."""
    out: dict[str, Any] = {}
    for key, sec in registered().items():
        if key in loaded and callable(getattr(sec, "meta", None)):
            out.update(sec.meta(loaded[key]))
    return out


def summarize(loaded: dict[str, Any], result: Any, scenario: Any) -> dict[str, Any]:
    """The summary entries of the sections (``Section.summarize``), merged in key order."""
    out: dict[str, Any] = {}
    for key, sec in registered().items():
        if key in loaded and callable(getattr(sec, "summarize", None)):
            out.update(sec.summarize(loaded[key], result, scenario))
    return out
