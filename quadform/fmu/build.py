"""Build the FMUs of ``fmus/`` (the quadrotor (1)-(3) and the test models) into ``.fmu`` files.

Each model is one ``model.c``/``model.h`` pair; the FMI wrappers ``fmus/common/fmi2.c`` and
``fmi3.c`` and the shared instance logic ``instance.c`` are compiled with it by the system C
compiler (``$CC``, ``cc``, ``gcc`` or ``clang``; ``-O2 -shared -fPIC``). The model's variable
table, read from the freshly built library through ``qfModelInfo``, is the single source of
``modelDescription.xml``. Each FMU carries its ``sources/`` (and, for FMI 3,
``sources/buildDescription.xml``) so that ``fmpy compile`` can rebuild it.

The third-party-style test models of ``fmus/testmodels/`` (all but ``pointmass``) are built
differently, as other tools' exports are: each ships hand-written ``fmi2/modelDescription.xml``
and/or ``fmi3/modelDescription.xml`` (the versions it offers) and is compiled with the small
framework of ``fmus/testmodels/common/`` (``tm.h``, ``tm_core.c``, ``tm_fmi<N>.c``).

A build is skipped when the FMU exists and a hash of everything that goes into it (sources,
FMI headers, compiler, flags, this file) is unchanged.
"""
from __future__ import annotations

import ctypes
import hashlib
import importlib.resources
import os
import re
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..errors import QuadformError

#: the C sources: the repository's top-level ``fmus/`` folder, shipped as package data
FMUS_DIR = Path(str(importlib.resources.files("quadform.fmu.sources")))
COMMON = ("model_api.h", "instance.h", "instance.c")
#: short name -> folder (relative to fmus/) holding model.c and model.h
MODELS: dict[str, str] = {"quadrotor": "quadrotor", "pointmass": "testmodels/pointmass",
                          **{m: f"testmodels/{m}" for m in ("bouncingball", "stair", "stopper", "typesdemo", "arrays",
                                                            "tunable")}}
#: the framework of the models with hand-written descriptions (fmus/testmodels/<model>/fmi<N>/)
TM_COMMON = "testmodels/common"
CFLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-Wall", "-Wextra", "-ffp-contract=off", "-fvisibility=hidden")
GENERATION_TOOL = "quadform.fmu.build"
_ZIP_DATE = (2024, 1, 1, 0, 0, 0)  # fixed timestamps: the same sources give the same zip

#: SI base-unit exponents of the unit symbols the models use (FMI <BaseUnit> attributes)
_SYMBOLS: dict[str, dict[str, int]] = {
    "1": {}, "s": {"s": 1}, "m": {"m": 1}, "kg": {"kg": 1}, "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2}, "Hz": {"s": -1}, "W": {"kg": 1, "m": 2, "s": -3},
    "J": {"kg": 1, "m": 2, "s": -2}, "A": {"A": 1}, "K": {"K": 1}, "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
}


def base_units(unit: str) -> dict[str, int]:
    """SI base-unit exponents of a unit string such as ``N.m``, ``kg.m2``, ``m/s2``, ``N.s/m``."""
    out: dict[str, int] = {}
    for k, part in enumerate(unit.split("/")):
        for factor in re.split(r"[.*]", part):
            m = re.fullmatch(r"([A-Za-z]+|1)\^?(-?\d+)?", factor.strip())
            if not m or m.group(1) not in _SYMBOLS:
                raise QuadformError(f"unit {unit!r}: cannot express {factor!r} in SI base units")
            exp = int(m.group(2) or 1) * (-1 if k else 1)
            for base, e in _SYMBOLS[m.group(1)].items():
                out[base] = out.get(base, 0) + e * exp
    return {b: e for b, e in out.items() if e}


