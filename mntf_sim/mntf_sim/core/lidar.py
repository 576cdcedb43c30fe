"""Simulated Hesai PandarXT-16: exact 2-D grid ray casting lifted to 16 channels in 3-D.

Geometry (design notes section 5): 16 channels at elevations +15, +13, ..., -15 deg (ring 0 is
+15 deg), ``columns = round(360 / azimuth_step)`` azimuths per sweep (0.18 deg -> 2000 columns,
32,000 points), 10 Hz. Points are emitted column-major (``index = column * 16 + ring``) in the
sensor frame (x forward, y left, z up), every ray present: a ray without a return (beyond range,
over every wall, or dropped) has NaN coordinates, so the cloud always has 16 x columns points
and a consumer can recover every ray's direction from its index.

Ray casting is exact on the grid: a ray's horizontal projection is intersected with every
vertical and horizontal cell boundary it crosses (Amanatides-Woo traversal, vectorised over all
columns and done in chunks of distance), and the cell entered at each crossing is tested. A
crossing that passes within ``1e-9`` cells of a cell corner tests every cell meeting at that
corner, so a ray can never slip between two diagonally touching wall cells. In 3-D every
obstacle cell is a column from the floor to its height; a channel hits the first crossed cell
whose column its beam height lies within, or the floor (z = 0) if that comes first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap

ELEVATIONS_DEG: tuple[float, ...] = tuple(15.0 - 2.0 * i for i in range(16))
# Columns cast from one position while the robot moves: 50 columns are 2.5 ms of a 10 Hz sweep,
# 3 mm at 1.2 m/s.
MOTION_GROUP = 50

# Hesai ROS 2 driver point layout (packed, no padding): x y z intensity (float32), ring
# (uint16), timestamp (float64, absolute seconds).
POINT_DTYPE = np.dtype(
    [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "<f4"), ("ring", "<u2"), ("timestamp", "<f8")]
)
assert POINT_DTYPE.itemsize == 26


@dataclass(frozen=True)
class LidarOptions:
    azimuth_step_deg: float = 0.18  # [deg] 0.18 is the real sensor at 10 Hz
    rate_hz: float = 10.0  # [Hz] sweeps per second
    min_range: float = 0.05  # [m]
    max_range: float = 120.0  # [m]
    range_noise_std: float = 0.0  # [m] Gaussian noise on every range
    dropout_prob: float = 0.0  # [1] chance that a return is lost
    mount_x: float = 0.25  # [m] sensor position in base_link
    mount_y: float = 0.0  # [m]
    mount_z: float = 0.55  # [m] above the floor (base_link is on the floor)
    mount_yaw: float = 0.0  # [rad]
    chunk_cells: int = 96  # [cells] distance processed per traversal step (speed only)

    @property
    def columns(self) -> int:
        return max(1, int(round(360.0 / self.azimuth_step_deg)))

    @property
    def points_per_sweep(self) -> int:
        return self.columns * len(ELEVATIONS_DEG)


@dataclass(frozen=True, eq=False)
class Scene:
    """What the LiDAR sees: the grid and an obstacle height per cell [m] (0 = free)."""

    grid: GridMap
    heights: npt.NDArray[np.float32]  # (rows, cols) [m]


def cast_2d(
    scene: Scene,
    origin: tuple[float, float],
    angles: npt.NDArray[np.float64],
    max_range: float,
    chunk_cells: int = 96,
    blocker: tuple[float, float] | None = None,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float32]]:
    """Obstacle-cell crossings of each ray, sorted by ray then distance.

    Returns flat arrays (ray index, distance [m] at which the ray enters the cell, cell height
    [m]). With ``blocker = (z0, slope)`` a ray stops at the first cell at least as high as
    ``z0 + slope * distance`` (the highest beam of a fan with top slope ``slope`` hits it, so
    every lower beam has hit something by then); without it every crossing to ``max_range``
    (or the grid's edge) is returned.
    """
    grid = scene.grid
    res = grid.resolution
    rows, cols = grid.rows, grid.cols
    u0 = (origin[0] - grid.origin_x) / res
    v0 = (origin[1] - grid.origin_y) / res
    n = len(angles)
    dx = np.cos(angles)
    dy = np.sin(angles)
    # Distance (cells) at which each ray leaves the grid.
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(dx > 0, (cols - u0) / dx, np.where(dx < 0, -u0 / dx, np.inf))
        ty = np.where(dy > 0, (rows - v0) / dy, np.where(dy < 0, -v0 / dy, np.inf))
    t_end = np.maximum(np.minimum(np.minimum(tx, ty), max_range / res), 0.0)
    heights = scene.heights
    eps = 1e-9
    out_ray: list[npt.NDArray[np.int64]] = []
    out_t: list[npt.NDArray[np.float64]] = []
    out_h: list[npt.NDArray[np.float32]] = []
    done_rays: list[npt.NDArray[np.int64]] = []
    active = np.arange(n)
    t_a = 0.0
    while len(active):
        t_b = t_a + chunk_cells
        a = active
        for axis in (0, 1):
            d = dx[a] if axis == 0 else dy[a]
            p0 = u0 if axis == 0 else v0
            q0 = v0 if axis == 0 else u0
            dq = dy[a] if axis == 0 else dx[a]
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / d
            moving = np.abs(d) > 1e-12
            # First grid line index crossed in [t_a, t_b): lines k with (k - p0)/d in range.
            pa = p0 + t_a * d
            first = np.where(d > 0, np.floor(pa) + 1, np.ceil(pa) - 1)
            step = np.where(d > 0, 1.0, -1.0)
            k = first[:, None] + step[:, None] * np.arange(chunk_cells + 1)[None, :]
            t = (k - p0) * inv[:, None]
            ok = moving[:, None] & (t >= t_a) & (t < t_b) & (t <= t_end[a][:, None])
            if not ok.any():
                continue
            ri, ci = np.nonzero(ok)
            tk = t[ri, ci]
            kk = k[ri, ci]
            line_cell = (kk - (d[ri] < 0)).astype(np.int64)  # cell entered along this axis
            q = q0 + tk * dq[ri]
            q_lo = np.floor(q - eps).astype(np.int64)
            q_hi = np.floor(q + eps).astype(np.int64)
            if axis == 0:
                r_lo, r_hi, c_lo, c_hi = q_lo, q_hi, line_cell, line_cell
                # At a corner the cells on the near side of the line meet there too.
                c_alt = line_cell - np.where(d[ri] > 0, 1, -1)
            else:
                r_lo, r_hi, c_lo, c_hi = line_cell, line_cell, q_lo, q_hi
                c_alt = line_cell - np.where(d[ri] > 0, 1, -1)

            def look(r: npt.NDArray[np.int64], c: npt.NDArray[np.int64]) -> npt.NDArray[np.float32]:
                inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
                hgt = np.zeros(len(r), np.float32)
                hgt[inside] = heights[r[inside], c[inside]]
                return hgt

            h = np.maximum(look(r_lo, c_lo), look(r_hi, c_hi))
            corner = q_lo != q_hi
            if corner.any():
                # Passing exactly through a corner: the diagonal neighbours meet there as well.
                if axis == 0:
                    h_c = np.maximum(look(q_lo, c_alt), look(q_hi, c_alt))
                else:
                    h_c = np.maximum(look(c_alt, q_lo), look(c_alt, q_hi))
                h = np.where(corner, np.maximum(h, h_c), h)
            hit = h > 0
            out_ray.append(a[ri[hit]])
            out_t.append(tk[hit] * res)
            out_h.append(h[hit])
            if blocker is not None:
                z0, slope = blocker
                blocking = hit & (h >= z0 + slope * tk * res)
                done_rays.append(a[ri[blocking]])
        t_a = t_b
        keep = t_end[active] > t_a
        if done_rays:
            keep &= ~np.isin(active, np.concatenate(done_rays))
        active = active[keep]
    if not out_ray:
        return np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.float32)
    ray = np.concatenate(out_ray)
    dist = np.concatenate(out_t)
    hh = np.concatenate(out_h)
    order = np.lexsort((dist, ray))
    return ray[order], dist[order], hh[order]


def sweep(
    scene: Scene,
    base_pose: tuple[float, float, float],
    opts: LidarOptions,
    stamp: float,
    rng: np.random.Generator,
    column_poses: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.void]:
    """One full sweep as a structured array of ``opts.points_per_sweep`` points (POINT_DTYPE).

    ``base_pose`` is (x, y, yaw) [m, m, rad] of base_link in the map. ``stamp`` [s] is the sweep
    start; each column's points carry the time its azimuth is reached. Without
    ``column_poses`` the sensor is held at ``base_pose`` for the whole sweep; with it ((columns,
    3): base_link's pose when each column fires) every column is cast from its own pose and its
    points are in the sensor frame of that moment, as a rotating LiDAR on a moving robot
    reports them (the motion distortion a mapper must undo). Columns are cast in groups of
    ``MOTION_GROUP`` from their mean position, each at its exact heading.
    """
    ncol = opts.columns
    if column_poses is None:
        column_poses = np.tile(np.asarray(base_pose, dtype=np.float64), (ncol, 1))
    if column_poses.shape != (ncol, 3):
        raise ValueError(f"column_poses must be ({ncol}, 3), got {column_poses.shape}")
    bx, by, byaw = column_poses[:, 0], column_poses[:, 1], column_poses[:, 2]
    c, s_ = np.cos(byaw), np.sin(byaw)
    ox = bx + c * opts.mount_x - s_ * opts.mount_y
    oy = by + s_ * opts.mount_x + c * opts.mount_y
    z0 = opts.mount_z
    az = np.arange(ncol) * (2.0 * math.pi / ncol)  # sensor frame, counter-clockwise from x
    world_angles = np.asarray(az + byaw + opts.mount_yaw, dtype=np.float64)
    tans = np.tan(np.radians(np.array(ELEVATIONS_DEG)))
    still = bool(np.all(column_poses == column_poses[0]))
    groups = [np.arange(ncol)] if still else np.array_split(np.arange(ncol), max(1, ncol // MOTION_GROUP))
    rays, dists, hgts = [], [], []
    for g in groups:
        r_, d_, h_ = cast_2d(
            scene,
            (float(ox[g].mean()), float(oy[g].mean())),
            world_angles[g],
            opts.max_range,
            opts.chunk_cells,
            blocker=(z0, float(tans.max())),
        )
        rays.append(g[r_])
        dists.append(d_)
        hgts.append(h_)
    ray, dist, hgt = np.concatenate(rays), np.concatenate(dists), np.concatenate(hgts)
    nch = len(ELEVATIONS_DEG)
    horiz = np.full((ncol, nch), np.inf)  # horizontal distance of each return [m]
    floor = np.zeros((ncol, nch), bool)
    for ch, tan_e in enumerate(tans):
        z = z0 + dist * tan_e
        valid = (z >= 0.0) & (z <= hgt)
        rays_v = ray[valid]
        if len(rays_v):
            first_rays, idx = np.unique(rays_v, return_index=True)
            horiz[first_rays, ch] = dist[valid][idx]
        if tan_e < 0:
            t_floor = z0 / -tan_e
            on_floor = t_floor < horiz[:, ch]
            horiz[on_floor, ch] = t_floor
            floor[on_floor, ch] = True
    cos_e = np.cos(np.arctan(tans))
    rng_m = horiz / cos_e[None, :]  # range along the beam [m]
    if opts.range_noise_std > 0:
        rng_m = rng_m + rng.normal(0.0, opts.range_noise_std, rng_m.shape)
    ok = np.isfinite(rng_m) & (rng_m >= opts.min_range) & (rng_m <= opts.max_range)
    if opts.dropout_prob > 0:
        ok &= rng.random(rng_m.shape) >= opts.dropout_prob
    rng_m = np.where(ok, rng_m, 0.0)
    d_h = rng_m * cos_e[None, :]
    pts = np.zeros(ncol * nch, dtype=POINT_DTYPE)
    ca = np.cos(az)[:, None]
    sa = np.sin(az)[:, None]
    x = np.where(ok, d_h * ca, np.nan)
    y = np.where(ok, d_h * sa, np.nan)
    zz = np.where(ok, rng_m * np.sin(np.arctan(tans))[None, :], np.nan)
    pts["x"] = x.ravel()
    pts["y"] = y.ravel()
    pts["z"] = zz.ravel()
    # Walls return brighter than the floor; both fade with range (a plausible stand-in).
    base_i = np.where(floor, 15.0, 80.0)
    pts["intensity"] = np.where(ok, base_i * np.exp(-rng_m / 60.0), 0.0).ravel()
    pts["ring"] = np.tile(np.arange(nch, dtype=np.uint16), ncol)
    col_t = stamp + np.arange(ncol) / (ncol * opts.rate_hz)
    pts["timestamp"] = np.repeat(col_t, nch)
    return pts
