"""Every value of a parameter file reaches its node, in the stack's namespaces and under --ns.

Each node is started through the product's launcher with a parameter file (``/**/<node>:``
sections) in which every declared parameter differs from its default; every parameter is read
back over the node's own ``get_parameters`` service, and the first that differs fails the test.
The same with the launch namespace ``robot1``. A file with an unknown key or a value outside a
declared range makes the node exit at start with one line naming the key.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import time
import typing
from pathlib import Path
from typing import Any

import pytest
import yaml

from mntf_bringup.core.stack import load_stack

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[2]
STACK = load_stack(ROOT / "mntf_bringup" / "config" / "stack.yaml")


def _special(tmp: Path) -> dict[tuple[str, str], Any]:
    """Values that must name something real (a world, a bag) or one of a few choices."""
    from mntf_bringup import paths

    world = str(paths.default_world().resolve())  # what the launcher passes, resolved
    return {
        ("simulator", "world"): world,
        ("simulator", "start_x"): 3.0,
        ("simulator", "start_y"): 3.0,
        ("simulator", "real_time_factor"): 1.5,
        ("map_publisher", "yaml_filename"): world,
        ("recorder", "output"): str(tmp / "bag"),
        ("recorder", "topics"): ["/odom", "/tf"],
        ("player", "bag"): str(ROOT / "bags" / "sample_default"),
        ("player", "remap"): ["/odom:=/odom_replayed"],
        ("player", "topics"): ["/odom"],
        ("planner", "mode"): "fmm",
        ("planner", "bundle"): str(tmp / "no_bundle"),
        ("planner", "weights_dir"): str(tmp / "received"),
        ("planner", "save_root"): str(tmp / "saves"),
        ("planner", "device"): "cpu:0",
        ("trainer", "model_dir"): str(tmp / "models"),
        ("trainer", "device"): "cpu:0",
        ("room_segmenter", "estimate"): "euclidean",
        ("explorer", "rank_views"): "length",
    }


def _other(node: str, f: dataclasses.Field, hint: Any, special: dict) -> Any:  # type: ignore[type-arg]
    """A valid value of ``f`` other than its default."""
    if (node, f.name) in special:
        return special[(node, f.name)]
    d, lo, hi = f.default, f.metadata.get("lo"), f.metadata.get("hi")
    if hint is bool:
        return not d
    if hint is str:
        return f"{d}_x" if d else "x"
    if hint in (tuple[str, ...],):
        return ["a", "b"]
    if hint in (tuple[float, ...], tuple[int, ...]):
        return [v + 1 for v in d] if d else [1]
    if hint is int:
        top = int(hi) if hi is not None else d + 10
        v = min(top, d + 1) if d + 1 <= top else d - 1
        return v if lo is None or v >= lo else int(lo)
    assert hint is float, (node, f.name, hint)
    if isinstance(d, float) and math.isnan(d):
        return 1.0
    low = lo if lo is not None else d - 1.0
    high = hi if hi is not None else d + 1.0
    v = d + 0.1 * (min(high, d + 10.0) - d) if d < high else d - 0.1 * (d - max(low, d - 10.0))
    return float(round(v, 6)) if round(v, 6) != d else float(v)


def _plan(tmp: Path) -> tuple[dict[str, dict[str, Any]], Path]:
    special = _special(tmp)
    sections: dict[str, Any] = {}
    wanted: dict[str, dict[str, Any]] = {}
    for node in STACK.nodes.values():
        module = importlib.import_module(f"{node.package}.nodes.{node.name}_node")
        cls = module.NODE_CONFIG
        hints = typing.get_type_hints(cls)
        values = {f.name: _other(node.name, f, hints[f.name], special) for f in dataclasses.fields(cls)}
        for f in dataclasses.fields(cls):
            d = list(f.default) if isinstance(f.default, tuple) else f.default
            assert values[f.name] != d or (isinstance(d, float) and math.isnan(d)), (node.name, f.name)
        sections[f"/**/{node.name}"] = {"ros__parameters": values}
        wanted[node.name] = values
    path = tmp / "params.yaml"
    path.write_text(yaml.safe_dump(sections))
    return wanted, path


def _read_back(ros_node, fqn: str, names: list[str], supervisor) -> dict[str, Any]:  # type: ignore[no-untyped-def]
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    from ros_helpers import call, wait_for_service

    client = ros_node.create_client(GetParameters, f"{fqn}/get_parameters")
    try:
        wait_for_service(client, timeout=60, supervisor=supervisor)
        req = GetParameters.Request(names=names)
        resp = call(ros_node, client, req, timeout=30)
        return {n: parameter_value_to_python(v) for n, v in zip(names, resp.values, strict=True)}
    finally:
        ros_node.destroy_client(client)


# Node groups started together (the simulator and the player would both publish /odom).
GROUPS = (
    ("simulator", "occupancy_mapper", "room_segmenter", "trainer", "planner", "explorer"),
    ("map_publisher", "recorder"),
    ("player",),
)


@pytest.mark.parametrize("ns", ["", "robot1"])
def test_every_value_of_a_parameter_file_reaches_its_node(launch_stack, ros_node, tmp_path: Path, ns: str) -> None:  # type: ignore[no-untyped-def]
    wanted, params = _plan(tmp_path)
    assert {n for g in GROUPS for n in g} == set(STACK.nodes)
    for group in GROUPS:
        # map_publisher requires --world, which the launcher passes as yaml_filename: the same file.
        world = wanted["map_publisher"]["yaml_filename"] if "map_publisher" in group else ""
        launch = launch_stack(group, namespace=ns, world=world, params_files=(str(params),))
        for name in group:
            node = STACK.nodes[name]
            fqn = "/" + "/".join(p for p in (ns, node.namespace, name) if p)
            got = _read_back(ros_node, fqn, list(wanted[name]), launch.supervisor)
            for key, want in wanted[name].items():
                value = list(got[key]) if isinstance(got[key], (list, tuple)) else got[key]
                assert value == want, f"{fqn}: parameter {key} is {got[key]!r}, the file says {want!r}"
        launch.__exit__(None, None, None)


@pytest.mark.parametrize(
    ("content", "problem"),
    [
        ({"robot_radius": 0.42, "robot_radus": 0.3}, "unknown parameter robot_radus"),
        ({"timeout": -5.0}, "parameter 'timeout'"),
        ({"worker_threads": "four"}, "parameter 'worker_threads'"),
    ],
)
def test_a_bad_parameter_file_stops_the_node_at_start_naming_the_key(
    tmp_path: Path, content: dict, problem: str
) -> None:
    import os
    import subprocess

    from mntf_bringup import paths

    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump({"/**/planner": {"ros__parameters": content}}))
    exe = str(paths.executable("mntf_planner", "planner"))
    r = subprocess.run(
        [exe, "--ros-args", "-r", "__node:=planner", "-r", "__ns:=/mntf", "--params-file", str(f)],
        capture_output=True,
        text=True,
        timeout=60,
        env=os.environ.copy(),
    )
    out = r.stdout + r.stderr
    assert r.returncode == 2, out
    assert problem in out and "Traceback" not in out, out


def test_robot_radius_from_a_copied_yaml_reaches_the_namespaced_planner(launch_stack, ros_node, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The issue's own steps: copy planner.yaml, change robot_radius, start as mntf launch does."""
    raw = yaml.safe_load((ROOT / "mntf_planner" / "config" / "planner.yaml").read_text())
    raw["/**/planner"]["ros__parameters"]["robot_radius"] = 0.42
    mine = tmp_path / "my_planner.yaml"
    mine.write_text(yaml.safe_dump(raw))
    launch = launch_stack(("planner",), params_files=(str(mine),))
    got = _read_back(ros_node, "/mntf/planner", ["robot_radius"], launch.supervisor)
    assert got["robot_radius"] == 0.42


