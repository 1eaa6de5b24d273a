"""SSP 1.0 (System Structure and Parameterization) import and export.

``import_ssp(SYSTEM.ssp, scenario.yaml)`` writes a scenario (and the archive's FMUs beside it);
``load(SYSTEM.ssp)`` does the same into the cache and loads it with the scenario loader (what
``quadform run SYSTEM.ssp`` runs); ``export_ssp(scenario, SYSTEM.ssp)`` writes an archive of a
scenario made of FMUs (``quadform.ssp.writer``). XML is read and written with lxml, checked
against the SSP 1.0 schemas that fmpy ships (``fmpy/ssp/schema``): fmpy's own ``fmpy.ssp.ssd``
model keeps no source lines and skips what it does not know, so it cannot locate an unsupported
element; ``pyssp-standard`` (alpha, pint + xmlschema) adds dependencies for what lxml does here.
"""
from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Iterable

import yaml

__all__ = ["import_ssp", "load", "export_ssp", "is_ssp"]


def is_ssp(source: Any) -> bool:
    """Whether ``source`` names an ``.ssp`` file (by its suffix)."""
    return isinstance(source, (str, Path)) and str(source).lower().endswith(".ssp")


def to_doc(ssp: str | Path, out: Path) -> dict:
    """The scenario document of ``ssp``, its FMUs extracted to ``<out stem>_fmus/`` beside ``out``."""
    from .reader import Importer

    return Importer(ssp, out.parent / f"{out.stem}_fmus", out.parent).doc()


def dump(doc: dict, ssp: str | Path) -> str:
    head = f"# imported from {Path(ssp).name} by quadform ssp import; FMUs in the folder beside this file\n"
    return head + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def import_ssp(ssp: str | Path, out: str | Path) -> Path:
    """Write the scenario of ``ssp`` to ``out`` (FMUs beside it); returns ``out``."""
    from ..outputs import write_text

    out = Path(out)
    doc = to_doc(ssp, out)
    write_text(out, dump(doc, ssp), "the scenario")
    return out


def load(ssp: str | Path, overrides: Iterable[str] = ()) -> Any:
    """Import ``ssp`` into the cache (``$QUADFORM_CACHE/ssp/<hash>/``) and load it as a Scenario."""
    from ..compiled import cache_dir
    from ..scenario import load_scenario
    from .archive import Archive

    Archive(ssp)  # a clear error for a missing file or a malformed archive first
    digest = hashlib.sha256(Path(ssp).read_bytes()).hexdigest()[:16]
    out = cache_dir() / "ssp" / digest / f"{Path(ssp).stem}.yaml"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(dump(to_doc(ssp, out), ssp))
    return load_scenario(out, overrides)


def export_ssp(scenario: str | Path, out: str | Path, overrides: Iterable[str] = ()) -> Path:
    """Write an SSP archive of ``scenario`` (all of whose blocks are FMUs) to ``out``."""
    from .writer import export

    return export(scenario, out, overrides)
