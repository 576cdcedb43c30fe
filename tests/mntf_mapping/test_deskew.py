"""Deskewing without ROS: column times, per-column poses, and a distorted sweep mapped sharp."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from mntf_common.core.grid import GridMap
from mntf_mapping.core.deskew import column_times
from mntf_mapping.core.occupancy import (
    Extrinsics,
    OccupancyMapper,
    OccupancyOptions,
    Pose2D,
    interpolate_pose,
    interpolate_poses,
)
from mntf_sim.core.lidar import LidarOptions, Scene
from mntf_sim.core.simulation import SimOptions, Simulation


def test_column_times_absolute_relative_and_refused() -> None:
    cols = np.repeat(np.linspace(100.0, 100.099, 4), 3)  # 4 columns of 3 rings, absolute
    assert column_times(cols, 4, 100.0) == pytest.approx(np.linspace(100.0, 100.099, 4))
    rel = np.repeat(np.linspace(0.0, 0.099, 4), 3)  # offsets from the header stamp
    assert column_times(rel, 4, 100.0) == pytest.approx(100.0 + np.linspace(0.0, 0.099, 4))
    assert column_times(np.full(12, 5.0e3), 4, 100.0) is None  # neither near the stamp nor offsets
    assert column_times(np.repeat([100.0, 100.0, 103.0, 100.0], 3), 4, 100.0) is None  # 3 s "sweep"
    assert column_times(np.full(12, np.nan), 4, 100.0) is None
    assert column_times(np.zeros(10), 4, 100.0) is None  # not columns x rings


def test_interpolate_poses_matches_the_single_pose_rule() -> None:
    samples = [(0.02 * i, Pose2D(0.024 * i, 0.0, 0.03 * i)) for i in range(20)]
    times = np.array([0.05, 0.111, 0.3])
    cp = interpolate_poses(samples, times)
    assert cp is not None
    for k, t in enumerate(times):
        one = interpolate_pose(samples, float(t))
        assert one is not None and (cp.x[k], cp.y[k], cp.yaw[k]) == pytest.approx((one.x, one.y, one.yaw))
    assert interpolate_poses(samples, np.array([0.5])) is None  # after the last sample
    gap = samples[:5] + samples[15:]
    assert interpolate_poses(gap, np.array([0.15]), max_gap=0.1) is None


@pytest.mark.parametrize("seed", range(4))
def test_interpolate_poses_in_a_long_history_is_the_whole_history_interpolation(seed: int) -> None:
    rng = np.random.default_rng(seed)
    stamps = np.cumsum(rng.uniform(0.005, 0.03, 2000))  # seconds of 50-100 Hz odometry
    yaws = np.cumsum(rng.normal(0.0, 0.2, 2000))
    wrapped = np.arctan2(np.sin(yaws), np.cos(yaws))
    samples = [(float(t), Pose2D(float(t) * 0.5, np.sin(t), float(w))) for t, w in zip(stamps, wrapped, strict=True)]
    for start in (stamps[0], stamps[700] + 0.001, stamps[-1] - 0.1):
        times = start + np.sort(rng.uniform(0.0, 0.1, 50))
        times = times[times <= stamps[-1]]
        cp = interpolate_poses(samples, times)
        assert cp is not None
        assert cp.x == pytest.approx(np.interp(times, stamps, stamps * 0.5))
        assert cp.y == pytest.approx(np.interp(times, stamps, np.sin(stamps)))
        turn = np.interp(times, stamps, np.unwrap(wrapped)) - cp.yaw  # the same heading
        assert np.allclose(np.cos(turn), 1.0)


def _room() -> Scene:
    data = np.zeros((200, 200), np.int8)  # 10 x 10 m, walls 10 cm thick
    data[:2, :] = data[-2:, :] = data[:, :2] = data[:, -2:] = 100
    data[90:110, 60:62] = 100  # a short wall inside
    grid = GridMap(data, 0.05, 0.0, 0.0)
    return Scene(grid, np.where(data == 100, 2.5, 0.0).astype(np.float32))


def _smear_p95(mapped: GridMap, world: GridMap) -> float:
    dist = ndimage.distance_transform_edt(world.data < 50) * world.resolution
    r, c = np.nonzero(mapped.data == 100)
    xs, ys = mapped.cell_to_world(r, c)
    wr = np.floor((np.asarray(ys) - world.origin_y) / world.resolution).astype(int)
    wc = np.floor((np.asarray(xs) - world.origin_x) / world.resolution).astype(int)
    ok = (wr >= 0) & (wr < 200) & (wc >= 0) & (wc < 200)
    return float(np.percentile(dist[wr[ok], wc[ok]], 95))


def test_a_sweep_taken_while_turning_maps_sharp_only_when_deskewed() -> None:
    scene = _room()
    lidar = LidarOptions(azimuth_step_deg=0.36)
    sim = Simulation(scene, SimOptions(lidar=lidar), start=(4.0, 5.0, 0.0))
    ext = Extrinsics(lidar.mount_x, lidar.mount_y, lidar.mount_z, lidar.mount_yaw)
    sharp, smeared = OccupancyMapper(OccupancyOptions()), OccupancyMapper(OccupancyOptions())
    odometry: list[tuple[float, Pose2D]] = []
    sweeps = 0
    for _ in range(150):  # 3 s turning on the spot at 1.5 rad/s while creeping forward
        sim.body.command(0.3, 0.0, 1.5)
        due = sim.step()
        b = sim.body.state
        odometry.append((sim.time, Pose2D(b.x, b.y, b.yaw)))
        if due and sim.time > 0.5:  # up to speed
            pts = sim.sweep()
            xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float32)
            times = column_times(pts["timestamp"], lidar.columns, sim.sweep_start)
            assert times is not None
            per_column = interpolate_poses(odometry, times)
            at_stamp = interpolate_pose(odometry, sim.sweep_start)
            assert per_column is not None and at_stamp is not None
            sharp.integrate(xyz, lidar.columns, per_column, ext)
            smeared.integrate(xyz, lidar.columns, at_stamp, ext)
            sweeps += 1
    assert sweeps >= 20 and abs(sim.body.state.yaw) > 0.5
    # 8.6 degrees of turn per sweep: 4 m away that is 60 cm of smear without deskewing.
    assert _smear_p95(sharp.grid(), scene.grid) <= 0.06
    assert _smear_p95(smeared.grid(), scene.grid) >= 0.15
    assert math.isfinite(_smear_p95(sharp.grid(), scene.grid))
