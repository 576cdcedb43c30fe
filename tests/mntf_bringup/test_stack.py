"""Stack definition and node command lines (pure)."""

from __future__ import annotations

from pathlib import Path

import pytest

from mntf_bringup.core.stack import StackNode, load_stack, node_command, resolve_selection
from mntf_bringup.errors import StackError
from mntf_bringup.launcher import parse_assignments, parse_remaps

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_stack_loads() -> None:
    stack = load_stack(ROOT / "mntf_bringup" / "config" / "stack.yaml")
    assert {"planner", "map_publisher"} <= set(stack.nodes)
    names = [n.name for n in resolve_selection(stack, ["known_map"])]
    assert names == ["map_publisher", "planner"]
    with pytest.raises(StackError, match="unknown node or preset 'nope'"):
        resolve_selection(stack, ["nope"])


def test_node_command_namespaces_remaps_and_params() -> None:
    node = StackNode(
        name="planner",
        package="mntf_planner",
        namespace="mntf",
        remaps=(("map", "/map"), ("plan", "plan")),
        params=(("bundle", "{bundle}"), ("use_sim_time", "{use_sim_time}")),
    )
    launch = node_command(
        node,
        "/x/planner",
        ("/x/planner.yaml",),
        {"bundle": "", "use_sim_time": "true"},
        "robot1",
        overrides={"robot_radius": "0.25"},
    )
    argv = launch.argv
    assert launch.namespace == "/robot1/mntf"
    assert argv[:2] == ("/x/planner", "--ros-args")
    assert "__node:=planner" in argv and "__ns:=/robot1/mntf" in argv
    assert "map:=/robot1/map" in argv and "plan:=plan" in argv
    assert "use_sim_time:=true" in argv and "robot_radius:=0.25" in argv
    assert not any(a.startswith("bundle:=") for a in argv)  # empty template: not passed
    assert argv[argv.index("--params-file") + 1] == "/x/planner.yaml"


def test_required_arguments() -> None:
    node = StackNode(name="map_publisher", package="p", requires=("world",))
    with pytest.raises(StackError, match="needs --world"):
        node_command(node, "exe", (), {"world": ""})


@pytest.mark.parametrize("bad", ["planner.radius", "radius:=1", ".x:=1"])
def test_bad_assignments(bad: str) -> None:
    with pytest.raises(StackError):
        parse_assignments([bad], "parameter")


def test_assignments_and_remaps() -> None:
    assert parse_assignments(["planner.robot_radius:=0.2"], "p") == {"planner": {"robot_radius": "0.2"}}
    assert parse_remaps(["planner:map:=/other"]) == (("planner", "map", "/other"),)
    with pytest.raises(StackError):
        parse_remaps(["planner:=x"])


def test_bad_stack_file(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text("nodes: {a: {namespace: x}}")
    with pytest.raises(StackError, match="needs a 'package'"):
        load_stack(tmp_path / "s.yaml")
