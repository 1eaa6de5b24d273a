"""``python -m quadform.cli <verb> ...``, the same as the ``quadform`` command."""
from __future__ import annotations

from . import main

raise SystemExit(main())