# -- the C model table, read through ctypes ----------------------------------------------------
class _CVar(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("causality", ctypes.c_char_p), ("variability", ctypes.c_char_p),
                ("unit", ctypes.c_char_p), ("start", ctypes.c_double), ("derivative_of", ctypes.c_int),
                ("depends", ctypes.c_char_p), ("description", ctypes.c_char_p)]


class _CInfo(ctypes.Structure):
    _fields_ = [("model_name", ctypes.c_char_p), ("token", ctypes.c_char_p), ("description", ctypes.c_char_p),
                ("naming", ctypes.c_char_p), ("nv", ctypes.c_uint), ("nx", ctypes.c_uint),
                ("vars", ctypes.POINTER(_CVar)), ("states", ctypes.POINTER(ctypes.c_uint)),
                ("derivatives", ctypes.POINTER(ctypes.c_uint)), ("cs_step_vr", ctypes.c_uint),
                ("n_fmi3", ctypes.c_uint), ("fmi3_first", ctypes.POINTER(ctypes.c_uint)),
                ("fmi3_count", ctypes.POINTER(ctypes.c_uint)), ("directional", ctypes.c_void_p)]


@dataclass(frozen=True)
class Variable:
    vr: int
    name: str
    causality: str
    variability: str
    unit: str
    start: float
    derivative_of: int
    depends: tuple[str, ...] | None
    description: str

    @property
    def initial(self) -> str | None:
        if self.causality in ("input", "independent"):
            return None
        return "exact" if self.causality == "parameter" else "calculated"


@dataclass(frozen=True)
class ModelTable:
    name: str
    token: str
    description: str
    naming: str
    variables: tuple[Variable, ...]
    states: tuple[int, ...]
    derivatives: tuple[int, ...]
    cs_step_vr: int
    #: the model gives directional derivatives (``ModelInfo.directional`` in model_api.h)
    directional: bool = False


def read_model_table(library: Path) -> ModelTable:
    """The variable table of a built model library (its exported ``qfModelInfo``)."""
    lib = ctypes.CDLL(str(library))
    try:
        fn = lib.qfModelInfo
        fn.restype = ctypes.POINTER(_CInfo)
        info = fn().contents

        def s(b: bytes | None) -> str:
            return b.decode("utf-8") if b is not None else ""

        variables = tuple(
            Variable(i, s(v.name), s(v.causality), s(v.variability), s(v.unit), float(v.start), int(v.derivative_of),
                     None if v.depends is None else tuple(s(v.depends).split()), s(v.description))
            for i, v in ((i, info.vars[i]) for i in range(info.nv)))
        table = ModelTable(s(info.model_name), s(info.token), s(info.description), s(info.naming), variables,
                           tuple(info.states[i] for i in range(info.nx)),
                           tuple(info.derivatives[i] for i in range(info.nx)), int(info.cs_step_vr),
                           bool(info.directional))
    finally:
        import _ctypes

        _ctypes.dlclose(lib._handle)  # type: ignore[attr-defined]
    _check_table(table, library)
    return table


def _check_table(t: ModelTable, where: Path) -> None:
    def bad(msg: str) -> QuadformError:
        return QuadformError(f"{where}: model table of {t.name!r}: {msg}")

    names = [v.name for v in t.variables]
    if len(set(names)) != len(names):
        raise bad("duplicate variable names")
    if not t.variables or t.variables[0].causality != "independent":
        raise bad("value reference 0 must be the independent variable (time)")
    by_name = {v.name: v for v in t.variables}
    for i, (x, dx) in enumerate(zip(t.states, t.derivatives)):
        if t.variables[dx].derivative_of != x:
            raise bad(f"derivative {t.variables[dx].name} of state {i} does not point at {t.variables[x].name}")
    for v in t.variables:
        if v.depends is not None:
            for d in v.depends:
                if d not in by_name or not (by_name[d].causality == "input" or by_name[d].vr in t.states):
                    raise bad(f"{v.name} depends on {d!r}, which is neither an input nor a state")
        if v.unit:
            base_units(v.unit)
    if t.variables[t.cs_step_vr].causality != "parameter":
        raise bad("the Co-Simulation step must be a parameter")


