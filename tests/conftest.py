"""Fixtures shared by the whole suite; helpers live in ``tests/support/``."""
from __future__ import annotations

import signal
from pathlib import Path

import pytest

from tests.support.paths import ROOT


def pytest_configure(config: pytest.Config) -> None:
    """The Ctrl-C tests (tests/sweep/test_interrupts.py, test_sweep_faults.py) need SIGINT as a
    terminal delivers it. A shell that starts the suite in the background without job control
    (``pytest &`` in a script) hands it down ignored, and every process the tests start would
    ignore it too: Python's own handler restored here, so that the children start with the
    default disposition (a caught signal is reset by exec) and install theirs."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def root() -> Path:
    return ROOT
