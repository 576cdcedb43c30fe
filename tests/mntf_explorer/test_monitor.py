"""The collision monitor (explorer core, no ROS), closed-loop against the simulator's body.

The body (mntf_sim) refuses a step into a cell where the disc does not fit, the rule the
planner's checker uses; the monitor must never command one, also where a path planned at the
bare radius passes a doorway with a centimetre or two to spare.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import shared_world

from mntf_common.core.grid import OCCUPIED, GridMap
from mntf_common.core.world import load_world
from mntf_explorer.core.follower import FollowerOptions, PathFollower
from mntf_explorer.core.monitor import MonitorOptions, Verdict, arc_verdict, monitored_command
from mntf_explorer.core.session import SessionOptions
from mntf_planner.core.clearance import ClearanceMap, centre_if_tight, densify, path_is_safe
from mntf_planner.core.fmm import plan_fmm
from mntf_planner.errors import PlanningError
from mntf_sim.core.robot import Body, RobotOptions

RES = 0.05


def _doorway(gap_cells: int, jamb_shift: int = 0) -> GridMap:
    """A 6 x 6 m room split by a wall at y = 3 m with a doorway of ``gap_cells`` cells; the
    right jamb ``jamb_shift`` cells lower than the wall (a jamb the mapper saw thicker)."""
    data = np.zeros((120, 120), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    left = 60 - gap_cells // 2
    data[59:61, :left] = OCCUPIED
    data[59:61, left + gap_cells :] = OCCUPIED
    if jamb_shift:
        data[59 - jamb_shift : 59, left + gap_cells : left + gap_cells + 1] = OCCUPIED
    return GridMap(data, RES, 0.0, 0.0)


def _drive(
    grid: GridMap, path: np.ndarray, start_yaw: float, follow: FollowerOptions, seconds: float = 60.0
) -> tuple[Body, bool]:
    """Follow ``path`` through the monitor at 10 Hz on a body stepped at 50 Hz, the rates of
    the stack's defaults; the monitor sees the pose one physics step old (odometry's latency)."""
    cmap = ClearanceMap(grid, 0.35)
    body = Body(grid, (path[0, 0], path[0, 1], start_yaw), RobotOptions())
    follower = PathFollower(path, follow)
    opts = MonitorOptions()
    seen = (body.state.x, body.state.y, body.state.yaw)
    for k in range(int(seconds * 50)):
        if k % 5 == 0:
            vx, wz, done = monitored_command(follower, seen, cmap, opts)
            if done:
                return body, True
            body.command(vx, 0.0, wz)
        seen = (body.state.x, body.state.y, body.state.yaw)
        body.step(0.02)
    return body, False


@pytest.mark.parametrize("gap_cells", [13, 14, 15])
@pytest.mark.parametrize("approach", [-1.2, -0.6, 0.0, 0.6, 1.2])  # [m] lateral start offset
@pytest.mark.parametrize("jamb_shift", [0, 2])
def test_a_tight_doorway_is_passed_without_a_refused_step(gap_cells: int, approach: float, jamb_shift: int) -> None:
    grid = _doorway(gap_cells, jamb_shift)
    bare = ClearanceMap(grid, 0.30)
    # A path through the doorway's middle cell column, bending there: what a plan at the bare
    # radius looks like, with the bend pure pursuit cuts across towards a jamb.
    mid = (60 + (gap_cells % 2) * 0.5) * RES
    path = densify(np.array([[mid + approach, 1.0], [mid, 2.7], [mid, 3.3], [mid - approach, 5.0]]), 0.05)
    assert path_is_safe(bare, path), "the test's path must pass the planner's checker"
    body, arrived = _drive(grid, path, math.pi / 2, FollowerOptions())
    assert body.collisions == 0
    assert arrived


@pytest.mark.parametrize("offset", [-0.01, -0.005, 0.0, 0.005, 0.01, 0.02])  # [m] start beside the plan
@pytest.mark.parametrize("max_vx", [0.5, 0.7])  # [m/s]
def test_the_kth_passage_where_a_plan_at_the_bare_radius_touched_the_jamb(offset: float, max_vx: float) -> None:
    # kth_50052751 at (12.3, 6.8) m: a plan the explorer's margin ladder asked at the bare
    # radius (its first five poses), which passes a jamb corner with 1 cm to spare. Pure
    # pursuit at 0.5 m/s put the body 7 mm below the plan there, into the corner cell's
    # neighbour where the body does not fit, which arcs sampled half a cell apart missed.
    grid = load_world(shared_world("kth_50052751")).grid
    a, b = np.array([13.96, 6.407]), np.array([12.225, 6.825])
    d = (b - a) / np.linalg.norm(b - a)
    start = a + offset * np.array([-d[1], d[0]])
    path = np.array([start, b, [10.225, 6.825], [9.925, 6.525], [9.925, 6.325]])
    assert path_is_safe(ClearanceMap(grid, 0.30), path)
    body, arrived = _drive(grid, path, math.atan2(d[1], d[0]), FollowerOptions(max_vx=max_vx), seconds=30.0)
    assert body.collisions == 0
    assert arrived


def test_paths_planned_at_the_bare_radius_on_a_real_plan_are_driven_to_their_end() -> None:
    # The margin ladder's last rung on kth_50052751: grid paths at the bare radius between
    # random cells, driven as the explorer drives them (centred where within the margin).
    # The monitor of ed7553e drove 12 of 30 such paths to their end, with 5 refused steps
    # (benchmarks/follow.py --compare).
    grid = load_world(shared_world("kth_50052751")).grid
    plan_map, mon_map = ClearanceMap(grid, 0.30), ClearanceMap(grid, 0.35)
    rng = np.random.default_rng(0)
    free = np.argwhere(plan_map.safe)
    driven = 0
    while driven < 10:
        a, b = free[rng.integers(len(free))], free[rng.integers(len(free))]
        try:
            gp = plan_fmm(
                plan_map, tuple(map(float, grid.cell_to_world(*a))), tuple(map(float, grid.cell_to_world(*b)))
            )
        except PlanningError:
            continue
        if not 5.0 <= gp.length <= 40.0:
            continue
        driven += 1
        path = centre_if_tight(mon_map, gp.points, 0.35, SessionOptions().centre_reach)
        yaw = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
        body, arrived = _drive(grid, path, yaw, FollowerOptions(), seconds=120.0)
        assert body.collisions == 0, f"path {driven}"
        assert arrived, f"path {driven}"


def test_an_arc_clipping_the_corner_of_a_cell_where_the_body_does_not_fit_is_not_clear() -> None:
    # One obstacle cell. The robot's cell, 3 columns right and 6 rows above it, leaves the
    # body 1 cm to spare; the cell west of it 9 mm too few, the one above that 3.9 cm to spare.
    # The robot stands 2 mm below that cell border heading 7 degrees north of west: its arc
    # crosses the border 1.8 cm on, inside the western cell, which samples half a cell apart
    # step over (the simulator's 1 cm steps do not).
    data = np.zeros((60, 60), np.int8)
    data[20, 20] = OCCUPIED
    grid = GridMap(data, RES, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.35)
    opts = MonitorOptions(margin=0.0)
    x0, y0 = 1.15 + 0.0006, 1.35 - 0.0022
    clear = cmap.clearance_at(np.array([[x0, y0], [x0 - 0.02, y0], [x0 - 0.02, y0 + 0.01]]))
    assert clear[0] >= 0.30 > clear[1] and clear[2] >= 0.30
    yaw = math.pi - math.radians(7.0)
    assert arc_verdict(cmap, (x0, y0, yaw), 0.5, 0.0, opts) == Verdict.BLOCKED
    assert arc_verdict(cmap, (x0, y0, math.pi / 2), 0.5, 0.0, opts) == Verdict.CLEAR


def test_a_robot_within_the_radius_may_only_move_away() -> None:
    data = np.zeros((60, 60), np.int8)
    data[:, 20] = OCCUPIED  # a wall at x = 1.0-1.05 m
    cmap = ClearanceMap(GridMap(data, RES, 0.0, 0.0), 0.35)
    opts = MonitorOptions()
    x = 1.05 + 0.27  # within the radius of the wall
    along = arc_verdict(cmap, (x, 1.5, math.pi / 2), 0.3, 0.0, opts)
    away = arc_verdict(cmap, (x, 1.5, 0.0), 0.3, 0.0, opts)
    assert along == Verdict.BLOCKED
    assert away == Verdict.TIGHT


def test_open_space_is_clear_and_a_wall_ahead_slows_then_blocks() -> None:
    data = np.zeros((80, 80), np.int8)
    data[:, 70] = OCCUPIED  # a wall at x = 3.5 m
    grid = GridMap(data, RES, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.35)
    opts = MonitorOptions()
    assert arc_verdict(cmap, (1.0, 2.0, 0.0), 0.7, 0.0, opts) == Verdict.CLEAR
    fast = FollowerOptions(goal_tolerance=0.01, slow_radius=0.01)
    follower = PathFollower(densify(np.array([[1.0, 2.0], [3.2, 2.0]]), 0.05), fast)
    vx, _, _ = monitored_command(follower, (2.7, 2.0, 0.0), cmap, opts)
    assert 0 < vx <= opts.tight_speed  # the full-speed arc would reach the wall: slow
    follower = PathFollower(densify(np.array([[1.0, 2.0], [3.6, 2.0]]), 0.05), fast)
    vx, _, _ = monitored_command(follower, (3.17, 2.0, 0.0), cmap, opts)
    assert vx == 0.0  # the arc would put the body within its radius of the wall
