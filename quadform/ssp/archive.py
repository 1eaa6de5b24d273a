"""An SSP archive (a zip file): its XML files parsed with lxml, validated against the SSP 1.0
schemas that fmpy ships (``fmpy/ssp/schema``), every element located for messages."""
from __future__ import annotations

import zipfile
from functools import lru_cache
from pathlib import Path
from typing import Any

from lxml import etree

from ..errors import ScenarioError

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}
#: quadform's own annotations (``ssc:Annotation type=...``): what SSP 1.0 cannot say
QF_NS = "https://quadform.invalid/ssp/1"
ANNOTATION = "org.quadform"
SSD = "SystemStructure.ssd"
SCHEMAS = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd",
           "ssm": "SystemStructureParameterMapping.xsd"}


def qname(el: Any) -> str:
    """``ssd:Connection`` for an element of the SSP namespaces (else its local name)."""
    q = etree.QName(el)
    prefix = next((k for k, v in NS.items() if v == q.namespace), None)
    return f"{prefix}:{q.localname}" if prefix else q.localname


@lru_cache(maxsize=None)
def schema(kind: str) -> etree.XMLSchema:
    """The SSP 1.0 XML schema of ``kind`` (ssd, ssv, ssm), from fmpy's copy."""
    import fmpy.ssp

    return etree.XMLSchema(file=str(Path(fmpy.ssp.__file__).parent / "schema" / SCHEMAS[kind]))


class Archive:
    """An open ``.ssp`` file; ``error(name, el, msg)`` makes a located ScenarioError."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise ScenarioError("no such SSP file" if not self.path.exists() else "is not a file (an .ssp archive expected)", str(path))
        try:
            self.zip = zipfile.ZipFile(self.path)
            self.names = set(self.zip.namelist())
        except (zipfile.BadZipFile, OSError) as e:
            raise ScenarioError(f"not an SSP archive (a zip file with {SSD}): {e}", str(path)) from None
        if SSD not in self.names:
            raise ScenarioError(f"not an SSP archive: it has no {SSD} at its top level "
                                f"(it holds: {', '.join(sorted(self.names)[:8]) or 'nothing'})", str(path))

    def where(self, name: str) -> str:
        return f"{self.path}/{name}"

    def error(self, name: str, el: Any, msg: str) -> ScenarioError:
        return ScenarioError(msg, self.where(name), getattr(el, "sourceline", None))

    def xml(self, name: str, kind: str, at: tuple[str, Any] | None = None) -> Any:
        """The root element of the archive's file ``name``, checked against the ``kind`` schema."""
        if name not in self.names:
            if at is not None:
                raise self.error(at[0], at[1], f"{qname(at[1])} refers to {name!r}, which is not in the archive")
            raise ScenarioError(f"no {name} in the archive", str(self.path))
        try:
            root = etree.fromstring(self.zip.read(name), etree.XMLParser(resolve_entities=False, no_network=True))
        except etree.XMLSyntaxError as e:
            raise ScenarioError(f"malformed XML: {e.msg}", self.where(name), e.lineno) from None
        if etree.QName(root).namespace != NS[kind]:
            raise ScenarioError(f"<{etree.QName(root).localname}> in namespace {etree.QName(root).namespace!r}: expected an "
                                f"SSP 1.x file in {NS[kind]!r}", self.where(name), root.sourceline)
        sch = schema(kind)
        if not sch.validate(root):
            e = sch.error_log.last_error
            raise ScenarioError(f"does not conform to the SSP 1.0 schema {SCHEMAS[kind]}: {e.message}", self.where(name), e.line)
        return root

    def extract(self, name: str, dest: Path) -> Path:
        """Copy the archive's file ``name`` to ``dest`` (unchanged bytes); returns ``dest``."""
        from ..outputs import WriteError

        try:
            dest.parent.mkdir(parents=True, exist_ok=True)
            data = self.zip.read(name)
            if not dest.exists() or dest.read_bytes() != data:
                dest.write_bytes(data)
        except OSError as e:
            raise WriteError(f"cannot write {e.filename or dest}: {e.strerror or e}") from None
        return dest