# -- modelDescription.xml ----------------------------------------------------------------------
def _num(x: float) -> str:
    return repr(float(x))


def _attrs(**kw: object) -> str:
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None and v != "")


def _unit_definitions(t: ModelTable) -> list[str]:
    units = sorted({v.unit for v in t.variables if v.unit})
    lines = ["  <UnitDefinitions>"]
    for u in units:
        lines.append(f"    <Unit name={quoteattr(u)}><BaseUnit{_attrs(**{k: str(e) for k, e in sorted(base_units(u).items())})}/></Unit>")
    lines.append("  </UnitDefinitions>")
    return lines


def _initial_unknowns(t: ModelTable) -> list[Variable]:
    return [v for v in t.variables if v.initial == "calculated" and (v.causality == "output" or v.vr in t.states
                                                                       or v.vr in t.derivatives)]


def model_description(t: ModelTable, fmi: int, sources: Sequence[str]) -> str:
    """modelDescription.xml of the table ``t`` for FMI 2 or 3, offering ME and CS."""
    step = _num(t.variables[t.cs_step_vr].start)
    common = dict(canGetAndSetFMUstate="true", canSerializeFMUstate="true", canNotUseMemoryManagementFunctions="true")
    if t.directional:
        common["providesDirectionalDerivative"] = "true"
    outputs = [v for v in t.variables if v.causality == "output"]
    by_name = {v.name: v for v in t.variables}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    if fmi == 2:
        src = "\n".join(f"      <File name={quoteattr(f)}/>" for f in sources if f.endswith(".c"))
        lines.append(f"<fmiModelDescription{_attrs(fmiVersion='2.0', modelName=t.name, guid=t.token, description=t.description, generationTool=GENERATION_TOOL, variableNamingConvention=t.naming, numberOfEventIndicators='0')}>")
        lines.append(f"  <ModelExchange{_attrs(modelIdentifier=t.name, completedIntegratorStepNotNeeded='true', **common)}>")
        lines += ["    <SourceFiles>", src, "    </SourceFiles>", "  </ModelExchange>"]
        lines.append(f"  <CoSimulation{_attrs(modelIdentifier=t.name, canHandleVariableCommunicationStepSize='true', **common)}>")
        lines += ["    <SourceFiles>", src, "    </SourceFiles>", "  </CoSimulation>"]
        lines += _unit_definitions(t)
        lines.append(f'  <DefaultExperiment startTime="0" stopTime="1" stepSize="{step}"/>')
        lines.append("  <ModelVariables>")
        for v in t.variables:
            real = _attrs(unit=v.unit, start=_num(v.start) if v.causality in ("parameter", "input") else None,
                          derivative=str(v.derivative_of + 1) if v.derivative_of >= 0 else None)
            lines.append(f"    <ScalarVariable{_attrs(name=v.name, valueReference=v.vr, description=v.description, causality=v.causality, variability=v.variability, initial=v.initial)}><Real{real}/></ScalarVariable>")
        lines.append("  </ModelVariables>")

        def unknown(v: Variable) -> str:
            deps = None if v.depends is None else " ".join(str(by_name[d].vr + 1) for d in v.depends)
            return f"      <Unknown{_attrs(index=v.vr + 1)}{'' if deps is None else f' dependencies={quoteattr(deps)}'}/>"

        lines += ["  <ModelStructure>", "    <Outputs>", *[unknown(v) for v in outputs], "    </Outputs>",
                  "    <Derivatives>", *[unknown(t.variables[d]) for d in t.derivatives], "    </Derivatives>",
                  "    <InitialUnknowns>", *[f"      <Unknown index=\"{v.vr + 1}\"/>" for v in _initial_unknowns(t)],
                  "    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>"]
    else:
        common3 = dict(canGetAndSetFMUState="true", canSerializeFMUState="true")
        if t.directional:
            common3["providesDirectionalDerivatives"] = "true"
        lines.append(f"<fmiModelDescription{_attrs(fmiVersion='3.0', modelName=t.name, instantiationToken=t.token, description=t.description, generationTool=GENERATION_TOOL, variableNamingConvention=t.naming)}>")
        lines.append(f"  <ModelExchange{_attrs(modelIdentifier=t.name, needsCompletedIntegratorStep='false', **common3)}/>")
        lines.append(f"  <CoSimulation{_attrs(modelIdentifier=t.name, canHandleVariableCommunicationStepSize='true', hasEventMode='false', **common3)}/>")
        lines += _unit_definitions(t)
        lines.append(f'  <DefaultExperiment startTime="0" stopTime="1" stepSize="{step}"/>')
        lines.append("  <ModelVariables>")
        for v in t.variables:
            a = _attrs(name=v.name, valueReference=v.vr, description=v.description, causality=v.causality,
                       variability=v.variability, initial=v.initial,
                       start=_num(v.start) if v.causality in ("parameter", "input") else None, unit=v.unit,
                       derivative=v.derivative_of if v.derivative_of >= 0 else None)
            lines.append(f"    <Float64{a}/>")
        lines.append("  </ModelVariables>")

        def element(tag: str, v: Variable) -> str:
            deps = None if v.depends is None else " ".join(str(by_name[d].vr) for d in v.depends)
            return f"    <{tag}{_attrs(valueReference=v.vr)}{'' if deps is None else f' dependencies={quoteattr(deps)}'}/>"

        lines += ["  <ModelStructure>", *[element("Output", v) for v in outputs],
                  *[element("ContinuousStateDerivative", t.variables[d]) for d in t.derivatives],
                  *[f'    <InitialUnknown valueReference="{v.vr}"/>' for v in _initial_unknowns(t)],
                  "  </ModelStructure>", "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def build_description(model_identifier: str, sources: Sequence[str]) -> str:
    """sources/buildDescription.xml (FMI 3) so that ``fmpy compile`` can rebuild the binary."""
    files = "\n".join(f"      <SourceFile name={quoteattr(f)}/>" for f in sources if f.endswith(".c"))
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f"  <BuildConfiguration modelIdentifier={quoteattr(model_identifier)}>\n"
            f'    <SourceFileSet language="C99">\n{files}\n    </SourceFileSet>\n'
            f"  </BuildConfiguration>\n</fmiBuildDescription>\n")


