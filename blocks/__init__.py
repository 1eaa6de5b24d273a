"""The paper's block library (import path ``quadform_blocks``, source folder ``blocks/``).

Its block types, scenario sections, CLI verbs, scene decorators and shipped scenarios plug into
the generic engine through the entry points in ``pyproject.toml`` (see ``quadform.plugins``);
``quadform blocks`` lists the block types.
"""
from __future__ import annotations

from .resources import layout_file as layout_file  # the shipped files
from .resources import scenario_file as scenario_file
