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


def copy_scenario(name: str, dest: Path) -> Path:
    """Copy the shipped scenario ``name`` to ``dest`` (a folder or a file name) for editing.

    The copy keeps its ``extends:``/``use:`` lines: a bare name there that is not a file next
    to the copy is found among the shipped scenarios, so the copy runs as it is.
    """
    from .errors import QuadformError

    src = find_scenario(name)
    if src is None:
        known = ", ".join(s.name for s in list_scenarios()) or "(none)"
        raise QuadformError(f"no shipped scenario {name!r}; shipped: {known}")
    target = dest / src.name if dest.is_dir() else dest
    if target.exists():
        raise QuadformError(f"{target} exists; not overwritten")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(src.read_bytes())
    except OSError as e:
        raise QuadformError(f"cannot write {target}: {e.strerror or e}") from None
    return target
