"""Fixtures shared by the whole suite; helpers live in ``tests/support/``."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.support.paths import ROOT


@pytest.fixture
def root() -> Path:
    return ROOT
