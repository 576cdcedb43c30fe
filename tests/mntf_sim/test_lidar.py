"""Simulated PandarXT-16: layout, channel geometry, and exact ray casting on real plans."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SHARED_WORLD_NAMES, shared_world

from mntf_common.core.grid import OCCUPIED, GridMap
from mntf_common.core.world import load_world
from mntf_sim.core.heights import load_heights
from mntf_sim.core.lidar import ELEVATIONS_DEG, POINT_DTYPE, LidarOptions, Scene, cast_2d, sweep


def scene_of(grid: GridMap, height: float = 2.5) -> Scene:
    return Scene(grid, load_heights(grid, None, height))


def test_layout_matches_the_hesai_driver() -> None:
    assert [POINT_DTYPE.fields[n][1] for n in ("x", "y", "z", "intensity", "ring", "timestamp")] == [
        0,
        4,
        8,
        12,
        16,
        18,
    ]
    assert POINT_DTYPE.itemsize == 26
    assert LidarOptions().points_per_sweep == 32000
    assert ELEVATIONS_DEG[0] == 15.0 and ELEVATIONS_DEG[-1] == -15.0 and len(ELEVATIONS_DEG) == 16


def test_diagonal_one_cell_wall_stops_every_ray() -> None:
    n = 80
    data = np.zeros((n, n), np.int8)
    for i in range(n):
        data[i, n - 1 - i] = OCCUPIED  # anti-diagonal wall, cells touching only at corners
    grid = GridMap(data, 0.05, 0.0, 0.0)
    sc = scene_of(grid)
    # Rays from the lower-left half towards the wall at many angles, including exactly 45 deg
    # through the corners where two wall cells touch.
    origin = (0.5 * 0.05 * n * 0.5, 0.5 * 0.05 * n * 0.5)
    angles = np.radians(np.linspace(0.5, 89.5, 720))
    angles = np.concatenate([angles, [math.pi / 4]])
    ray, dist, _ = cast_2d(sc, origin, angles, 100.0)
    assert set(np.unique(ray)) == set(range(len(angles)))
    first = np.full(len(angles), np.inf)
    np.minimum.at(first, ray, dist)
    # The wall is the line x + y = n * res (within one cell): no ray gets beyond it.
    hit = np.array(origin)[None, :] + first[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    assert np.all(hit.sum(axis=1) <= n * 0.05 + 0.05 * 1.01)


def test_floor_returns_and_heights() -> None:
    data = np.zeros((200, 200), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    grid = GridMap(data, 0.05, 0.0, 0.0)
    opts = LidarOptions(azimuth_step_deg=1.0)
    pts = sweep(scene_of(grid), (5.0, 5.0, 0.0), opts, 100.0, np.random.default_rng(0))
    ring = pts["ring"]
    # The steepest downward channel hits the floor at mount_z / tan(15 deg) ~ 2.05 m.
    low = pts[ring == 15]
    d = np.hypot(low["x"], low["y"])
    assert np.allclose(low["z"], -opts.mount_z, atol=1e-4)
    assert np.allclose(d, opts.mount_z / math.tan(math.radians(15)), atol=1e-3)
    # Upward channels hit the 2.5 m walls at most at wall height.
    up = pts[ring == 0]
    assert np.nanmax(up["z"] + opts.mount_z) <= 2.5 + 1e-3
    assert pts["timestamp"].min() == pytest.approx(100.0)
    assert pts["timestamp"].max() < 100.1


@pytest.mark.parametrize("name", SHARED_WORLD_NAMES)
def test_no_point_behind_a_wall(name: str) -> None:
    w = load_world(shared_world(name))
    grid = w.grid
    sc = Scene(grid, load_heights(grid, w.yaml_path, 2.5))
    opts = LidarOptions(azimuth_step_deg=0.72)
    rng = np.random.default_rng(1)
    free = np.argwhere(grid.data == 0)
    solid = sc.heights > 0
    for _ in range(3):
        r, c = free[rng.integers(len(free))]
        x, y = (float(v) for v in grid.cell_to_world(r, c))
        yaw = float(rng.uniform(-math.pi, math.pi))
        pts = sweep(sc, (x - math.cos(yaw) * opts.mount_x, y - math.sin(yaw) * opts.mount_x, yaw), opts, 0.0, rng)
        ok = np.isfinite(pts["x"])
        assert ok.mean() > 0.9
        p = pts[ok]
        ang = np.arctan2(p["y"], p["x"]).astype(float) + yaw
        d = np.hypot(p["x"], p["y"]).astype(float)
        # March each return's horizontal ray up to just before its hit: never inside a solid cell.
        ts = np.linspace(0.0, 1.0, 400)[None, :] * np.maximum(d - 0.002, 0.0)[:, None]
        sx = x + ts * np.cos(ang)[:, None]
        sy = y + ts * np.sin(ang)[:, None]
        rr, cc = grid.world_to_cell(sx, sy)
        assert not solid[rr, cc].any(), "a ray passed through a wall"
        # Non-floor returns end in (or on the face of) a solid cell.
        wall = p["z"] > -opts.mount_z + 1e-3
        ex = x + (d[wall] + 0.002) * np.cos(ang[wall])
        ey = y + (d[wall] + 0.002) * np.sin(ang[wall])
        er, ec = grid.world_to_cell(ex, ey)
        assert solid[er, ec].mean() > 0.99
