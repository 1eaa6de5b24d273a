"""Files the paper package ships: its scenarios and its Foxglove layout."""
from __future__ import annotations

from pathlib import Path

from quadform.errors import QuadformError

_HERE = Path(__file__).resolve().parent


def scenario_file(name: str) -> Path:
    """The shipped scenario ``name`` (``"paper_iv_a"`` or ``"paper_iv_a.yaml"``).

    The scenarios are package data (``quadform_blocks.scenarios``: the repository's top-level
    ``scenarios/`` folder), found through ``quadform.shipped``. Raises QuadformError when there
    is no such file.
    """
    from quadform.shipped import find_scenario, scenario_dirs

    path = find_scenario(name)
    if path is None:
        raise QuadformError(f"no shipped scenario {name!r} (looked in {', '.join(map(str, scenario_dirs().values()))})")
    return path


def layout_file() -> Path:
    """The Foxglove layout shipped for the naming of ``scenarios/paper_iv_a.yaml``."""
    return _HERE / "data" / "foxglove_layout.json"
