"""Where things are in the repository checkout the tests run from."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TESTS = ROOT / "tests"
DATA = TESTS / "data"
SCENARIOS = ROOT / "scenarios"
