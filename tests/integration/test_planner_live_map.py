"""The live planner plans on the latest map at once, however far its roadmap trails it.

Room segmenter and planner in their own processes over DDS; the test publishes a building
whose far half is still unexplored, waits for the roadmap, then publishes the whole building.
The planner's roadmap rebuild is held back (``rebuild_period`` 600 s), so only the latest map
itself can make a goal in the newly seen half plannable: it must be, within a few seconds,
checked on that map, and /diagnostics must report how far the roadmap's map trails.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from conftest import building

pytestmark = pytest.mark.ros


def test_goal_in_newly_mapped_space_is_planned_before_the_roadmap_catches_up(  # type: ignore[no-untyped-def]
    launch_stack, ros_node, tmp_path: Path
) -> None:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import OccupancyGrid
    from ros_helpers import call, pose_stamped, wait_for_service

    from mntf_common.conversions import grid_to_msg, path_from_msg
    from mntf_common.core.grid import UNKNOWN, GridMap
    from mntf_common.core.world import load_world
    from mntf_common.qos import LATCHED, RELIABLE
    from mntf_msgs.srv import PlanPath
    from mntf_planner.core.clearance import ClearanceMap, path_is_safe

    grid = load_world(building("house")).grid
    half = grid.cols // 2
    data = grid.data.copy()
    data[:, half:] = UNKNOWN
    partial = GridMap(data, grid.resolution, grid.origin_x, grid.origin_y)
    launch = launch_stack(
        ("room_segmenter", "planner"),
        overrides={"planner": {"rebuild_period": "600.0"}},
    )
    map_pub = ros_node.create_publisher(OccupancyGrid, "/map", LATCHED)
    diag: dict[str, str] = {}

    def take(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith("planner: planning"):
                diag.clear()
                diag.update({kv.key: kv.value for kv in st.values})

    ros_node.create_subscription(DiagnosticArray, "/diagnostics", take, RELIABLE)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.05)

    end = time.monotonic() + 30
    while map_pub.get_subscription_count() < 2 and time.monotonic() < end:
        spin(0.1)
    map_pub.publish(grid_to_msg(partial, ros_node.get_clock().now().to_msg()))

    roomy = ClearanceMap(grid, 0.30).fits(0.5)
    cells = np.argwhere(roomy)
    left = cells[cells[:, 1] < half - 10]
    right = cells[cells[:, 1] > half + 10]
    start = tuple(float(v) for v in grid.cell_to_world(*left[0]))
    near = tuple(float(v) for v in grid.cell_to_world(*left[len(left) // 2]))
    far = tuple(float(v) for v in grid.cell_to_world(*right[len(right) // 2]))
    client = ros_node.create_client(PlanPath, "/mntf/plan_path")
    wait_for_service(client, supervisor=launch.supervisor)

    def plan(goal: tuple[float, float]) -> PlanPath.Response:
        req = PlanPath.Request()
        req.start, req.goal = pose_stamped(*start), pose_stamped(*goal)
        return call(ros_node, client, req)

    # The roadmap of the partial map: a route through its rooms.
    end = time.monotonic() + 60
    res = plan(near)
    while not res.room_sequence and time.monotonic() < end:
        spin(0.5)
        res = plan(near)
    assert res.error_code == PlanPath.Response.NONE and res.room_sequence, res.error_msg
    assert plan(far).error_code == PlanPath.Response.GOAL_UNKNOWN

    map_pub.publish(grid_to_msg(grid, ros_node.get_clock().now().to_msg()))
    end = time.monotonic() + 10
    res = plan(far)
    while res.error_code != PlanPath.Response.NONE and time.monotonic() < end:
        spin(0.2)
        res = plan(far)
    assert res.error_code == PlanPath.Response.NONE, res.error_msg
    # Planned on the whole latest map (the old roadmap does not cover the goal) and safe there.
    assert res.planner == "fmm" and list(res.room_sequence) == []
    assert path_is_safe(ClearanceMap(grid, 0.30), path_from_msg(res.path))
    # The roadmap still routes what its own map covers.
    assert plan(near).room_sequence
    end = time.monotonic() + 15
    while float(diag.get("roadmap_map_lag_s", "0") or 0) <= 0.0 and time.monotonic() < end:
        spin(0.5)
    assert float(diag["roadmap_map_lag_s"]) > 0.0, diag
    assert float(diag["roadmap_build_s"]) > 0.0, diag
    # Its memory, as the kernel counts it, and the encoder tables within their budget.
    assert 50.0 < float(diag["resident_mb"]) <= float(diag["resident_peak_mb"]) < 4096.0, diag
    assert 0.0 <= float(diag["encoder_tables_mb"]) <= float(diag["encoder_tables_budget_mb"]), diag
    launch.supervisor.check()
