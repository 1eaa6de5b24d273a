"""Opening an FMU file: checks that give one-line errors, and the mapping of FMU variables to
quadform ports (names, units, start values). Used by the FMU block and by ``quadform fmu inspect``."""
from __future__ import annotations

import difflib
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import QuadformError
from ..ports import canonical_unit

REAL_TYPES = ("Real", "Float64")


@dataclass(frozen=True)
class FmuFile:
    """A checked FMU: its path, FMI major version, model description and offered kinds."""

    path: Path
    fmi: int
    md: Any  # fmpy.model_description.ModelDescription
    kinds: tuple[str, ...]  # subset of ("me", "cs")
    binaries: tuple[str, ...]  # platform folders present under binaries/

    @property
    def name(self) -> str:
        return self.path.name

    @property
    def variables(self) -> dict[str, Any]:
        return {v.name: v for v in self.md.modelVariables}

    def interface(self, kind: str) -> Any:
        return self.md.modelExchange if kind == "me" else self.md.coSimulation

    def provides_directional(self, kind: str) -> bool:
        """Whether the ``kind`` interface declares directional derivatives. fmpy 0.3 reads FMI 2's
        ``providesDirectionalDerivative`` but not FMI 3's ``providesDirectionalDerivatives``
        (a different name), so FMI 3 reads it from modelDescription.xml."""
        if self.fmi == 2:
            return bool(getattr(self.interface(kind), "providesDirectionalDerivative", False))
        import xml.etree.ElementTree as ET

        with zipfile.ZipFile(self.path) as zf:
            root = ET.fromstring(zf.read("modelDescription.xml"))
        el = root.find("ModelExchange" if kind == "me" else "CoSimulation")
        return el is not None and el.get("providesDirectionalDerivatives") in ("true", "1")

    def platform_dir(self) -> str:
        import fmpy

        return fmpy.platform if self.fmi == 2 else fmpy.platform_tuple

    def check_binary(self, kind: str) -> None:
        """QuadformError unless the FMU has a binary of ``kind`` for this platform."""
        import fmpy

        plat = self.platform_dir()
        ident = self.interface(kind).modelIdentifier
        member = f"binaries/{plat}/{ident}{fmpy.sharedLibraryExtension}"
        with zipfile.ZipFile(self.path) as zf:
            if member in zf.namelist():
                return
            has_sources = any(n.startswith("sources/") for n in zf.namelist())
        have = ", ".join(self.binaries) or "none"
        hint = "; it has sources/: rebuild it with `fmpy compile`" if has_sources else ""
        raise QuadformError(f"{self.path}: no binary for this platform ({member} missing; binaries for: {have}){hint}")

    def variable(self, name: str, where: str, causalities: tuple[str, ...] | None = None) -> Any:
        """The model variable ``name`` or QuadformError listing close matches."""
        v = self.variables.get(name)
        if v is None:
            pool = [n for n, w in self.variables.items() if causalities is None or w.causality in causalities]
            close = difflib.get_close_matches(name, pool, n=3, cutoff=0.5)
            kind = "/".join(f"{c}s" for c in causalities) if causalities else "variables"
            hint = f"close matches: {', '.join(close)}" if close else f"its {kind} are: {_short(pool)}"
            raise QuadformError(f"{where}: {self.name} has no variable {name!r}; {hint}")
        return v


def _short(names: list[str], n: int = 12) -> str:
    return ", ".join(names[:n]) + (f", ... ({len(names)} in all)" if len(names) > n else "") if names else "(none)"


#: prefix of an FMU that quadform builds from its own sources: ``@quadrotor_fmi2.fmu``
BUILT = "@"


def resolve_path(path: str | Path, base_dir: str | Path | None = None) -> Path:
    """The file ``path`` names: ``@<model>_fmi<2|3>.fmu`` is an FMU built from the shipped sources
    (into ``quadform.fmu.build.default_out()``, built on first use); a relative path is resolved
    against ``base_dir``."""
    if isinstance(path, str) and path.startswith(BUILT):
        from .build import built_fmu

        return built_fmu(path[len(BUILT):])
    p = Path(path).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = Path(base_dir) / p
    return p


#: resolved path -> (stat signature before the read, FmuFile): files read once while unchanged
_OPENED: dict[str, tuple[tuple[int, ...], FmuFile]] = {}
MAX_OPENED = 64


def open_fmu(path: str | Path, base_dir: str | Path | None = None) -> FmuFile:
    """Read and check an FMU file; QuadformError (one line, naming the file) if it is unusable.
    A file read before and unchanged since (its stat signature, with the racy rule of
    ``quadform.layering``) gives the same FmuFile again, which nothing modifies (issue 14: the
    loads of a sweep's cases read each FMU's model description once)."""
    from ..layering import _signature, _trusted_signature

    p = resolve_path(path, base_dir)
    key = str(p.absolute())
    hit = _OPENED.get(key)
    if hit is not None:
        try:
            if _signature(p.stat()) == hit[0]:
                return hit[1]
        except OSError:
            pass
        del _OPENED[key]
    sig = _trusted_signature(p)
    f = _read(p, path, base_dir)
    if sig is not None:
        if len(_OPENED) >= MAX_OPENED:
            del _OPENED[next(iter(_OPENED))]
        _OPENED[key] = (sig, f)
    return f


