"""Two real nodes over DDS: map_publisher publishes a shared world, planner serves plans.

A test client in this process receives the latched map (a message exchange across processes)
and calls PlanPath and GetPlan; each bad request gets its own error code.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import building
from ros_helpers import call, wait_for_message, wait_for_service
from ros_helpers import pose_stamped as _pose

from mntf_common.conversions import grid_from_msg, path_from_msg
from mntf_common.core.world import load_world
from mntf_planner.core.clearance import ClearanceMap, path_is_safe

pytestmark = pytest.mark.ros


def test_map_and_plans_over_dds(launch_stack, ros_node) -> None:  # type: ignore[no-untyped-def]
    from nav_msgs.msg import OccupancyGrid
    from nav_msgs.srv import GetPlan

    from mntf_common.qos import LATCHED
    from mntf_msgs.srv import PlanPath

    world = building("house")
    launch = launch_stack(("known_map",), world=str(world))
    # Every node process runs confined to loopback in this run's domain.
    for proc in launch.supervisor._procs.values():
        environ: list[bytes] = [b""]
        end = time.monotonic() + 10
        while environ == [b""] and time.monotonic() < end:  # empty until the child has exec'd
            environ = Path(f"/proc/{proc.popen.pid}/environ").read_bytes().split(b"\0")
            time.sleep(0.05)
        assert b"ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in environ
        assert f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}".encode() in environ

    msg = wait_for_message(ros_node, OccupancyGrid, "/map", LATCHED, supervisor=launch.supervisor)
    truth = load_world(world).grid
    assert np.array_equal(grid_from_msg(msg).data, truth.data)

    client = ros_node.create_client(PlanPath, "/mntf/plan_path")
    wait_for_service(client, supervisor=launch.supervisor)
    cmap = ClearanceMap(truth, 0.30)
    cells = np.argwhere(cmap.safe)
    rng = np.random.default_rng(7)

    def request(start, goal, frame="map"):  # type: ignore[no-untyped-def]
        req = PlanPath.Request()
        req.start, req.goal = _pose(*start, frame=frame), _pose(*goal)
        return call(ros_node, client, req)

    # Wait until the planner has the latched map (it may join after the client does).
    first = tuple(float(v) for v in truth.cell_to_world(*cells[0]))
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        r = request(first, first)
        if r.error_code != PlanPath.Response.INVALID_PLANNER:
            break
        time.sleep(0.2)
    assert r.error_code != PlanPath.Response.INVALID_PLANNER, "the planner never received the map"
    valid = 0
    good_pair = None
    for _ in range(8):
        a, b = cells[rng.integers(len(cells), size=2)]
        s = tuple(float(v) for v in truth.cell_to_world(*a))
        g = tuple(float(v) for v in truth.cell_to_world(*b))
        r = request(s, g)
        if r.error_code == PlanPath.Response.NO_VALID_PATH:
            continue  # a pocket of the plan that no safe route reaches
        assert r.error_code == PlanPath.Response.NONE, r.error_msg
        pts = path_from_msg(r.path)
        assert r.path.header.frame_id == "map"
        assert path_is_safe(cmap, pts)
        assert np.allclose(pts[0], s) and np.allclose(pts[-1], g)
        assert r.path_length == pytest.approx(float(np.hypot(*np.diff(pts, axis=0).T).sum()), rel=1e-6)
        assert r.planning_time > 0
        valid += 1
        good_pair = (s, g)
    assert valid >= 5

    free = tuple(float(v) for v in truth.cell_to_world(*cells[len(cells) // 2]))
    wall = tuple(float(v) for v in truth.cell_to_world(*np.argwhere(truth.data == 100)[0]))
    unknown = tuple(float(v) for v in truth.cell_to_world(*np.argwhere(truth.data < 0)[0]))
    R = PlanPath.Response
    cases = [
        ((-50.0, 1.0), free, "map", R.START_OUTSIDE_MAP),
        (free, (1e4, 1.0), "map", R.GOAL_OUTSIDE_MAP),
        (wall, free, "map", R.START_OCCUPIED),
        (free, wall, "map", R.GOAL_OCCUPIED),
        (unknown, free, "map", R.START_UNKNOWN),
        ((math.nan, 1.0), free, "map", R.INVALID_REQUEST),
        (free, free, "odom", R.TF_ERROR),
    ]
    for s, g, frame, code in cases:
        r = request(s, g, frame)
        assert r.error_code == code, (s, g, frame, r.error_code, r.error_msg)
        assert r.error_msg and len(r.path.poses) == 0

    gp = ros_node.create_client(GetPlan, "/mntf/get_plan")
    wait_for_service(gp, supervisor=launch.supervisor)
    req = GetPlan.Request()
    assert good_pair is not None
    req.start, req.goal = _pose(*good_pair[0]), _pose(*good_pair[1])
    r = call(ros_node, gp, req)
    assert len(r.plan.poses) >= 2
    assert path_is_safe(cmap, path_from_msg(r.plan))
    req.goal = _pose(*wall)
    assert len(call(ros_node, gp, req).plan.poses) == 0  # GetPlan: failure is an empty plan
    launch.supervisor.check()  # nothing died along the way
