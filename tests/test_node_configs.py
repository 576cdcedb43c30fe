"""Every node's config/<node>.yaml holds exactly the parameters the node declares.

The declarations come from one frozen dataclass per node (``NODE_CONFIG`` in the node module),
declared by :func:`mntf_common.params.declare_config`; the YAML must list the same keys under
``/**/<node>: ros__parameters:`` (``use_sim_time``, declared by rclpy itself, may be added): the
wildcard makes the file reach the node in any namespace.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from pathlib import Path

import pytest
import yaml

from mntf_bringup.core.stack import load_stack
from mntf_common.params import descriptor_for, parameter_names

ROOT = Path(__file__).resolve().parents[1]
STACK = load_stack(ROOT / "mntf_bringup" / "config" / "stack.yaml")
IMPLEMENTED = [
    n for n in STACK.nodes.values() if (ROOT / n.package / n.package / "nodes" / f"{n.name}_node.py").exists()
]


@pytest.mark.parametrize("node", IMPLEMENTED, ids=lambda n: n.name)
def test_yaml_keys_match_declarations(node) -> None:  # type: ignore[no-untyped-def]
    module = importlib.import_module(f"{node.package}.nodes.{node.name}_node")
    cls = module.NODE_CONFIG
    raw = yaml.safe_load((ROOT / node.package / "config" / f"{node.name}.yaml").read_text())
    key = f"/**/{node.name}"
    assert list(raw) == [key], "the YAML's top key must be /**/<node name>"
    keys = set(raw[key]["ros__parameters"]) - {"use_sim_time"}
    assert keys == set(parameter_names(cls))
    # Every declaration documents itself, and YAML defaults equal the dataclass defaults.
    for f in dataclasses.fields(cls):
        desc = descriptor_for(cls, f.name)
        assert desc.description, f"{f.name} lacks a description"
        default = f.default
        value = raw[key]["ros__parameters"][f.name]
        value = tuple(value) if isinstance(value, list) else value
        if isinstance(default, float) and math.isnan(default):
            assert isinstance(value, float) and math.isnan(value), f.name
        else:
            assert value == default, f.name


def test_every_stack_node_with_a_module_is_checked() -> None:
    assert {n.name for n in IMPLEMENTED} >= {"planner", "map_publisher", "simulator"}
