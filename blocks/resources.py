"""Files the paper package ships: its scenarios and its Foxglove layout."""
from __future__ import annotations

from pathlib import Path

from quadform.errors import QuadformError

_HERE = Path(__file__).resolve().parent


def scenario_file(name: str) -> Path:
    """The shipped scenario ``name`` (``"paper_iv_a"`` or ``"paper_iv_a.yaml"``).

    The one place that knows where the scenarios are: for now the repository's top-level
    ``scenarios/`` folder beside ``blocks/``. Raises QuadformError when there is no such file.
    """
    folder = _HERE.parent / "scenarios"
    path = folder / (name if Path(name).suffix in (".yaml", ".yml") else f"{name}.yaml")
    if not path.is_file():
        raise QuadformError(f"no shipped scenario {name!r} (looked for {path})")
    return path


def layout_file() -> Path:
    """The Foxglove layout shipped for the naming of ``scenarios/paper_iv_a.yaml``."""
    return _HERE / "data" / "foxglove_layout.json"
