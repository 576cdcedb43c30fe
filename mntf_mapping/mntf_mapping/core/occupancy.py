"""Occupancy mapping from a 3-D LiDAR: height-band obstacles, ray-cast free space, log-odds.

Per sweep (design notes section 3):

* Points are moved to the map frame with the sensor pose at the cloud's stamp (odometry,
  interpolated; extrinsics from parameters). A return whose height above the floor lies in
  ``[z_min, z_max]`` marks its cell *hit*; returns below ``z_min`` are floor, above ``z_max``
  overhead: neither makes an obstacle.
* Free space: every beam clears the cells its horizontal projection crosses while the beam is
  inside the height band, up to its return (minus ``free_margin``) and at most
  ``max_free_range``. A no-return beam clears no farther than the farthest return of its
  azimuth (a NaN may be the blind zone in front of a wall, not open space), and no beam clears
  beyond the nearest in-band return of its azimuth (the pointcloud_to_laserscan projection:
  a beam passing over a low box must not clear the box). The 16 beams of one azimuth share that projection, so the cleared length
  of an azimuth is the longest over its beams: one 2-D ray per azimuth, not per point.
* Each cell hit in the sweep gets ``log(p_hit / (1 - p_hit))`` added, each cell cleared (and
  not hit) ``log(p_miss / (1 - p_miss))``, clamped to ``[p_min, p_max]`` (OctoMap's values).

The grid grows in whole chunks as the robot sees beyond it: the origin moves, every mapped cell
keeps its value. Output cells: -1 never observed (or undecided), 0 free, 100 occupied.

Bounds, so that no sweep can exhaust memory: returns beyond ``max_range`` (the sensor's own
range) are dropped, and a sweep that would grow either side of the grid beyond ``max_size``
raises :class:`~mntf_mapping.errors.MapTooLarge` before anything is allocated or changed.
Points with NaN or infinite coordinates are no-returns (the Hesai driver's convention).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_mapping.errors import MapTooLarge


def logit(p: float) -> float:
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class OccupancyOptions:
    resolution: float = 0.05  # [m/cell]
    z_min: float = 0.10  # [m] above the floor: lower returns are floor
    z_max: float = 1.80  # [m] above the floor: higher returns are overhead
    p_hit: float = 0.7  # [1]
    p_miss: float = 0.4  # [1]
    p_min: float = 0.12  # [1] clamp
    p_max: float = 0.97  # [1] clamp
    p_occupied: float = 0.65  # [1] published as occupied above this
    p_free: float = 0.35  # [1] published as free below this
    max_free_range: float = 15.0  # [m] no-returns clear space up to here
    free_margin: float = 0.05  # [m] stop clearing this short of a return
    min_range: float = 0.3  # [m] ignore returns this close (the robot's own body)
    hit_push: float = 0.02  # [m] a return lies on a surface: push it this far behind, into the obstacle's cell
    chunk: float = 5.0  # [m] the grid grows by at least this much
    initial_size: float = 20.0  # [m] side of the first grid, centred on the first pose
    max_range: float = 120.0  # [m] returns farther than this are dropped (PandarXT-16: 120 m)
    max_size: float = 2000.0  # [m] largest side of the grid (2000 m: 40,000 cells at 5 cm)


@dataclass(frozen=True)
class Pose2D:
    x: float  # [m]
    y: float  # [m]
    yaw: float  # [rad]


@dataclass(frozen=True)
class ColumnPoses:
    """base_link's pose when each azimuth column fired [m, m, rad], one entry per column: a
    sweep taken while the robot moves is integrated column by column from these (deskewing)."""

    x: npt.NDArray[np.float64]
    y: npt.NDArray[np.float64]
    yaw: npt.NDArray[np.float64]


@dataclass(frozen=True)
class Extrinsics:
    x: float = 0.25  # [m] sensor in base_link
    y: float = 0.0  # [m]
    z: float = 0.55  # [m] above the floor
    yaw: float = 0.0  # [rad]


class OccupancyMapper:
    def __init__(self, opts: OccupancyOptions) -> None:
        self.set_options(opts)
        self.logodds: npt.NDArray[np.float32] = np.zeros((0, 0), np.float32)
        self.observed: npt.NDArray[np.bool_] = np.zeros((0, 0), bool)
        self.origin = (0.0, 0.0)  # [m] lower-left corner of cell (0, 0)
        self.sweeps = 0

    def set_options(self, opts: OccupancyOptions) -> None:
        """Thresholds and ranges for the next sweeps; the grid's geometry (resolution, growth)
        cannot change under a map already built (ValueError)."""
        old = getattr(self, "opts", None)
        if old is not None and (old.resolution, old.chunk, old.initial_size) != (
            opts.resolution,
            opts.chunk,
            opts.initial_size,
        ):
            raise ValueError("resolution, chunk and initial_size cannot change under a map already built")
        if not (0.0 < opts.p_min < opts.p_miss < 0.5 < opts.p_hit < opts.p_max < 1.0):
            raise ValueError("probabilities must satisfy 0 < p_min < p_miss < 0.5 < p_hit < p_max < 1")
        if not opts.z_min < opts.z_max:
            raise ValueError("z_min must lie below z_max")
        self.opts = opts
        self._l_hit = logit(opts.p_hit)
        self._l_miss = logit(opts.p_miss)
        self._l_min = logit(opts.p_min)
        self._l_max = logit(opts.p_max)

    # --- geometry -------------------------------------------------------------------------
    def _ensure(self, xmin: float, ymin: float, xmax: float, ymax: float) -> None:
        res = self.opts.resolution
        if self.logodds.size:
            ox, oy = self.origin
            h, w = self.logodds.shape
            xmin, ymin = min(xmin, ox), min(ymin, oy)
            xmax, ymax = max(xmax, ox + w * res), max(ymax, oy + h * res)
        if max(xmax - xmin, ymax - ymin) + 2 * self.opts.chunk > self.opts.max_size:
            raise MapTooLarge(
                f"the sweep would grow the map to {xmax - xmin:.0f} x {ymax - ymin:.0f} m, "
                f"beyond max_size {self.opts.max_size:.0f} m"
            )
        if self.logodds.size == 0:
            half = self.opts.initial_size / 2
            cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
            # Snap the origin to the resolution grid so that every map is world-anchored.
            ox = math.floor((min(xmin, cx - half)) / res) * res
            oy = math.floor((min(ymin, cy - half)) / res) * res
            w = int(math.ceil((max(xmax, cx + half) - ox) / res))
            h = int(math.ceil((max(ymax, cy + half) - oy) / res))
            self.logodds = np.zeros((h, w), np.float32)
            self.observed = np.zeros((h, w), bool)
            self.origin = (ox, oy)
            return
        ox, oy = self.origin
        h, w = self.logodds.shape
        grow = self.opts.chunk
        add_l = int(math.ceil((ox - xmin + grow) / res)) if xmin < ox else 0
        add_b = int(math.ceil((oy - ymin + grow) / res)) if ymin < oy else 0
        add_r = int(math.ceil((xmax - (ox + w * res) + grow) / res)) if xmax > ox + w * res else 0
        add_t = int(math.ceil((ymax - (oy + h * res) + grow) / res)) if ymax > oy + h * res else 0
        if not (add_l or add_b or add_r or add_t):
            return
        lo = np.zeros((h + add_b + add_t, w + add_l + add_r), np.float32)
        ob = np.zeros(lo.shape, bool)
        lo[add_b : add_b + h, add_l : add_l + w] = self.logodds
        ob[add_b : add_b + h, add_l : add_l + w] = self.observed
        self.logodds, self.observed = lo, ob
        self.origin = (ox - add_l * res, oy - add_b * res)

    # --- integration ----------------------------------------------------------------------
    def integrate(
        self,
        xyz: npt.NDArray[np.float32],
        columns: int,
        pose: Pose2D | ColumnPoses,
        ext: Extrinsics,
    ) -> int:
        """Integrate one sweep given in the sensor frame, column-major (``index = col * rings + ring``).

        ``xyz`` is (N, 3) with NaN rows for no-returns; ``columns`` the number of azimuths
        (N must be a multiple). ``pose``: base_link for the whole sweep, or per column (each
        column's points are in the sensor frame of the moment it fired; its hits and its free
        ray start from that pose). Returns the number of obstacle hits.
        """
        o = self.opts
        res = o.resolution
        n = len(xyz)
        if columns <= 0 or n % columns:
            raise ValueError(f"{n} points do not split into {columns} azimuth columns")
        rings = n // columns
        if isinstance(pose, Pose2D):
            bx, by, byaw = (np.full(columns, v, dtype=np.float64) for v in (pose.x, pose.y, pose.yaw))
        else:
            bx, by, byaw = (np.asarray(v, dtype=np.float64) for v in (pose.x, pose.y, pose.yaw))
            if not (bx.shape == by.shape == byaw.shape == (columns,)):
                raise ValueError(f"column poses must hold {columns} entries each")
        yaw = byaw + ext.yaw  # the sensor's heading per column
        c, s = np.cos(byaw), np.sin(byaw)
        sx = bx + c * ext.x - s * ext.y  # the sensor's position per column
        sy = by + s * ext.x + c * ext.y
        cy, sy_ = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
        p = xyz.astype(np.float64).reshape(columns, rings, 3)
        valid = np.all(np.isfinite(p), axis=2)
        horiz = np.hypot(p[..., 0], p[..., 1])
        rng = np.linalg.norm(p, axis=2)
        valid &= (rng >= o.min_range) & (rng <= o.max_range)
        z = p[..., 2] + ext.z  # height above the floor
        # Azimuth of each column in the map frame: from any valid point, else the column grid.
        col_az = np.arange(columns) * (2 * math.pi / columns)
        az = np.where(valid, np.arctan2(p[..., 1], p[..., 0]), col_az[:, None])
        # Where each beam leaves the height band (horizontal distance from the sensor).
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = np.where(horiz > 1e-6, (p[..., 2]) / horiz, 0.0)
            z0 = ext.z
            exit_d = np.where(
                slope > 1e-9, (o.z_max - z0) / slope, np.where(slope < -1e-9, (o.z_min - z0) / slope, np.inf)
            )
        clear = np.where(valid, np.minimum(horiz - o.free_margin, exit_d), np.inf)
        # No-return beams (NaN: nothing within range, or the sensor's blind zone right at a wall)
        # may clear only as far as a real return of the same azimuth reached: a column with no
        # return at all clears nothing, so a robot nose-to-wall never maps through the wall.
        finite = np.all(np.isfinite(p), axis=2)
        # A return inside min_range (the robot itself) or beyond max_range clears nothing.
        too_close = finite & ~valid
        reach = np.max(np.where(valid, horiz, 0.0), axis=1)
        if (~finite).any():
            elev = np.radians(np.linspace(15.0, -15.0, rings)) if rings > 1 else np.zeros(1)
            sl = np.tan(elev)[None, :].repeat(columns, axis=0)
            with np.errstate(divide="ignore", invalid="ignore"):
                ex = np.where(sl > 1e-9, (o.z_max - z0) / sl, np.where(sl < -1e-9, (o.z_min - z0) / sl, np.inf))
            clear = np.where(finite, clear, np.minimum(ex, reach[:, None] - o.free_margin))
        clear = np.where(too_close, 0.0, clear)
        clear = np.minimum(clear, o.max_free_range)
        col_clear = np.max(np.where(np.isfinite(clear), clear, 0.0), axis=1)
        # The first obstacle in the band ends the column's free space, whatever higher beams
        # passed over it (a table or box: its cells are occupied at some height in the band).
        in_band = valid & (z >= o.z_min) & (z <= o.z_max)
        nearest = np.min(np.where(in_band, horiz, np.inf), axis=1)
        col_clear = np.where(np.isfinite(nearest), np.minimum(col_clear, nearest - o.free_margin), col_clear)
        # Azimuth per column: the first valid point's (exact), else the nominal one.
        first_valid = np.argmax(valid, axis=1)
        has = valid.any(axis=1)
        col_angle = np.where(has, az[np.arange(columns), first_valid], col_az) + yaw
        hit_mask = valid & (z >= o.z_min) & (z <= o.z_max)
        scale = 1.0 + o.hit_push / np.maximum(horiz, 1e-6)
        hx = (sx[:, None] + (cy * p[..., 0] - sy_ * p[..., 1]) * scale)[hit_mask]
        hy = (sy[:, None] + (sy_ * p[..., 0] + cy * p[..., 1]) * scale)[hit_mask]
        ends_x = sx + np.cos(col_angle) * col_clear
        ends_y = sy + np.sin(col_angle) * col_clear
        allx = np.concatenate([sx, hx, ends_x])
        ally = np.concatenate([sy, hy, ends_y])
        self._ensure(float(allx.min()) - res, float(ally.min()) - res, float(allx.max()) + res, float(ally.max()) + res)
        ox, oy = self.origin
        h, w = self.logodds.shape
        # Free cells: sample each column's ray every half cell (a cell a ray only grazes may be
        # missed: harmless, the next sweeps see it).
        step = res / 2.0
        counts = np.maximum(np.ceil(col_clear / step).astype(np.int64), 0)
        total = int(counts.sum())
        free_idx = np.zeros(0, np.int64)
        if total:
            ray = np.repeat(np.arange(columns), counts)
            k = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
            t = (k + 0.5) * step
            fx = sx[ray] + np.cos(col_angle[ray]) * t
            fy = sy[ray] + np.sin(col_angle[ray]) * t
            fc = np.floor((fx - ox) / res).astype(np.int64)
            fr = np.floor((fy - oy) / res).astype(np.int64)
            ok = (fc >= 0) & (fc < w) & (fr >= 0) & (fr < h)
            free_mask = np.zeros(h * w, bool)  # a mask, not np.unique: linear, not a sort
            free_mask[fr[ok] * w + fc[ok]] = True
        else:
            free_mask = np.zeros(h * w, bool)
        hc = np.floor((hx - ox) / res).astype(np.int64)
        hr = np.floor((hy - oy) / res).astype(np.int64)
        hit_mask_flat = np.zeros(h * w, bool)
        hit_mask_flat[hr * w + hc] = True
        hit_idx = np.flatnonzero(hit_mask_flat)
        lo = self.logodds.reshape(-1)
        # A cell already believed occupied is not cleared by a ray passing beside this sweep's
        # hits: at the end of a door jamb, beams that graze the corner cell (missing it by a
        # hair, or sampled along a slightly different azimuth) cleared it, and the map lost the
        # wall's last cell that the robot then touched.
        # The 3 x 3 neighbourhood of the hits, from their indices (not a whole-grid dilation
        # every sweep).
        beside = np.zeros(h * w, bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                nr, nc = hr + dr, hc + dc
                inside = (nr >= 0) & (nr < h) & (nc >= 0) & (nc < w)
                beside[nr[inside] * w + nc[inside]] = True
        free_idx = np.flatnonzero(free_mask & ~hit_mask_flat & ~(beside & (lo > 0.0)))
        ob = self.observed.reshape(-1)
        lo[free_idx] = np.clip(lo[free_idx] + self._l_miss, self._l_min, self._l_max)
        lo[hit_idx] = np.clip(lo[hit_idx] + self._l_hit, self._l_min, self._l_max)
        ob[free_idx] = True
        ob[hit_idx] = True
        self.sweeps += 1
        return int(len(hit_idx))

    def grid(self) -> GridMap:
        o = self.opts
        data = np.full(self.logodds.shape, -1, np.int8)
        data[self.observed & (self.logodds < logit(o.p_free))] = 0
        data[self.observed & (self.logodds > logit(o.p_occupied))] = 100
        return GridMap(data, o.resolution, self.origin[0], self.origin[1])


def interpolate_pose(samples: list[tuple[float, Pose2D]], t: float, max_gap: float = 0.5) -> Pose2D | None:
    """Pose at time ``t`` [s] from time-ordered samples; None outside them or across a gap."""
    if not samples or t < samples[0][0] - 1e-3 or t > samples[-1][0] + max_gap:
        return None
    if t >= samples[-1][0]:
        return samples[-1][1]
    lo, hi = 0, len(samples) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if samples[mid][0] <= t:
            lo = mid
        else:
            hi = mid
    (t0, a), (t1, b) = samples[lo], samples[hi]
    if t1 - t0 > max_gap:
        return None
    f = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
    dyaw = math.atan2(math.sin(b.yaw - a.yaw), math.cos(b.yaw - a.yaw))
    return Pose2D(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), a.yaw + f * dyaw)


def _stamp(sample: tuple[float, Pose2D]) -> float:
    return sample[0]


def interpolate_poses(
    samples: list[tuple[float, Pose2D]], times: npt.NDArray[np.float64], max_gap: float = 0.5
) -> ColumnPoses | None:
    """Poses at each of ``times`` [s] (one per column), linear between the samples (yaw
    unwrapped, so equal to the single-pose rule's up to whole turns); None when any time lies
    outside the samples or across a gap of ``max_gap``."""
    if len(samples) < 2 or len(times) == 0:
        return None
    lo_t, hi_t = float(np.min(times)), float(np.max(times))
    if lo_t < samples[0][0] - 1e-3 or hi_t > samples[-1][0] + 1e-3:
        return None
    # Only the samples around the sweep, and one beyond each end: the history holds seconds
    # of odometry and a sweep lasts a tenth of one.
    i0 = max(bisect.bisect_left(samples, lo_t - 1e-3, key=_stamp) - 1, 0)
    i1 = min(bisect.bisect_right(samples, hi_t + 1e-3, key=_stamp) + 1, len(samples))
    samples = samples[i0:i1]
    t = np.array([s[0] for s in samples])
    # The two samples around each time may be at most max_gap apart (no interpolation across
    # an odometry outage).
    hi = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    if np.any(t[hi] - t[hi - 1] > max_gap):
        return None
    x = np.array([s[1].x for s in samples])
    y = np.array([s[1].y for s in samples])
    yaw = np.unwrap(np.array([s[1].yaw for s in samples]))
    return ColumnPoses(np.interp(times, t, x), np.interp(times, t, y), np.interp(times, t, yaw))