# -- compiling ---------------------------------------------------------------------------------
def find_compiler() -> str:
    """Path of the system C compiler, or QuadformError."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else []
    for name in [*candidates, "cc", "gcc", "clang"]:
        path = shutil.which(name)
        if path:
            return path
    raise QuadformError("no C compiler found (looked for $CC, cc, gcc, clang); install one, e.g. `apt-get install gcc`")


def fmi_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def default_out() -> Path:
    """Where ``quadform fmu build`` puts FMUs: ``$QUADFORM_FMU_DIR``; in a source checkout its
    ``build/fmus``; else ``fmus/`` in the user's cache (``$QUADFORM_CACHE``, ~/.cache/quadform)."""
    if os.environ.get("QUADFORM_FMU_DIR"):
        return Path(os.environ["QUADFORM_FMU_DIR"]).expanduser()
    checkout = FMUS_DIR.parent
    if (checkout / "pyproject.toml").is_file() and (checkout / "quadform").is_dir():
        return checkout / "build" / "fmus"
    return Path(os.environ.get("QUADFORM_CACHE") or Path.home() / ".cache" / "quadform").expanduser() / "fmus"


def _description(model: str, fmi: int) -> Path:
    return FMUS_DIR / MODELS[model] / f"fmi{fmi}" / "modelDescription.xml"


