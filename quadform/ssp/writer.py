"""SSP export: a scenario whose blocks are all FMUs as an SSP 1.0 archive.

``SystemStructure.ssd`` (one top system: a component per FMU block, a connector per FMU variable
of its ports, a connection per entry of each wired port; an ``ssp_linear`` block between two
FMUs becomes that connection's ``LinearTransformation``), ``resources/parameters.ssv`` (every
block's ``parameters``, bound at the top system as ``component.variable``) and the FMUs under
``resources/``. What SSP 1.0 cannot say -- the engine step, solver and logging, each block's port
map and CS communication step (``step`` or ``sample_time``) -- goes into ``ssc:Annotation type="org.quadform"``, which other tools ignore
and ``quadform ssp import`` reads back, so that import(export(x)) runs as x does, bit for bit.
Subsystems are flattened (element names ``f1_plant`` for ``f1.plant``).
"""
from __future__ import annotations

import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Iterable

import numpy as np
from lxml import etree

from ..errors import QuadformError, ScenarioError
from .archive import ANNOTATION, NS, QF_NS, SSD, qname, schema
from .blocks import Linear

_SSC, _SSD, _SSV = (f"{{{NS[k]}}}" for k in ("ssc", "ssd", "ssv"))
PARAMS = "resources/parameters.ssv"


def _type_tag(v: Any) -> str:
    t = v.type
    if t in ("Real", "Float64", "Float32"):
        return "Real"
    if t.startswith(("Int", "UInt")) or t == "Integer":
        return "Integer"
    return t  # Boolean, String, Enumeration


def _annotate(parent: Any, tag: str, data: dict) -> None:
    anns = etree.SubElement(parent, tag)
    a = etree.SubElement(anns, f"{_SSC}Annotation", type=ANNOTATION)
    etree.SubElement(a, f"{{{QF_NS}}}data").text = json.dumps(data)


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    return v


def _not_exportable(sc: Any, path: str, block: Any, why: str) -> ScenarioError:
    from ..yamlio import origin

    top = path.split(".")[0]
    blocks = sc.doc.get("blocks") or {}
    f, line = origin(blocks, top) if top in blocks else (None, None)
    label = getattr(block, "type_label", None) or block.type_name or type(block).__name__
    return ScenarioError(f"block {path!r} ({label}) cannot be exported to SSP: {why}", f or sc.file, line)


def export(scenario: str | Path, out: str | Path, overrides: Iterable[str] = ()) -> Path:
    """Write the SSP archive of ``scenario`` to ``out`` (see the module docstring)."""
    from ..fmu.block import FmuBlock
    from ..outputs import check_file
    from ..scenario import load_scenario

    sc = load_scenario(scenario, overrides)
    check_file(out, "-o")
    fmus: dict[str, Any] = {}
    linears: dict[str, Any] = {}
    for path, b in sc.built.blocks:
        if isinstance(b, FmuBlock):
            fmus[path] = b
        elif isinstance(b, Linear):
            linears[path] = b
        elif isinstance(getattr(b, "inner", None), FmuBlock):
            raise _not_exportable(sc, path, b, "a sampled FMU (sample_time) has no SSP 1.0 form; drop its sample_time "
                                               "(a Co-Simulation FMU's 'step' sets its communication step)")
        else:
            raise _not_exportable(sc, path, b, "it is not an FMU (SSP export takes scenarios whose blocks are all "
                                               "'type: fmu', with ssp_linear blocks between them)")
    for path, b in fmus.items():
        for s in b._in_specs + b._out_specs:
            if any(v.dimensions for v in s.variables):
                raise _not_exportable(sc, path, b, f"port {s.name!r} is an FMI 3 array; SSP 1.0 connectors are scalars")
    from ..fmu.loader import port_name

    taken: set[str] = set()
    names = {}
    for path in [*fmus, *linears]:  # element names: f1.plant -> f1_plant, kept unique
        names[path] = port_name(path, taken)
        taken.add(names[path])
    resources: dict[Path, str] = {}
    root = etree.Element(f"{_SSD}SystemStructureDescription", nsmap={"ssd": NS["ssd"], "ssc": NS["ssc"], "qf": QF_NS},
                         version="1.0", name=sc.name, generationTool="quadform")
    system = etree.SubElement(root, f"{_SSD}System", name=sc.name)
    params: list[tuple[str, Any, Any]] = []
    elements = etree.SubElement(system, f"{_SSD}Elements")
    for path, b in fmus.items():
        fpath = Path(b.fmu_file.path).resolve()
        if fpath not in resources:
            res = f"resources/{fpath.stem}.fmu"
            k = 2
            while res in resources.values():
                res, k = f"resources/{fpath.stem}_{k}.fmu", k + 1
            resources[fpath] = res
        comp = etree.SubElement(elements, f"{_SSD}Component", name=names[path], type="application/x-fmu-sharedlibrary",
                                source=resources[fpath], implementation="ModelExchange" if b.kind == "me" else "CoSimulation")
        conns = etree.SubElement(comp, f"{_SSD}Connectors")
        port_map: dict[str, dict] = {"inputs": {}, "outputs": {}}
        for section, specs, kind in (("inputs", b._in_specs, "input"), ("outputs", b._out_specs, "output")):
            for s in specs:
                vs = [v.name for v in s.variables]
                port_map[section][s.name] = vs if s.shape != () else vs[0]
                for v in s.variables:
                    c = etree.SubElement(conns, f"{_SSD}Connector", name=v.name, kind=kind)
                    tag = _type_tag(v)
                    t = etree.SubElement(c, f"{_SSC}{tag}")
                    if tag == "Real" and (v.unit or getattr(v.declaredType, "unit", None)):
                        t.set("unit", v.unit or v.declaredType.unit)
                    if tag == "Enumeration":
                        t.set("name", v.declaredType.name)
        if not len(conns):
            comp.remove(conns)
        ann: dict[str, Any] = {"port_map": port_map}
        if b.kind == "cs" and b.sample_time is not None:  # its 'step', or a sample_time (the same for CS)
            ann["step"] = b.sample_time
        _annotate(comp, f"{_SSD}Annotations", ann)
        variables = {v.name: v for v in b.fmu_file.md.modelVariables}
        for var, value in (b.p.parameters or {}).items():
            params.append((f"{names[path]}.{var}", variables.get(str(var)), value))
    if params:
        pb = etree.Element(f"{_SSD}ParameterBindings")
        etree.SubElement(pb, f"{_SSD}ParameterBinding", source=PARAMS)
        system.insert(0, pb)
    _connections(sc, system, fmus, linears, names)
    de = etree.SubElement(root, f"{_SSD}DefaultExperiment", startTime=repr(float(sc.options.t_start)),
                          stopTime=repr(float(sc.options.t_stop)))
    del de
    extra: dict[str, Any] = {"time": {"step": sc.options.dt}}
    for key in ("solver", "log"):
        if key in sc.doc:
            extra[key] = _plain(sc.doc[key])
    _annotate(root, f"{_SSD}Annotations", extra)
    _check(root, "ssd")
    files = {SSD: etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)}
    if params:
        files[PARAMS] = _ssv(sc, params)
    _write(Path(out), files, resources)
    return Path(out)


