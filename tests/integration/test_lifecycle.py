"""The planner and the occupancy mapper are managed (lifecycle) nodes, driven over DDS.

With ``autostart: false`` they wait unconfigured for a lifecycle manager (what Nav2's
lifecycle_manager sends: lifecycle_msgs/ChangeState on ``<node>/change_state``); the test
drives configure, activate, deactivate and cleanup and checks what each state serves. A
configure that cannot load the bundle fails with a message naming it; with autostart it stops
the node (exit code 2) instead of serving without a map.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from conftest import generated_world, solvable_pairs

pytestmark = pytest.mark.ros


def _lifecycle(ros_node: Any, node: str) -> tuple[Any, Any]:
    from lifecycle_msgs.srv import ChangeState, GetState

    return (
        ros_node.create_client(ChangeState, f"{node}/change_state"),
        ros_node.create_client(GetState, f"{node}/get_state"),
    )


def _transition(ros_node: Any, client: Any, transition: int) -> bool:
    from lifecycle_msgs.srv import ChangeState
    from ros_helpers import call

    req = ChangeState.Request()
    req.transition.id = transition
    return bool(call(ros_node, client, req, timeout=60.0).success)


def _state(ros_node: Any, client: Any) -> str:
    from lifecycle_msgs.srv import GetState
    from ros_helpers import call

    return str(call(ros_node, client, GetState.Request()).current_state.label)


def test_the_planner_is_driven_through_its_lifecycle(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from lifecycle_msgs.msg import Transition
    from ros_helpers import call, pose_stamped, wait_for_log, wait_for_service

    from mntf_common.qos import SERVICE
    from mntf_msgs.srv import PlanPath

    world = generated_world(tmp_path, "w", rooms=4, seed=2)
    (a, b, _), *_ = solvable_pairs(world, 1)
    stack = launch_stack(
        ("map_publisher", "planner"),
        world=str(world),
        overrides={"planner": {"mode": "fmm", "autostart": "false"}},
    )
    change, get = _lifecycle(ros_node, "/mntf/planner")
    plan = ros_node.create_client(PlanPath, "/mntf/plan_path", qos_profile=SERVICE)
    for client in (change, get, plan):
        wait_for_service(client)
    request = PlanPath.Request(start=pose_stamped(*a), goal=pose_stamped(*b))

    def code() -> tuple[int, str]:
        r = call(ros_node, plan, request)
        return int(r.error_code), str(r.error_msg)

    assert _state(ros_node, get) == "unconfigured"
    assert code() == (PlanPath.Response.INVALID_PLANNER, "the planner is not active (lifecycle state 'unconfigured')")
    assert _transition(ros_node, change, Transition.TRANSITION_CONFIGURE)
    assert _state(ros_node, get) == "inactive" and code()[0] == PlanPath.Response.INVALID_PLANNER
    assert _transition(ros_node, change, Transition.TRANSITION_ACTIVATE)
    assert _state(ros_node, get) == "active"
    end = time.monotonic() + 30
    while code()[0] != PlanPath.Response.NONE and time.monotonic() < end:  # the map arrives
        time.sleep(0.3)
    assert code() == (PlanPath.Response.NONE, "")
    assert _transition(ros_node, change, Transition.TRANSITION_DEACTIVATE)
    assert _state(ros_node, get) == "inactive" and code()[0] == PlanPath.Response.INVALID_PLANNER
    assert _transition(ros_node, change, Transition.TRANSITION_CLEANUP)
    assert _state(ros_node, get) == "unconfigured"
    assert not _transition(ros_node, change, Transition.TRANSITION_ACTIVATE)  # not from unconfigured
    stack.supervisor.check()  # refused, not crashed (rclpy's own handler raised and killed the node)
    refused = "transition 'activate' refused: not available from state 'unconfigured'"
    assert refused in wait_for_log(Path(stack.options.log_dir) / "planner.log", refused)


def test_configure_fails_on_a_missing_bundle_with_its_name(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from lifecycle_msgs.msg import Transition
    from ros_helpers import wait_for_log, wait_for_service

    missing = tmp_path / "no_such_bundle"
    managed = launch_stack(("planner",), overrides={"planner": {"autostart": "false", "bundle": str(missing)}})
    change, get = _lifecycle(ros_node, "/mntf/planner")
    wait_for_service(change)
    assert not _transition(ros_node, change, Transition.TRANSITION_CONFIGURE)
    assert _state(ros_node, get) == "unconfigured"
    failed = f"configure failed: bundle '{missing}' not loaded"
    assert failed in wait_for_log(Path(managed.options.log_dir) / "planner.log", failed)
    managed.supervisor.check()  # still running, waiting for a good configuration

    auto = launch_stack(("planner",), namespace="auto", overrides={"planner": {"bundle": str(missing)}})
    end = time.monotonic() + 60
    while time.monotonic() < end and not auto.supervisor.poll_dead():
        time.sleep(0.2)
    assert auto.supervisor.poll_dead() == [("planner", 2)]
    text = wait_for_log(Path(auto.options.log_dir) / "planner.log", "planner: configure failed: bundle")
    assert "planner: configure failed: bundle" in text and "Traceback" not in text


def test_the_mapper_maps_only_while_active(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from lifecycle_msgs.msg import Transition
    from nav_msgs.msg import OccupancyGrid
    from ros_helpers import wait_for_service

    from mntf_common.qos import LATCHED

    world = generated_world(tmp_path, "w", rooms=2, seed=3)
    launch_stack(
        ("simulator", "occupancy_mapper"), world=str(world), overrides={"occupancy_mapper": {"autostart": "false"}}
    )
    maps: list[OccupancyGrid] = []
    ros_node.create_subscription(OccupancyGrid, "/map", maps.append, LATCHED)
    change, get = _lifecycle(ros_node, "/occupancy_mapper")
    wait_for_service(change)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.05)

    spin(3.0)  # the simulator sweeps meanwhile
    assert _state(ros_node, get) == "unconfigured" and not maps
    assert _transition(ros_node, change, Transition.TRANSITION_CONFIGURE)
    spin(1.5)
    assert not maps  # inactive: nothing mapped or published
    assert _transition(ros_node, change, Transition.TRANSITION_ACTIVATE)
    end = time.monotonic() + 30
    while not maps and time.monotonic() < end:
        spin(0.2)
    assert maps and any(v == 100 for v in maps[-1].data)