def is_described(model: str) -> bool:
    """True for a model that ships hand-written modelDescription.xml files (the test models)."""
    return any(_description(model, v).is_file() for v in (2, 3))


def fmi_versions(model: str) -> tuple[int, ...]:
    """The FMI versions ``model`` is built for."""
    if not is_described(model):
        return (2, 3)
    return tuple(v for v in (2, 3) if _description(model, v).is_file())


def built_fmu(name: str) -> Path:
    """The FMU ``<model>_fmi<2|3>.fmu`` built from the shipped sources (built now if needed)."""
    m = re.fullmatch(r"(?P<model>[a-z0-9_]+)_fmi(?P<fmi>[23])\.fmu", name)
    if m is None or m.group("model") not in MODELS or int(m.group("fmi")) not in fmi_versions(m.group("model")):
        names = ", ".join(f"@{k}_fmi{v}.fmu" for k in MODELS for v in fmi_versions(k))
        raise QuadformError(f"@{name}: not an FMU quadform builds; those are {names}")
    return build_fmu(m.group("model"), int(m.group("fmi")))


def _described_sources(model: str, fmi: int) -> dict[str, Path]:
    folder, common = FMUS_DIR / MODELS[model], FMUS_DIR / TM_COMMON
    files = {"model.c": folder / "model.c", "model.h": folder / "model.h", "tm.h": common / "tm.h",
             "tm_core.c": common / "tm_core.c", f"tm_fmi{fmi}.c": common / f"tm_fmi{fmi}.c"}
    for path in [*files.values(), _description(model, fmi)]:
        if not path.is_file():
            raise QuadformError(f"FMU sources incomplete: {path} is missing")
    return dict(sorted(files.items()))


def _check_description(model: str, fmi: int, xml: str, model_h: str) -> str:
    """The modelIdentifier of a hand-written description, after checking it against model.h."""
    where = _description(model, fmi)
    token_attr = "guid" if fmi == 2 else "instantiationToken"
    token = re.search(rf'\b{token_attr}="([^"]*)"', xml)
    c_token = re.search(r'#define\s+TM_TOKEN\s+"([^"]*)"', model_h)
    if token is None or c_token is None or token.group(1) != c_token.group(1):
        raise QuadformError(f"{where}: {token_attr} {token.group(1) if token else None!r} differs from TM_TOKEN "
                            f"{c_token.group(1) if c_token else None!r} of model.h")
    if f'fmiVersion="{fmi}.0"' not in xml:
        raise QuadformError(f"{where}: expected fmiVersion=\"{fmi}.0\"")
    ids = set(re.findall(r'modelIdentifier="([^"]*)"', xml))
    if len(ids) != 1:
        raise QuadformError(f"{where}: expected one modelIdentifier for ME and CS, found {sorted(ids)}")
    return ids.pop()


def _sources(model: str, fmi: int) -> dict[str, Path]:
    if is_described(model):
        return _described_sources(model, fmi)
    folder = FMUS_DIR / MODELS[model]
    files = {n: FMUS_DIR / "common" / n for n in COMMON}
    files[f"fmi{fmi}.c"] = FMUS_DIR / "common" / f"fmi{fmi}.c"
    files["model.h"] = folder / "model.h"
    files["model.c"] = folder / "model.c"
    for path in files.values():
        if not path.is_file():
            raise QuadformError(f"FMU sources incomplete: {path} is missing")
    return dict(sorted(files.items()))


def _hash(files: dict[str, Path], fmi: int, cc: str) -> str:
    h = hashlib.sha256()
    h.update(f"fmi{fmi}\0{cc}\0{' '.join(CFLAGS)}\0".encode())
    for name, path in [*files.items(), *((p.name, p) for p in sorted(fmi_headers().glob(f"fmi{fmi}*.h"))),
                       ("build.py", Path(__file__))]:
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _platform_dir(fmi: int) -> tuple[str, str]:
    import fmpy

    return (fmpy.platform if fmi == 2 else fmpy.platform_tuple), fmpy.sharedLibraryExtension


