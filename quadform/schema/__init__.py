"""The JSON Schema of scenario files, generated from ``quadform.formats`` (for editors and tests)."""
from __future__ import annotations

from ..formats import scenario_schema

__all__ = ["scenario_schema"]
