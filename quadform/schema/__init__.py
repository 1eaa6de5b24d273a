"""The JSON Schema of scenario files (``scenario.schema.json``), for editors and tests."""
from __future__ import annotations

from pathlib import Path


def schema_path() -> Path:
    return Path(__file__).with_name("scenario.schema.json")