def _connections(sc: Any, system: Any, fmus: dict, linears: dict, names: dict) -> None:
    drivers = sc.built.drivers
    cons = etree.SubElement(system, f"{_SSD}Connections")

    def split(ref: str) -> tuple[str, str]:
        blk, _, port = ref.rpartition(".")
        return blk, port

    def spec(b: Any, port: str, outputs: bool) -> Any:
        return next(s for s in (b._out_specs if outputs else b._in_specs) if s.name == port)

    for dst, src in drivers.items():
        dblk, dport = split(dst)
        if dblk in linears:
            continue
        sblk, sport = split(src)
        lt = None
        if sblk in linears:
            lin = linears[sblk]
            up = drivers.get(f"{sblk}.u")
            ublk, uport = split(up)
            if ublk not in fmus:
                raise _not_exportable(sc, sblk, lin, "an ssp_linear block is exported as a connection transformation "
                                                     "between two FMUs, and its input is not an FMU output")
            lt = (lin._P[0], lin._P[1], sblk)
            sblk, sport = ublk, uport
        svars = spec(fmus[sblk], sport, True).variables
        dvars = spec(fmus[dblk], dport, False).variables
        for i, (sv, dv) in enumerate(zip(svars, dvars)):
            c = etree.SubElement(cons, f"{_SSD}Connection", startElement=names[sblk], startConnector=sv.name,
                                 endElement=names[dblk], endConnector=dv.name)
            if lt is not None:
                c.set("suppressUnitConversion", "true")
                etree.SubElement(c, f"{_SSC}LinearTransformation", factor=repr(float(lt[0][i])), offset=repr(float(lt[1][i])))
                _annotate(c, f"{_SSD}Annotations", {"block": names[lt[2]]})
            elif (sv.unit or "") != (dv.unit or ""):
                c.set("suppressUnitConversion", "true")
    if not len(cons):
        system.remove(cons)


def _ssv(sc: Any, params: list[tuple[str, Any, Any]]) -> bytes:
    from ..yamlio import eval_number

    root = etree.Element(f"{_SSV}ParameterSet", nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]}, version="1.0",
                         name="parameters", generationTool="quadform")
    ps = etree.SubElement(root, f"{_SSV}Parameters")
    for name, v, value in params:
        if v is None:
            raise ScenarioError(f"parameters: {name!r} is not a variable of its FMU", sc.file)
        if isinstance(value, (list, tuple, dict)):
            raise ScenarioError(f"parameter {name!r}: an array value cannot be an SSP 1.0 parameter", sc.file)
        tag = _type_tag(v)
        p = etree.SubElement(ps, f"{_SSV}Parameter", name=name)
        if tag == "Real":
            text = repr(float(eval_number(value) if isinstance(value, str) else value))
        elif tag == "Integer":
            text = str(int(value))
        elif tag == "Boolean":
            text = "true" if value is True or value == 1 else "false"
        elif tag == "Enumeration" and not isinstance(value, str):
            items = getattr(v.declaredType, "items", []) or []
            text = next((it.name for it in items if int(it.value) == int(value)), str(value))
        else:
            text = str(value)
        etree.SubElement(p, f"{_SSV}{tag}", value=text)
    _check(root, "ssv")
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def _check(root: Any, kind: str) -> None:
    sch = schema(kind)
    if not sch.validate(root):  # a bug of this writer, not of the user's input
        e = sch.error_log.last_error
        raise QuadformError(f"internal error: the exported {qname(root)} does not conform to the SSP schema: {e.message}")


def _write(out: Path, files: dict[str, bytes], resources: dict[Path, str]) -> None:
    from ..outputs import WriteError

    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".ssp-", dir=out.parent)
    os.close(fd)
    try:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for name, data in files.items():
                z.writestr(name, data)
            for src, name in resources.items():
                z.write(src, name)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's file is 0600: the archive gets the mode of any new file
        os.replace(tmp, out)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise WriteError(f"cannot write {out}: {e.strerror or e}") from None
