"""One source for every default: a node parameter that feeds a core option has its default.

Where a node's config dataclass has a field of the same name as a core Options/Config field it
is handed to, the two defaults must be one value (a node whose YAML is missing would otherwise
run differently from the core's tests and benchmarks). The robot radius, written in many
places, must equal the B1's one value everywhere.
"""

from __future__ import annotations

import dataclasses
import importlib
import math

import pytest

PAIRS = [
    ("mntf_explorer.nodes.explorer_node", "mntf_explorer.core.follower", "FollowerOptions"),
    ("mntf_explorer.nodes.explorer_node", "mntf_explorer.core.frontiers", "FrontierOptions"),
    ("mntf_explorer.nodes.explorer_node", "mntf_explorer.core.explorer", "ExplorerOptions"),
    ("mntf_fields.nodes.trainer_node", "mntf_fields.core.config", "TrainConfig"),
    ("mntf_fields.nodes.trainer_node", "mntf_fields.core.config", "ModelConfig"),
    ("mntf_fields.nodes.trainer_node", "mntf_fields.core.config", "SpeedConfig"),
    ("mntf_mapping.nodes.occupancy_mapper_node", "mntf_mapping.core.occupancy", "OccupancyOptions"),
    ("mntf_mapping.nodes.room_segmenter_node", "mntf_mapping.core.rooms", "SegmentationOptions"),
    ("mntf_mapping.nodes.room_segmenter_node", "mntf_mapping.core.graph", "GraphOptions"),
    ("mntf_planner.nodes.planner_node", "mntf_planner.core.planner", "PlannerOptions"),
    ("mntf_planner.nodes.planner_node", "mntf_planner.core.hierarchical", "RoadmapOptions"),
    ("mntf_sim.nodes.simulator_node", "mntf_sim.core.simulation", "SimOptions"),
    ("mntf_sim.nodes.simulator_node", "mntf_sim.core.lidar", "LidarOptions"),
    ("mntf_sim.nodes.simulator_node", "mntf_sim.core.robot", "RobotOptions"),
]
# Same name, different meaning: not one value.
UNRELATED = {
    ("OccupancyOptions", "max_range"): "the sensor's range for dropping returns, not max_free_range",
}


def _default(f: dataclasses.Field) -> object:  # type: ignore[type-arg]
    if f.default is not dataclasses.MISSING:
        return f.default
    return dataclasses.MISSING


@pytest.mark.parametrize(("node_mod", "core_mod", "core_cls"), PAIRS, ids=[p[2] for p in PAIRS])
def test_node_defaults_are_the_core_defaults(node_mod: str, core_mod: str, core_cls: str) -> None:
    node = importlib.import_module(node_mod).NODE_CONFIG
    core = getattr(importlib.import_module(core_mod), core_cls)
    core_fields = {f.name: f for f in dataclasses.fields(core)}
    checked = 0
    for f in dataclasses.fields(node):
        cf = core_fields.get(f.name)
        if cf is None or (core_cls, f.name) in UNRELATED:
            continue
        a, b = _default(f), _default(cf)
        if b is dataclasses.MISSING:
            continue
        if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
            continue
        assert a == b, f"{node.__name__}.{f.name} = {a!r} but {core_cls}.{f.name} = {b!r}"
        checked += 1
    assert checked or core_cls in ("ExplorerOptions", "RoadmapOptions", "SimOptions"), "no shared field compared"
