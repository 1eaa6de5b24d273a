"""Helpers of the SSP tests: hand-written SSP archives around the project's test FMUs."""
from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from quadform.fmu.loader import resolve_path

DATA = Path(__file__).parent / "data"
SSD_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n'
            '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"\n'
            '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="{name}">\n')
SSV = ('<?xml version="1.0" encoding="UTF-8"?>\n'
       '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" version="1.0" name="p">\n'
       '  <ssv:Parameters>\n{body}  </ssv:Parameters>\n</ssv:ParameterSet>\n')
SSM = ('<?xml version="1.0" encoding="UTF-8"?>\n'
       '<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"\n'
       '    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">\n{body}</ssm:ParameterMapping>\n')


def ssd(body: str, name: str = "hand") -> str:
    """A SystemStructure.ssd: the SSD head, ``body`` (System, Units, DefaultExperiment), the end."""
    return SSD_HEAD.format(name=name) + body + "</ssd:SystemStructureDescription>\n"


def make_ssp(path: Path, files: dict[str, str], fmus: dict[str, str] | None = None) -> Path:
    """An .ssp at ``path`` with the text ``files`` and the built FMUs ``{resource: '@model_fmi2.fmu'}``."""
    with zipfile.ZipFile(path, "w") as z:
        for name, text in files.items():
            z.writestr(name, text)
        for res, fmu in (fmus or {}).items():
            z.write(resolve_path(fmu), res)
    return path


@pytest.fixture
def data() -> Path:
    return DATA
