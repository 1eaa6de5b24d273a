"""Block types by name: the engine's own (``fmu``), those that packages register under the entry
point group ``quadform.blocks`` (see ``quadform.plugins``), and ``package.module:Class``."""
from __future__ import annotations

from . import plugins

#: block types that are part of the engine itself: an FMU, and the domain-free standard blocks
BUILTIN: dict[str, str] = {
    "fmu": "quadform.fmu.block:FmuBlock",
    "constant": "quadform.stdblocks:Constant",
    "gain": "quadform.stdblocks:Gain",
    "sum": "quadform.stdblocks:Sum",
    "state_space": "quadform.stdblocks:StateSpace",
    "convert": "quadform.stdblocks:Convert",
    "lti": "quadform.lti:LTI",
    "ssp_linear": "quadform.ssp.blocks:Linear",
}


def known() -> dict[str, str]:
    """Every registered block type name -> its ``module:Class`` (built-ins first)."""
    out = dict(BUILTIN)
    for name, ref in plugins.names(plugins.BLOCKS).items():
        out.setdefault(name, ref.target)
    return dict(sorted(out.items()))


def resolve(name: str) -> type:
    """The block class for a registered name or ``package.module:Class``.

    Raises LookupError with a message that lists what is known.
    """
    if name in BUILTIN:
        return plugins.import_target(BUILTIN[name], f"block type {name!r}")
    if ":" in name:
        if not name.partition(":")[0] or not name.partition(":")[2]:
            raise LookupError(f"block type {name!r}: expected 'package.module:Class'")
        try:
            return plugins.import_target(name, f"block type {name!r}")
        except plugins.PluginError as e:
            raise LookupError(str(e)) from None
    try:
        return plugins.load(plugins.BLOCKS, name)
    except KeyError:
        raise LookupError(f"unknown block type {name!r}; known types: {', '.join(known())} "
                          "(or 'package.module:Class' for your own block)") from None
    except plugins.PluginError as e:
        raise LookupError(str(e)) from None
