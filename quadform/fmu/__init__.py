"""FMI support: build the C FMUs of ``fmus/`` (``build``), host any FMU as a block (``block``),
describe an FMU (``inspect``) and the ``quadform fmu`` command (``cli``).

Submodules are imported on use so that ``import quadform.fmu`` stays light.
"""
from __future__ import annotations

__all__ = ["build", "block", "inspect", "cli"]
