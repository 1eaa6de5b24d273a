"""Scenarios that installed packages ship (entry point group ``quadform.scenarios``).

A package registers a Python package whose data files are scenario YAML files::

    [project.entry-points."quadform.scenarios"]
    paper = "quadform_blocks.scenarios"

so that ``quadform run paper_iv_a`` (a name, not a path) finds ``paper_iv_a.yaml`` from any
folder, ``extends: paper_iv_a`` works in a user's own file, and ``quadform scenarios`` lists
them and copies one out for editing.
"""
from __future__ import annotations

import importlib.resources
from dataclasses import dataclass
from pathlib import Path

from . import plugins


@dataclass(frozen=True)
class Shipped:
    """One shipped scenario file."""

    name: str  # file stem, e.g. "paper_iv_a"
    path: Path
    library: str  # entry point name, e.g. "paper"
    description: str  # the file's ``description:`` (first line), or ""


def scenario_dirs() -> dict[str, Path]:
    """Folder of each registered scenario library, by entry point name."""
    out = {}
    for name, ref in plugins.names(plugins.SCENARIOS).items():
        try:
            module = plugins.import_target(ref.target, f"scenario library {name!r}")
            out[name] = Path(str(importlib.resources.files(module)))
        except (plugins.PluginError, TypeError):
            continue  # a broken library must not hide the others; `quadform scenarios` says why
    return out


def list_scenarios() -> list[Shipped]:
    """Every shipped scenario (and sweep) file, sorted by name."""
    import yaml

    out = []
    for lib, folder in scenario_dirs().items():
        for path in sorted(folder.glob("*.yaml")):
            try:
                doc = yaml.safe_load(path.read_text(encoding="utf-8"))
            except (OSError, yaml.YAMLError):
                doc = None
            desc = doc.get("description", "") if isinstance(doc, dict) else ""
            out.append(Shipped(path.stem, path, lib, str(desc).strip().splitlines()[0] if desc else ""))
    return sorted(out, key=lambda s: s.name)


def find_scenario(name: str) -> Path | None:
    """The shipped file for ``name`` (``paper_iv_a`` or ``paper_iv_a.yaml``), or None."""
    if not name or "/" in name or "\\" in name:
        return None
    stem = name[:-5] if name.endswith(".yaml") else name
    for folder in scenario_dirs().values():
        path = folder / f"{stem}.yaml"
        if path.is_file():
            return path
    return None
