"""Occupancy mapping core: accuracy against the world, growth, floor and overhead returns."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import shared_world
from scipy import ndimage

from mntf_common.core.world import load_world
from mntf_mapping.core.occupancy import Extrinsics, OccupancyMapper, OccupancyOptions, Pose2D, interpolate_pose
from mntf_sim.core.heights import load_heights
from mntf_sim.core.lidar import LidarOptions, Scene, sweep


def integrate_sweeps(name: str, n: int, step: float = 0.72) -> tuple[OccupancyMapper, object]:
    w = load_world(shared_world(name))
    sc = Scene(w.grid, load_heights(w.grid, w.yaml_path, 2.5))
    lo = LidarOptions(azimuth_step_deg=step)
    ext = Extrinsics(lo.mount_x, lo.mount_y, lo.mount_z, lo.mount_yaw)
    edt = ndimage.distance_transform_edt(w.grid.data == 0) * w.grid.resolution
    cells = np.argwhere(edt > 0.5)
    rng = np.random.default_rng(0)
    m = OccupancyMapper(OccupancyOptions())
    for _ in range(n):
        r, c = cells[rng.integers(len(cells))]
        x, y = (float(v) for v in w.grid.cell_to_world(r, c))
        yaw = float(rng.uniform(-math.pi, math.pi))
        pts = sweep(sc, (x, y, yaw), lo, 0.0, rng)
        m.integrate(
            np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float32), lo.columns, Pose2D(x, y, yaw), ext
        )
    return m, w.grid


@pytest.mark.parametrize("name", ["ipa_office_d", "kth_50052751"])
def test_map_agrees_with_the_world(name: str) -> None:
    m, world = integrate_sweeps(name, 12)
    g = m.grid()
    r0 = int(round((g.origin_y - world.origin_y) / world.resolution))
    c0 = int(round((g.origin_x - world.origin_x) / world.resolution))
    rr, cc = np.nonzero(g.data >= 0)
    truth = world.data[rr + r0, cc + c0]
    mine = g.data[rr, cc]
    ok = ((mine == 0) & (truth == 0)) | ((mine == 100) & (truth != 0))
    assert ok.mean() >= 0.99
    assert ((mine == 0) & (truth >= 50)).sum() == 0  # no wall cell called free


def test_grid_grows_and_keeps_cells() -> None:
    m = OccupancyMapper(OccupancyOptions(initial_size=4.0, chunk=1.0))
    ext = Extrinsics(0.0, 0.0, 0.5, 0.0)
    # One column, one ring, a wall 1.5 m ahead (returns at z = 0 relative height 0.5 m).
    pts = np.array([[1.5, 0.0, 0.0]], np.float32)
    for _ in range(2):  # one miss (p = 0.4) is not yet "free" (p < 0.35); two are
        m.integrate(pts, 1, Pose2D(0.0, 0.0, 0.0), ext)
    g1 = m.grid()
    assert (g1.data == 100).sum() == 1 and (g1.data == 0).sum() > 20
    occ_world = np.argwhere(g1.data == 100)[0]
    wx, wy = g1.cell_to_world(*occ_world)
    m.integrate(np.array([[3.0, 0.0, 0.0]], np.float32), 1, Pose2D(-10.0, -10.0, 0.0), ext)
    g2 = m.grid()
    assert g2.origin_x < g1.origin_x and g2.origin_y < g1.origin_y
    r, c = g2.world_to_cell(wx, wy)
    assert g2.data[int(r), int(c)] == 100  # the old obstacle is still there


def test_floor_and_overhead_returns_make_no_obstacle() -> None:
    m = OccupancyMapper(OccupancyOptions())
    ext = Extrinsics(0.0, 0.0, 0.55, 0.0)
    floor = [2.0, 0.0, -0.55]  # a floor return
    overhead = [2.0, 1.0, 1.9]  # above the band (2.45 m above the floor)
    m.integrate(np.array([floor, overhead], np.float32), 2, Pose2D(0.0, 0.0, 0.0), ext)
    assert (m.grid().data == 100).sum() == 0


def test_bad_sweeps_are_refused_and_inf_is_a_no_return() -> None:
    m = OccupancyMapper(OccupancyOptions())
    with pytest.raises(ValueError, match="do not split"):
        m.integrate(np.zeros((5, 3), np.float32), 2, Pose2D(0, 0, 0), Extrinsics())
    pts = np.array([[np.nan, np.nan, np.nan], [np.inf, 0.0, 0.0]], np.float32)
    pts[~np.all(np.isfinite(pts), axis=1)] = np.nan
    m.integrate(pts, 2, Pose2D(0, 0, 0), Extrinsics())
    assert (m.grid().data == 100).sum() == 0


def test_pose_interpolation() -> None:
    samples = [(0.0, Pose2D(0.0, 0.0, 3.0)), (1.0, Pose2D(1.0, 2.0, -3.0))]
    p = interpolate_pose(samples, 0.5, max_gap=2.0)
    assert p is not None and (p.x, p.y) == (0.5, 1.0)
    assert abs(abs(p.yaw) - math.pi) < 0.2  # through +-pi, not through 0
    assert interpolate_pose(samples, -1.0) is None
    assert interpolate_pose(samples, 5.0, max_gap=2.0) is None
    assert interpolate_pose([(0.0, Pose2D(0, 0, 0)), (3.0, Pose2D(1, 1, 0))], 1.5, max_gap=0.5) is None


def test_score_map_against_itself_and_a_broken_wall() -> None:
    from mntf_mapping.core.evaluate import score_map

    w = load_world(shared_world("ipa_Freiburg52_scan")).grid
    s = score_map(w, w)
    assert s.agreement == 1.0 and s.broken_walls == 0
    data = w.data.copy()
    data[data == 100] = 0  # every wall mapped as free
    s = score_map(w.with_data(data), w)
    assert s.broken_walls == int((w.data == 100).sum()) and s.agreement < 1.0