def _read(p: Path, path: str | Path, base_dir: str | Path | None) -> FmuFile:
    from fmpy import read_model_description
    from fmpy.model_description import ValidationError

    if not p.exists():
        where = f" (resolved against {base_dir})" if base_dir is not None and not Path(path).is_absolute() else ""
        raise QuadformError(f"FMU file not found: {p}{where}")
    if p.is_dir() or not zipfile.is_zipfile(p):
        raise QuadformError(f"{p}: not an FMU (not a zip file)")
    with zipfile.ZipFile(p) as zf:
        names = zf.namelist()
    if "modelDescription.xml" not in names:
        raise QuadformError(f"{p}: not an FMU (no modelDescription.xml in the zip)")
    try:
        md = read_model_description(str(p), validate=True)
    except ValidationError as e:
        raise QuadformError(f"{p}: invalid modelDescription.xml: {e.problems[0] if e.problems else e}") from None
    except Exception as e:  # malformed XML and the like
        raise QuadformError(f"{p}: cannot read modelDescription.xml: {' '.join(str(e).split())}") from None
    major = int(str(md.fmiVersion).split(".")[0])
    if major not in (2, 3):
        raise QuadformError(f"{p}: FMI {md.fmiVersion} is not supported (FMI 2 and 3 are)")
    kinds = tuple(k for k, iface in (("me", md.modelExchange), ("cs", md.coSimulation)) if iface is not None)
    if not kinds:
        raise QuadformError(f"{p}: the FMU offers neither Model Exchange nor Co-Simulation")
    binaries = tuple(sorted({n.split("/")[1] for n in names if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]}))
    return FmuFile(p, major, md, kinds, binaries)


# -- ports ---------------------------------------------------------------------------------------
def variable_unit(v: Any) -> str:
    """The FMU unit of a variable ('' if none), looking through its declared type."""
    unit = v.unit
    if unit is None and v.declaredType is not None:
        unit = getattr(v.declaredType, "unit", None)
    return unit or ""


def port_unit(fmu_unit: str) -> str:
    """A quadform unit string for an FMU unit: Modelica/UCUM exponents ``m/s2``, ``kg.m2`` become
    ``m/s^2``, ``kg*m^2`` (then ``canonical_unit``); no unit becomes ``1``."""
    if not fmu_unit:
        return "1"
    return canonical_unit(re.sub(r"(?<=[A-Za-z])(-?\d+)", r"^\1", fmu_unit))


def port_name(var_name: str, taken: set[str]) -> str:
    """An identifier for a variable name: ``body.r_0[1]`` -> ``body_r_0_1``; unique among ``taken``."""
    base = re.sub(r"\W+", "_", var_name).strip("_") or "v"
    if base[0].isdigit():
        base = "v_" + base
    name, i = base, 2
    while name in taken:
        name, i = f"{base}_{i}", i + 1
    taken.add(name)
    return name


def start_value(v: Any) -> Any:
    """The start value of a variable as a Python value of its type, or None."""
    if v.start is None:
        return None
    s = str(v.start).strip()
    if v.type in ("Boolean",):
        return s in ("true", "1")
    if v.type in ("String",):
        return s
    if v.type in REAL_TYPES or v.type == "Float32":
        return float(s.split()[0])
    try:
        return int(s.split()[0])
    except ValueError:
        return s


def suggest_port_map(f: FmuFile) -> dict[str, dict[str, Any]]:
    """One port per variable that can be a port (every type but String; an FMI 3 array is one
    vector or matrix port), except that runs ``a_1, a_2, ...`` / ``a[1], a[2], ...`` of scalars
    of the same causality, type, variability and unit become one vector port ``a``."""
    from .values import port_kind

    out: dict[str, dict[str, Any]] = {}
    for section, caus in (("inputs", "input"), ("outputs", "output")):
        vs = [v for v in f.md.modelVariables if v.causality == caus and port_kind(v) is not None]
        groups: list[tuple[str, list[Any]]] = []
        for v in vs:
            m = re.fullmatch(r"(.+?)(?:_(\d+)|\[(\d+)\])", v.name)
            base, idx = (m.group(1), int(m.group(2) or m.group(3))) if m and not v.dimensions else (None, 0)
            last = groups[-1] if groups else None
            if (base is not None and last is not None and last[0] == base and len(last[1]) == idx - 1 and
                    (variable_unit(last[1][0]), last[1][0].type, last[1][0].variability, getattr(last[1][0].declaredType, "name", None))
                    == (variable_unit(v), v.type, v.variability, getattr(v.declaredType, "name", None))):
                last[1].append(v)
            else:
                groups.append((base if base is not None and idx == 1 else f"\0{v.name}", [v]))
        taken: set[str] = set()
        sec: dict[str, Any] = {}
        for base, members in groups:
            if len(members) > 1:
                sec[port_name(base, taken)] = [m.name for m in members]
            else:
                sec[port_name(members[0].name, taken)] = members[0].name
        out[section] = sec
    return out
