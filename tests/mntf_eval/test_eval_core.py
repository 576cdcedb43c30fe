"""mntf_eval's core without ROS: pairs, the validity rule, start, reachable area, coverage and
what of it a robot could map."""

from __future__ import annotations

import numpy as np
import pytest

from mntf_common.core.grid import FREE, OCCUPIED, UNKNOWN, GridMap
from mntf_eval.core.exploration import (
    coverage,
    lattice,
    reachable_free,
    robot_centres,
    start_pose,
    visible_from,
    within,
)
from mntf_eval.core.pairs import sample_pairs, valid_answer
from mntf_eval.errors import EvalError
from mntf_planner.core.clearance import ClearanceMap


def _two_rooms() -> GridMap:
    """A 6 m x 3 m box split by a wall with a 1 m door, and a sealed 1 m x 1 m pocket."""
    data = np.full((60, 140), FREE, np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[:, 60] = OCCUPIED
    data[25:45, 60] = FREE  # the door
    data[:, 120] = OCCUPIED  # the pocket beyond x = 6 m
    return GridMap(data, 0.05, 0.0, 0.0)


def test_pairs_lie_in_the_largest_safe_region_far_enough_apart() -> None:
    grid = _two_rooms()
    cmap = ClearanceMap(grid, 0.30)
    pairs = sample_pairs(cmap, 50, 3, 1.0)
    assert pairs.shape == (50, 2, 2)
    assert np.all(np.hypot(*(pairs[:, 0] - pairs[:, 1]).T) >= 1.0)
    assert np.all(pairs[..., 0] < 6.0)  # never in the pocket
    assert np.array_equal(pairs, sample_pairs(cmap, 50, 3, 1.0))  # seeded
    closed = GridMap(np.full((10, 10), OCCUPIED, np.int8), 0.05, 0.0, 0.0)
    with pytest.raises(EvalError, match="no cell"):
        sample_pairs(ClearanceMap(closed, 0.30), 5, 0, 1.0)


def test_an_answer_counts_only_from_start_to_goal_and_safe() -> None:
    cmap = ClearanceMap(_two_rooms(), 0.30)
    a, b = np.array([1.0, 1.5]), np.array([2.0, 1.5])
    assert valid_answer(cmap, np.array([a, b]), a, b)
    assert not valid_answer(cmap, np.array([a, b + 0.1]), a, b)
    assert not valid_answer(cmap, None, a, b)
    wall = np.array([1.0, 1.5]), np.array([4.0, 0.2])  # crosses the wall away from the door
    assert not valid_answer(cmap, np.array(wall), *wall)


def test_reachable_area_and_coverage() -> None:
    truth = _two_rooms()
    start = (1.0, 1.5)
    reach = reachable_free(truth, start)
    assert reach[30, 30] and reach[30, 100] and not reach[30, 130]  # both rooms, not the pocket
    assert coverage(truth, reach, truth) == 1.0
    half = GridMap(truth.data.copy(), 0.05, 0.0, 0.0)
    half.data[:, 61:] = UNKNOWN
    assert 0.4 < coverage(truth, reach, half) < 0.6


def test_start_is_the_simulators_rule() -> None:
    from mntf_sim.core.simulation import auto_start

    grid = _two_rooms()
    heights = np.where(grid.data != 0, 2.5, 0.0).astype(np.float32)
    assert start_pose(grid, heights) == auto_start(grid, heights, 0.30)[:2]


def _slot_rooms() -> GridMap:
    """Two 3 m x 3 m rooms side by side, joined by a 0.4 m slot in the wall at x = 3 m: the
    coverage denominator holds both, a 0.3 m disc passes the slot nowhere."""
    data = np.full((60, 121), FREE, np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[:, 60] = OCCUPIED
    data[28:36, 60] = FREE  # the slot, y in [1.4, 1.8] m
    return GridMap(data, 0.05, 0.0, 0.0)


def test_the_body_covers_one_room_and_a_scan_sees_into_the_other_through_the_slot() -> None:
    grid = _slot_rooms()
    start = (1.5, 1.5)
    reach = reachable_free(grid, start)
    assert reach[30, 90]  # the far room counts in the denominator
    centres = robot_centres(grid, start, 0.3)
    body = within(grid, centres, 0.3) & reach
    assert body[30, 30] and not body[30, 90] and not centres[30, 60]
    # From just in front of the slot a scan sees a fan of the far room, not all of it.
    seen = visible_from(grid, np.array([[2.9, 1.6]]), 15.0, np.radians(0.5))
    assert seen[30, 90] and not seen[5, 62] and seen.sum() < reach.sum()
    # Nothing is seen through the wall, and from outside free space nothing at all.
    assert not visible_from(grid, np.array([[1.5, 2.8]]), 15.0, np.radians(0.5))[55, 100]
    assert not visible_from(grid, np.array([[3.0, 0.5]]), 15.0, np.radians(0.5)).any()
    # Sensor positions: lattice points within the offset of a reachable centre, none beyond.
    pts = lattice(grid, within(grid, centres, 0.25), 0.5)
    assert len(pts) and np.all(pts[:, 0] < 3.0)
    assert robot_centres(grid, (3.0, 0.5), 0.3).sum() == 0  # a start in the wall fits nowhere
