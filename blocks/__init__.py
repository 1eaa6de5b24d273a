"""quadform's block library (import path ``quadform_blocks``, source folder ``blocks/``).

Blocks are registered by short name; the scenario loader resolves a ``type:`` through
``resolve_type``, which also accepts ``package.module:Class`` for a user's own block and
block types that other packages register under the entry-point group ``quadform.blocks``.
"""
from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from .resources import layout_file as layout_file, scenario_file as scenario_file  # the shipped files

REGISTRY: dict[str, str] = {
    # sources and utilities
    "constant": "quadform_blocks.utility:Constant",
    "gain": "quadform_blocks.utility:Gain",
    "sum": "quadform_blocks.utility:Sum",
    "state_space": "quadform_blocks.utility:StateSpace",
    # leaders (Section IV)
    "leader_iv_a": "quadform_blocks.leader:LeaderIVA",
    "leader_iv_b": "quadform_blocks.leader:LeaderIVB",
    "leader_expr": "quadform_blocks.leader:LeaderExpression",
    "leader_harmonic": "quadform_blocks.leader:HarmonicLeader",
    # follower parts
    "quadrotor": "quadform_blocks.plant:QuadrotorPlant",
    "thrust_saturation": "quadform_blocks.saturation:ThrustSaturation",
    "disturbance": "quadform_blocks.disturbance:Disturbance",
    "pd_hover": "quadform_blocks.pd:PDPositionController",
    "formation_sensor": "quadform_blocks.sensor:FormationSensor",
    "proposed": "quadform_blocks.proposed:ProposedController",
    "rbsmc": "quadform_blocks.rbsmc:RBSMCController",
    "fmu": "quadform.fmu.block:FmuBlock",
    # batched (n vehicles per block, for swarms)
    "quadrotor_batch": "quadform_blocks.swarm:QuadrotorBatch",
    "pd_hover_batch": "quadform_blocks.swarm:PDBatchController",
    "thrust_saturation_batch": "quadform_blocks.swarm:ThrustSaturationBatch",
    "disturbance_batch": "quadform_blocks.swarm:DisturbanceBatch",
}


def resolve_type(name: str) -> type:
    """The block class for a registered short name or ``package.module:Class``.

    Raises LookupError with a message listing what is known.
    """
    target = REGISTRY.get(name)
    if target is None and ":" not in name:
        for ep in entry_points(group="quadform.blocks"):
            if ep.name == name:
                return ep.load()
        raise LookupError(f"unknown block type {name!r}; known types: {', '.join(sorted(REGISTRY))} "
                          "(or 'package.module:Class' for your own block)")
    module_name, _, cls_name = (target or name).partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as e:
        raise LookupError(f"block type {name!r}: cannot import module {module_name!r} ({e})") from None
    try:
        return getattr(module, cls_name)
    except AttributeError:
        raise LookupError(f"block type {name!r}: module {module_name!r} has no class {cls_name!r}") from None
