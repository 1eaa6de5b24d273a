"""``quadform fmu export``: one compiled block of a scenario as a native FMU (no Python where it runs).

The block's kernel functions are compiled by numba as C-callable functions (``native.py``), emitted
as one position-independent object by llvmlite, and linked with a generated ``model.c``
(``cmodel.py``: the variable table and the calls) and the C FMI wrappers of ``fmus/common``
(``fmi2.c`` / ``fmi3.c``, ``instance.c``; ``native_rt.c`` answers the object's references to
CPython and numba's runtime). ``modelDescription.xml`` is written from the library's own table,
as for the quadrotor FMU. One file offers Model Exchange and Co-Simulation (fixed-step RK4 inside
doStep, sub-steps of at most ``cs_step``, default the scenario's ``time.step``).

What the FMU holds: the kernel's float parameters (fixed), the initial states as parameters
``x0.<state>`` (the block's state after the scenario's initialisation at t0, so blocks that
initialise from their inputs start where the native run starts), the inputs (start values: the
scenario's inputs at t0), outputs, states and derivatives. Zero-crossing functions are not
exported: a kernel status (e.g. outside the block's domain) fails the FMI call (fmi2Error).

``--block SUB`` (a subsystem instance) and ``--block .`` (the whole scenario) export many blocks as
one FMU through a composite kernel (``composite.py``, ``export_composite``).
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import QuadformError
from .. import build as fb
from .cmodel import build_table, fmi_unit, identifier, model_c
from .composite import WHOLE, failure_messages, find_diagram, initial_point, initialized, plan
from .md3 import description3
from .native import compile_kernel, params_layout

#: files of fmus/common linked into every exported FMU (besides fmi<N>.c)
COMMON = ("model_api.h", "instance.h", "instance.c", "native_rt.c")
#: linker flags: every symbol must resolve (libm and libc only)
LDFLAGS = ("-Wl,-z,defs",)


class ExportError(QuadformError):
    """A block that cannot be exported, or an export that failed (exit 2)."""


def _describe(block: Any, path: str) -> str:
    return f"block {path!r} ({getattr(block, 'type_name', '') or type(block).__name__})"


def exportable(block: Any, path: str) -> Any:
    """The block's kernel, or ExportError saying why ``block`` cannot be exported."""
    where = _describe(block, path)
    if type(block).__module__.startswith("quadform.fmu"):
        raise ExportError(f"{where} is an FMU already: use its .fmu file")
    k = block.kernel()
    if k is None:
        raise ExportError(f"{where} has no kernel (it runs as Python only); only blocks with a kernel "
                          "(quadform.kernel.Kernel) can be exported")
    if block.is_discrete or k.update is not None or k.do_step is not None:
        raise ExportError(f"{where} is sampled or co-simulated (update/do_step kernel); only continuous-time "
                          "kernels (output, derivatives) can be exported")
    if k.output is None:
        raise ExportError(f"{where} has a kernel without an output function")
    if block.n_states and not k.fused and k.derivatives is None:
        raise ExportError(f"{where} has states but its kernel has no derivatives")
    return k


def _initial_point(sc: Any, path: str) -> tuple[np.ndarray, list[np.ndarray]]:
    """The block's state and inputs after the scenario's initialisation at t0."""
    sim, X = initialized(sc)
    slot = next(s for s in sim.slots if s.path == path)
    x0 = np.array(X[slot.xs], dtype=float) if slot.kind == "continuous" else np.zeros(0)
    return x0, [np.array(u, dtype=float) for u in slot.u]


def _token(*parts: bytes) -> str:
    return "{" + str(uuid.UUID(hashlib.sha256(b"\0".join(parts)).hexdigest()[:32])) + "}"


def _fix_description(xml: str, kind: str) -> str:
    """Infinite start values as XML Schema doubles (INF, -INF); no empty lists (FMI 2); only the
    interfaces of ``kind``."""
    xml = re.sub(r'="(-?)inf"', lambda m: f'="{m.group(1)}INF"', xml).replace('="nan"', '="NaN"')
    xml = re.sub(r"\n\s*<(SourceFiles|Outputs|Derivatives|InitialUnknowns)>\s*</\1>", "", xml)
    for tag, keep in (("ModelExchange", "me"), ("CoSimulation", "cs")):
        if kind not in (keep, "both"):
            xml = re.sub(rf"\n\s*<{tag}\b[^>]*?(/>|>.*?</{tag}>)", "", xml, flags=re.S)
    return xml