def _set(ros_node, fqn: str, name: str, value: Any, supervisor) -> Any:  # type: ignore[no-untyped-def]
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from ros_helpers import call, wait_for_service

    client = ros_node.create_client(SetParameters, f"{fqn}/set_parameters")
    try:
        wait_for_service(client, timeout=60, supervisor=supervisor)
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return call(ros_node, client, req, timeout=30).results[0]
    finally:
        ros_node.destroy_client(client)


def test_live_parameters_take_effect_and_the_rest_are_refused_with_a_reason(
    launch_stack, ros_node, tmp_path: Path
) -> None:  # type: ignore[no-untyped-def]
    import numpy as np
    from conftest import generated_world
    from ros_helpers import call, pose_stamped, wait_for_service

    from mntf_common.core.world import load_world
    from mntf_msgs.srv import PlanPath
    from mntf_planner.core.clearance import ClearanceMap

    world = generated_world(tmp_path, "w", rooms=3, seed=1)
    launch = launch_stack(("map_publisher", "planner", "occupancy_mapper", "explorer"), world=str(world))
    sup = launch.supervisor
    # Planner: robot_radius and timeout change the next answers.
    grid = load_world(world).grid
    cmap = ClearanceMap(grid, 0.30)
    ok, wide = cmap.fits(0.33), cmap.fits(0.45)
    tight = np.argwhere(ok & ~wide)
    roomy = np.argwhere(cmap.fits(1.0))
    start = tuple(float(v) for v in grid.cell_to_world(*tight[len(tight) // 2]))
    goal = tuple(float(v) for v in grid.cell_to_world(*roomy[len(roomy) // 2]))
    client = ros_node.create_client(PlanPath, "/mntf/plan_path")
    wait_for_service(client, supervisor=sup)

    def plan():  # type: ignore[no-untyped-def]
        req = PlanPath.Request(start=pose_stamped(*start), goal=pose_stamped(*goal))
        end = time.monotonic() + 30
        while True:
            r = call(ros_node, client, req)
            if r.error_code != PlanPath.Response.INVALID_PLANNER or time.monotonic() > end:
                return r
            time.sleep(0.2)

    assert plan().error_code == PlanPath.Response.NONE
    assert _set(ros_node, "/mntf/planner", "robot_radius", 0.45, sup).successful
    r = plan()  # the start is too close to a wall for 0.45 m
    assert r.error_code in (PlanPath.Response.START_OCCUPIED, PlanPath.Response.NO_VALID_PATH), (
        r.error_code,
        r.error_msg,
    )
    assert _read_back(ros_node, "/mntf/planner", ["robot_radius"], sup)["robot_radius"] == 0.45
    assert _set(ros_node, "/mntf/planner", "robot_radius", 0.30, sup).successful
    assert plan().error_code == PlanPath.Response.NONE
    assert _set(ros_node, "/mntf/planner", "grid_coarse_cells", 0, sup).successful
    assert _read_back(ros_node, "/mntf/planner", ["grid_coarse_cells"], sup)["grid_coarse_cells"] == 0
    assert plan().error_code == PlanPath.Response.NONE
    assert not _set(ros_node, "/mntf/planner", "grid_coarse_cells", -1, sup).successful
    refused = _set(ros_node, "/mntf/planner", "mode", "fmm", sup)
    assert not refused.successful and "read-only" in refused.reason, refused.reason
    out_of_range = _set(ros_node, "/mntf/planner", "timeout", -1.0, sup)
    assert not out_of_range.successful and out_of_range.reason
    # Mapper thresholds and explorer speeds: accepted and read back; geometry refused.
    assert _set(ros_node, "/occupancy_mapper", "p_hit", 0.8, sup).successful
    assert _read_back(ros_node, "/occupancy_mapper", ["p_hit"], sup)["p_hit"] == 0.8
    bad = _set(ros_node, "/occupancy_mapper", "p_miss", 0.49, sup)
    assert bad.successful  # still below 0.5 and above p_min
    bad = _set(ros_node, "/occupancy_mapper", "z_max", 0.05, sup)
    assert not bad.successful and "z_min must lie below z_max" in bad.reason, bad.reason
    assert not _set(ros_node, "/occupancy_mapper", "resolution", 0.1, sup).successful
    assert _set(ros_node, "/mntf/explorer", "max_vx", 0.4, sup).successful
    assert _set(ros_node, "/mntf/explorer", "plan_margin", 0.2, sup).successful
    assert _read_back(ros_node, "/mntf/explorer", ["max_vx", "plan_margin"], sup) == {"max_vx": 0.4, "plan_margin": 0.2}
    assert not _set(ros_node, "/mntf/explorer", "robot_radius", 0.5, sup).successful
    sup.check()