def _compile(cc: str, src_dir: Path, files: Sequence[str], library: Path, what: str) -> None:
    cmd = [cc, *CFLAGS, f"-I{src_dir}", f"-I{fmi_headers()}", *[str(src_dir / f) for f in files if f.endswith(".c")],
           "-o", str(library), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.splitlines() if "error" in ln] or proc.stderr.splitlines() or ["(no output)"]
        raise QuadformError(f"compiling {what} failed: {lines[0].strip()}")


def _zip(dest: Path, entries: dict[str, bytes]) -> None:
    tmp = dest.with_name(f".{dest.name}.{os.getpid()}.tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, entries[name])
    os.replace(tmp, dest)


def build_fmu(model: str, fmi: int, out: Path | None = None, force: bool = False) -> Path:
    """Build ``<out>/<model>_fmi<fmi>.fmu`` (skipped if its inputs are unchanged) and return its path."""
    if model not in MODELS:
        raise QuadformError(f"unknown FMU model {model!r}; models are: {', '.join(MODELS)}")
    if fmi not in (2, 3):
        raise QuadformError(f"FMI version must be 2 or 3, got {fmi!r}")
    if fmi not in fmi_versions(model):
        raise QuadformError(f"FMU model {model!r} is built for FMI {' and '.join(map(str, fmi_versions(model)))} only")
    out = Path(out) if out is not None else default_out()
    out.mkdir(parents=True, exist_ok=True)
    dest = out / f"{model}_fmi{fmi}.fmu"
    stamp = out / f".{dest.name}.sha256"
    cc = find_compiler()
    files = _sources(model, fmi)
    hashed = {**files, "modelDescription.xml": _description(model, fmi)} if is_described(model) else files
    digest = _hash(hashed, fmi, cc)
    if not force and dest.is_file() and stamp.is_file() and stamp.read_text().strip() == digest:
        return dest
    plat, ext = _platform_dir(fmi)
    with tempfile.TemporaryDirectory(prefix="quadform-fmu-") as tmp:
        src_dir = Path(tmp) / "sources"
        src_dir.mkdir()
        for name, path in files.items():
            shutil.copyfile(path, src_dir / name)
        scratch = Path(tmp) / f"{model}{ext}"
        _compile(cc, src_dir, list(files), scratch, f"{model} (FMI {fmi})")
        entries = {f"sources/{n}": (src_dir / n).read_bytes() for n in files}
        if is_described(model):
            xml = _description(model, fmi).read_text(encoding="utf-8")
            identifier = _check_description(model, fmi, xml, files["model.h"].read_text(encoding="utf-8"))
            entries["modelDescription.xml"] = xml.encode("utf-8")
        else:
            table = read_model_table(scratch)
            identifier = table.name
            entries["modelDescription.xml"] = model_description(table, fmi, list(files)).encode()
        if fmi == 3:
            entries["sources/buildDescription.xml"] = build_description(identifier, list(files)).encode()
        entries[f"binaries/{plat}/{identifier}{ext}"] = scratch.read_bytes()
        _zip(dest, entries)
    stamp.write_text(digest + "\n")
    return dest


def build_fmus(fmi: str = "all", out: Path | None = None, models: Sequence[str] | None = None,
               force: bool = False) -> list[Path]:
    """Build every model of ``fmus/`` for FMI ``"2"``, ``"3"`` or ``"all"`` (the versions each model
    offers); return the FMU paths."""
    versions = {"2": [2], "3": [3], "all": [2, 3]}.get(str(fmi))
    if versions is None:
        raise QuadformError(f"--fmi must be 2, 3 or all, got {fmi!r}")
    return [build_fmu(m, v, out, force) for m in (models or list(MODELS)) for v in versions
            if m not in MODELS or v in fmi_versions(m)]