def export_block(scenario: Any, path: str, out: Path, fmi: int = 2, cs_step: float | None = None,
                 kind: str = "both") -> Path:
    """Export block ``path`` of the loaded ``scenario`` as an FMI ``fmi`` FMU at ``out``; returns ``out``.

    ``kind``: the interfaces the FMU declares (``me``, ``cs`` or ``both``)."""
    if kind not in ("me", "cs", "both"):
        raise ExportError(f"--kind must be me, cs or both, got {kind!r}")
    if fmi not in (2, 3):
        raise ExportError(f"--fmi must be 2 or 3, got {fmi!r}")
    blocks = dict(scenario.built.blocks)
    if path not in blocks and (path == WHOLE or find_diagram(scenario.diagram, path) is not None):
        return export_composite(scenario, path, out, fmi, cs_step, kind)
    if path not in blocks:
        near = [p for p in blocks if p.split(".")[-1] == path.split(".")[-1]] or list(blocks)[:8]
        subs = [n for n, e in scenario.diagram.elements.items() if not hasattr(e, "kernel")]
        also = f"; subsystems: {', '.join(subs)}" if subs else ""
        raise ExportError(f"{scenario.file}: no block {path!r} (nor a subsystem); blocks are e.g. {', '.join(near)}{also}; "
                          "'.' is the whole scenario")
    block = blocks[path]
    where = _describe(block, path)
    kernel = exportable(block, path)
    layout = params_layout(kernel.params, where)
    x0, u0 = _initial_point(scenario, path)
    step = float(cs_step if cs_step is not None else scenario.options.dt)
    table = build_table(block, layout, x0, u0, step)
    native = compile_kernel(block, kernel, layout, where)
    name = identifier(out.stem)
    token = _token(native.object_code, repr([(v.name, v.start) for v in table.vars]).encode(), str(fmi).encode())
    text = (f"{where} of scenario {scenario.name}, exported by quadform fmu export (native code, no Python); "
            f"Co-Simulation: RK4 with steps of at most cs_step")
    if block.n_indicators:
        text += "; its zero-crossing functions are not exported (a kernel status fails the call instead)"
    source = model_c(table, layout, native.entries, kernel.fused, name, token, text, path, block)
    return _link(out, fmi, kind, name, source, native, table, where)


