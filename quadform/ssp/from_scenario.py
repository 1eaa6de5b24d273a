"""A scenario as a scenario of native FMUs: every block exported with ``quadform fmu export``.

``fmu_scenario(sc, out_dir)`` exports each leaf block of the loaded scenario ``sc`` (subsystems
flattened: ``f1.ctrl`` -> ``f1_ctrl.fmu``, one file offering ME and CS) and writes
``out_dir/<name>_fmus.yaml``: one ``fmu`` block per exported block with the block's own ports
(``quadform.fmu.export.port_map``), wired as the original's flattened connections, with its
``time``, ``solver`` and ``log``. ``quadform ssp export`` turns that file into an SSP.
The exported FMUs hold the blocks' parameters and initial states as start values, so the
scenario sets no ``parameters``. A block that is an FMU already (``paper_iv_a_fmu``'s airframe)
is kept: its file copied, its ``port_map`` and ``parameters`` as they were. A block that cannot
be exported (no kernel, sampled) is an ExportError naming it: nothing is left out silently.

    quadform ssp from-scenario SCENARIO -o DIR [--kind me|cs] [--set K=V ...]
"""
from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import yaml

from ..fmu.export import export_block, exportable, port_map


def flat(path: str) -> str:
    """The block name of ``path`` in the flat scenario (``f1.ctrl`` -> ``f1_ctrl``)."""
    return path.replace(".", "_")


def fmu_scenario(sc: Any, out_dir: Path, kind: str = "me", fmi: int = 2, reuse: bool = False) -> Path:
    """Export every block of ``sc`` into ``out_dir`` and write the all-FMU scenario; returns its path.

    ``kind``: the interface the scenario's ``fmu`` blocks use (each FMU offers both; the file is
    ``<name>_fmus.yaml``, ``<name>_fmus_cs.yaml`` for ``cs``); ``reuse``: keep the FMUs already in
    ``out_dir`` (exported from the same scenario, e.g. for the other kind)."""
    out_dir = Path(out_dir)
    blocks = dict(sc.built.blocks)
    for path, block in blocks.items():  # refuse before spending time on exports
        if not _is_fmu(block):
            exportable(block, path)
    spec: dict[str, Any] = {}
    out_dir.mkdir(parents=True, exist_ok=True)
    for path, block in blocks.items():
        fmu = out_dir / f"{flat(path)}.fmu"
        params: dict[str, Any] = {"path": fmu.name, "kind": kind}
        if _is_fmu(block):
            shutil.copyfile(block.fmu_file.path, fmu)
            params["port_map"] = _plain(block.p.port_map)
            if block.p.parameters:
                params["parameters"] = _plain(block.p.parameters)
        else:
            if not (reuse and fmu.is_file()):
                export_block(sc, path, fmu, fmi=fmi)
            params["port_map"] = port_map(block, fmi)
        spec[flat(path)] = {"type": "fmu", "params": params}
    cons = []
    for dst, src in sc.built.drivers.items():
        (sb, _, sp), (db, _, dp) = src.rpartition("."), dst.rpartition(".")
        cons.append(f"{flat(sb)}.{sp} -> {flat(db)}.{dp}")
    doc: dict[str, Any] = {"name": f"{sc.name}_fmus",
                           "description": f"{sc.name} with every block as its native FMU (quadform.ssp.from_scenario)",
                           "time": {"start": float(sc.options.t_start), "stop": float(sc.options.t_stop),
                                    "step": float(sc.options.dt)}}
    for key in ("solver", "log"):
        if key in sc.doc:
            doc[key] = _plain(sc.doc[key])
    doc["blocks"] = spec
    doc["connections"] = cons
    out = out_dir / f"{sc.name}_fmus{'_cs' if kind == 'cs' else ''}.yaml"
    out.write_text(yaml.safe_dump(doc, sort_keys=False, width=200), encoding="utf-8")
    return out


def _is_fmu(block: Any) -> bool:
    return type(block).__module__.startswith("quadform.fmu")


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v