def _link(out: Path, fmi: int, kind: str, name: str, source: str, native: Any, table: Any, where: str) -> Path:
    """Compile ``model.c`` with the FMI wrappers and the kernel object, and zip the FMU at ``out``."""
    cc = fb.find_compiler()
    plat, ext = fb._platform_dir(fmi)
    with tempfile.TemporaryDirectory(prefix="quadform-export-") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        files = [*COMMON, f"fmi{fmi}.c"]
        for f in files:
            shutil.copyfile(fb.FMUS_DIR / "common" / f, src / f)
        (src / "model.c").write_text(source, encoding="utf-8")
        (src / "kernel.o").write_bytes(native.object_code)
        lib = Path(tmp) / f"{name}{ext}"
        cmd = [cc, *fb.CFLAGS, f"-I{src}", f"-I{fb.fmi_headers()}", *[str(src / f) for f in [*files, "model.c"] if f.endswith(".c")],
               str(src / "kernel.o"), "-o", str(lib), *LDFLAGS, "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            missing = sorted(set(re.findall(r"undefined reference to `([^']+)'", proc.stderr)))
            if missing:
                raise ExportError(f"{where}: its native kernel needs {', '.join(missing)}, which an exported FMU "
                                  "does not provide (fmus/common/native_rt.c)")
            first = next((ln for ln in proc.stderr.splitlines() if "error" in ln), proc.stderr.strip()[:200])
            raise ExportError(f"{where}: linking the FMU failed: {first}")
        mt = fb.read_model_table(lib)
        raw = fb.model_description(mt, 2, []) if fmi == 2 else description3(mt, table)
        xml = _fix_description(raw, kind).replace(fb.GENERATION_TOOL, "quadform fmu export")
        entries = {"modelDescription.xml": xml.encode(), f"binaries/{plat}/{name}{ext}": lib.read_bytes(),
                   "documentation/model.c": source.encode()}
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            fb._zip(out, entries)
        except OSError as e:  # the disk filled up, the folder went away: exit 1, as other writes
            from ...outputs import WriteError

            out.with_name(f".{out.name}.{os.getpid()}.tmp").unlink(missing_ok=True)  # fb._zip's partial file

            raise WriteError(f"cannot write {out}: {e.strerror or e}") from None
    return out


def export_composite(scenario: Any, path: str, out: Path, fmi: int = 2, cs_step: float | None = None,
                     kind: str = "both") -> Path:
    """Export subsystem ``path`` (``.``: the whole scenario) as one FMU: its inner kernels in evaluation
    order (``composite.py``), its declared inputs and outputs (the whole scenario: every block output)."""
    what = "the whole scenario" if path == WHOLE else f"subsystem {path!r}"

    def check(block: Any, inner: str) -> Any:
        try:
            return exportable(block, inner)
        except ExportError as e:
            raise ExportError(f"cannot export {what}: {e}") from None

    pl = plan(scenario, path, check)
    where = f"{what} ({pl.block.type_name})"
    layout = params_layout(pl.kernel.params, where)
    x0, u0 = initial_point(scenario, pl)
    step = float(cs_step if cs_step is not None else scenario.options.dt)
    table = build_table(pl.block, layout, x0, u0, step)
    for v in table.vars:  # the parameters by their inner paths (ctrl.k1_bar), with the inner Param's unit and doc
        if v.causality == "parameter" and v.name in pl.param_names:
            v.name, unit, doc = pl.param_names[v.name]
            v.unit, v.description = fmi_unit(unit), doc or v.description
    table.groups = [(table.vars[first].name if not shape else g, first, shape) for g, first, shape in table.groups]
    native = compile_kernel(pl.ident, pl.kernel, layout, where)
    name = identifier(out.stem)
    token = _token(native.object_code, repr([(v.name, v.start) for v in table.vars]).encode(), str(fmi).encode())
    text = (f"{what} of scenario {scenario.name} ({len(pl.members)} blocks: {', '.join(p for p, _ in pl.members)}), "
            "exported by quadform fmu export (native code, no Python); Co-Simulation: RK4 with steps of at most cs_step")
    if pl.block.n_indicators:
        text += "; zero-crossing functions of inner blocks are not exported (a kernel status fails the call instead)"
    source = failure_messages(model_c(table, layout, native.entries, True, name, token, text, path, pl.ident),
                              pl.members, what)
    return _link(out, fmi, kind, name, source, native, table, where)


def port_map(block: Any, fmi: int = 2) -> dict:
    """The ``port_map`` of an ``fmu`` block that runs the FMI ``fmi`` export of ``block`` with the
    block's own ports (FMI 3: each port is one variable, an array for a vector port)."""
    def names(q: Any) -> Any:
        if q.shape == () or fmi == 3:
            return q.name
        return [f"{q.name}[{','.join(map(str, ix))}]" for ix in np.ndindex(*q.shape)]

    return {"inputs": {q.name: names(q) for q in block.inputs}, "outputs": {q.name: names(q) for q in block.outputs}}


def undefined_symbols(library: Path) -> list[str]:
    """Undefined dynamic symbols of a shared library (``nm -D --undefined-only``)."""
    nm = shutil.which("nm")
    if nm is None:
        raise QuadformError("nm not found (binutils)")
    proc = subprocess.run([nm, "-D", "--undefined-only", str(library)], capture_output=True, text=True, check=True)
    return [ln.split()[-1] for ln in proc.stdout.splitlines() if ln.strip()]


__all__ = ["ExportError", "export_block", "export_composite", "exportable", "port_map", "undefined_symbols"]
