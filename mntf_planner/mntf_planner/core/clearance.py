"""Clearance of a disc robot on an occupancy grid, and the one path checker of the stack.

Collision rule (used by planning, validation and every benchmark, so that all planners are
judged alike): obstacle cells are occupied **or unknown** cells; ``D(c)`` is the Euclidean
distance from the centre of cell ``c`` to the centre of the nearest obstacle cell (exact EDT,
``mntf_common.core.grid.obstacle_distance``). A point is safe for a disc of radius ``r`` when
the cell that contains it satisfies ``D(c) >= r + resolution / 2``, i.e. the disc centred on
that cell keeps ``r`` from the nearest obstacle cell's face. A polyline is safe when every
point of it, densified to a quarter cell, is safe. Points outside the grid are never safe.

``D`` is held in float32 metres (a map-sized float64 array is 90 MB at 11,000 m^2, and a
planner holds two or three): the correctly rounded distance, compared with the threshold to
within a millionth of it so that a distance that equals it exactly stays safe whatever the
rounding. A cell's distance is the square root of an integer number of cells squared, so no
other distance lies that close to a threshold of a radius given in millimetres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap, obstacle_distance, obstacle_distance_update


def _free(grid: GridMap, threshold: int) -> npt.NDArray[np.bool_]:
    """Cells that are no obstacle: known and below ``threshold`` (unknown counts as obstacle)."""
    data = grid.data
    return np.asarray((data < threshold) & (data >= 0))


@dataclass(frozen=True, eq=False)
class ClearanceMap:
    """The grid, its EDT [m] and the safe-cell mask for one robot radius."""

    grid: GridMap
    robot_radius: float  # [m]
    occupied_threshold: int = 50  # [occupancy value] at or above which a cell is an obstacle
    edt: npt.NDArray[np.float32] = field(init=False)  # [m] centre-to-centre distance to obstacles
    safe: npt.NDArray[np.bool_] = field(init=False)

    def __post_init__(self) -> None:
        free = _free(self.grid, self.occupied_threshold)
        object.__setattr__(self, "edt", obstacle_distance(free, self.grid.resolution, np.float32))
        object.__setattr__(self, "safe", self.fits(self.robot_radius))

    @staticmethod
    def _of(grid: GridMap, radius: float, threshold: int, edt: npt.NDArray[np.float32]) -> ClearanceMap:
        """A clearance map of ``grid`` from an EDT computed already (no transform here)."""
        out = object.__new__(ClearanceMap)
        for name, value in (
            ("grid", grid),
            ("robot_radius", float(radius)),
            ("occupied_threshold", threshold),
            ("edt", edt),
        ):
            object.__setattr__(out, name, value)
        object.__setattr__(out, "safe", out.fits(float(radius)))
        return out

    @staticmethod
    def updated(prev: ClearanceMap | None, grid: GridMap, robot_radius: float) -> ClearanceMap:
        """``ClearanceMap(grid, robot_radius)``, its EDT updated from ``prev``'s around the
        cells that changed when both grids are placed alike (same shape, origin and
        resolution; ``obstacle_distance_update``): the same arrays, a fraction of the work
        for a map that grew by a sweep."""
        g = prev.grid if prev is not None else None
        if (
            prev is None
            or g is None
            or g.data.shape != grid.data.shape
            or (g.resolution, g.origin_x, g.origin_y) != (grid.resolution, grid.origin_x, grid.origin_y)
        ):
            return ClearanceMap(grid, robot_radius)
        t = prev.occupied_threshold
        edt = obstacle_distance_update(_free(g, t), prev.edt, _free(grid, t), grid.resolution)
        return ClearanceMap._of(grid, robot_radius, t, edt)

    def with_radius(self, radius: float) -> ClearanceMap:
        """The same map's clearance for another robot radius [m]: the EDT does not depend on
        it and is shared, only the safe mask is new (a map-sized float32 array saved per radius)."""
        return ClearanceMap._of(self.grid, radius, self.occupied_threshold, self.edt)

    def fits(self, radius: float) -> npt.NDArray[np.bool_]:
        """Cells where a disc of ``radius`` [m] is safe by the rule above (``safe`` is this for
        ``robot_radius``)."""
        return np.asarray(self.edt >= self.threshold(radius), dtype=bool)

    def threshold(self, clearance: float) -> np.float32:
        """The least float32 distance [m] that counts as keeping ``clearance`` [m] from the
        nearest obstacle cell's face (see the module docstring)."""
        return np.float32((clearance + 0.5 * self.grid.resolution) * (1.0 - 1e-6))

    def cells(
        self, points: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        r, c = self.grid.world_to_cell(points[..., 0], points[..., 1])
        inside = self.grid.in_bounds(r, c)
        return np.where(inside, r, 0), np.where(inside, c, 0), inside

    def points_safe(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Safe flag of each (x, y) point [m]."""
        r, c, inside = self.cells(np.asarray(points, dtype=float))
        return inside & self.safe[r, c]

    def clearance_at(self, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """[m] distance to the nearest obstacle cell's face (negative inside), -inf outside."""
        r, c, inside = self.cells(np.asarray(points, dtype=float))
        return np.where(inside, self.edt[r, c].astype(np.float64) - 0.5 * self.grid.resolution, -np.inf)

    def gradient(
        self, r: npt.NDArray[np.int64], c: npt.NDArray[np.int64]
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """d(EDT)/dx and d(EDT)/dy [m per cell] at cells (r, c): central differences, one-sided
        on the map's border (``numpy.gradient``'s rule), evaluated only where asked: a whole-map
        gradient of a 20,000 m^2 map would hold 130 MB for the few cells a path grazes."""
        rows, cols = self.edt.shape

        def at(rr: npt.NDArray[np.int64], cc: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
            v = self.edt[rr, cc].astype(np.float64)
            return np.where(np.isfinite(v), v, 0.0)  # no obstacle on the map: a flat field

        c0, c1 = np.maximum(c - 1, 0), np.minimum(c + 1, cols - 1)
        r0, r1 = np.maximum(r - 1, 0), np.minimum(r + 1, rows - 1)
        gx = (at(r, c1) - at(r, c0)) / np.maximum(c1 - c0, 1)
        gy = (at(r1, c) - at(r0, c)) / np.maximum(r1 - r0, 1)
        return np.asarray(gx, dtype=np.float64), np.asarray(gy, dtype=np.float64)


def densify(points: npt.NDArray[np.float64], step: float) -> npt.NDArray[np.float64]:
    """Resample a polyline so that consecutive points are at most ``step`` [m] apart."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return pts
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    counts = np.maximum(np.ceil(lengths / step).astype(np.int64), 1)
    # Parameter t in [0, 1) for each sub-point of each segment, then the final vertex.
    idx = np.repeat(np.arange(len(seg)), counts)
    offs = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    t = offs / np.repeat(counts, counts)
    out = pts[idx] + seg[idx] * t[:, None]
    return np.vstack([out, pts[-1:]])


def polyline_length(points: npt.NDArray[np.float64]) -> float:
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) < 2:
        return 0.0
    d = np.diff(pts, axis=0)
    return float(np.hypot(d[:, 0], d[:, 1]).sum())


def first_unsafe_index(cmap: ClearanceMap, points: npt.NDArray[np.float64]) -> int:
    """Index into the densified polyline of the first unsafe point, or -1 when all are safe."""
    dense = densify(points, 0.25 * cmap.grid.resolution)
    ok = cmap.points_safe(dense)
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if len(bad) else -1


def path_is_safe(cmap: ClearanceMap, points: npt.NDArray[np.float64]) -> bool:
    """The checker: every densified point of the polyline is safe (module docstring)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(pts) == 0 or not np.all(np.isfinite(pts)):
        return False
    return first_unsafe_index(cmap, pts) < 0


def paths_safe(cmap: ClearanceMap, paths: list[npt.NDArray[np.float64]]) -> npt.NDArray[np.bool_]:
    """:func:`path_is_safe` of many polylines in one vectorised pass (the same points are
    checked: each segment's ends and the points a quarter cell apart between them)."""
    ok = np.zeros(len(paths), dtype=bool)
    heads, tails, owner = [], [], []
    for k, p in enumerate(paths):
        pts = np.asarray(p, dtype=float).reshape(-1, 2)
        if len(pts) == 0 or not np.all(np.isfinite(pts)):
            continue  # refused, as path_is_safe refuses it
        if len(pts) == 1:
            heads.append(pts)
            tails.append(pts)
        else:
            heads.append(pts[:-1])
            tails.append(pts[1:])
        owner.append(np.full(len(heads[-1]), k))
        ok[k] = True
    if not heads:
        return ok
    seg_ok = segments_safe(cmap, np.vstack(heads), np.vstack(tails))
    ok[np.concatenate(owner)[~seg_ok]] = False
    return ok


def segments_safe(cmap: ClearanceMap, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
    """Per pair, whether the straight segment a_i -> b_i passes the checker (vectorised)."""
    a = np.asarray(a, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1, 2)
    if not len(a):
        return np.zeros(0, dtype=bool)
    seg = b - a
    counts = np.maximum(np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / (0.25 * cmap.grid.resolution)), 1).astype(np.int64)
    counts += 1  # both ends
    idx = np.repeat(np.arange(len(a)), counts)
    offs = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    t = offs / np.repeat(counts - 1, counts)
    ok = cmap.points_safe(a[idx] + seg[idx] * t[:, None])
    bad = np.bincount(idx[~ok], minlength=len(a))
    return np.asarray((bad == 0) & np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1))


def centre_path(
    cmap: ClearanceMap, points: npt.NDArray[np.float64], want: float, reach: float, passes: int = 3
) -> npt.NDArray[np.float64]:
    """Move the points of a polyline whose clearance (:meth:`ClearanceMap.clearance_at`) is
    below ``want`` [m] up the distance transform's gradient, a quarter cell at a time and at most
    ``reach`` [m] each, while their clearance does not drop. The ends stay where they are.

    A path of least length touches what it bends around: planned at the bare body radius
    through a doorway, it grazes the jamb with no room left for a map or tracking error of
    one cell, while the doorway's middle may have a cell or two more. Moved points climb
    towards that middle (the ridge of the distance transform, where its gradient vanishes).
    The polyline is resampled every quarter cell before each of ``passes`` passes, so that a
    stretch between a moved point and one that did not need to move, cutting through a cell
    nearer the jamb, is moved in the next pass. Points move independently: callers check the
    result and keep the original path when it fails their check."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    step = 0.25 * cmap.grid.resolution
    for _ in range(passes):
        pts = densify(pts, step)
        if len(pts) < 3:
            return pts
        inner = pts[1:-1]
        clear = cmap.clearance_at(inner)
        active = np.isfinite(clear) & (clear < want)
        if not active.any():
            break
        for _ in range(int(math.ceil(reach / step))):
            idx = np.flatnonzero(active)
            if not len(idx):
                break
            r, c, _inside = cmap.cells(inner[idx])
            gx, gy = cmap.gradient(r, c)
            norm = np.hypot(gx, gy)
            flat = norm < 1e-9  # on the ridge: nowhere better within a cell
            cand = inner[idx] + np.column_stack([gx, gy]) / np.maximum(norm, 1e-9)[:, None] * step
            got = cmap.clearance_at(cand)
            ok = ~flat & (got >= clear[idx])
            inner[idx[ok]] = cand[ok]
            clear[idx[ok]] = got[ok]
            active[idx[~ok]] = False
            active &= clear < want
        pts[1:-1] = inner
    return pts


def centre_if_tight(
    cmap: ClearanceMap, points: npt.NDArray[np.float64], want: float, reach: float
) -> npt.NDArray[np.float64]:
    """``points`` when they keep ``want`` [m] of clearance everywhere (densified a quarter
    cell), else :func:`centre_path` of them when its closest approach to an obstacle is no
    closer than theirs, else ``points``."""
    step = 0.25 * cmap.grid.resolution
    before = float(cmap.clearance_at(densify(points, step)).min())
    if before >= want or not math.isfinite(before):
        return points
    moved = centre_path(cmap, points, want, reach)
    return moved if float(cmap.clearance_at(densify(moved, step)).min()) >= before else points


def push_out(
    cmap: ClearanceMap, points: npt.NDArray[np.float64], margin: float = 0.02, iterations: int = 4
) -> npt.NDArray[np.float64]:
    """Nudge the vertices of a polyline that lie within the robot radius of an obstacle away
    from it, along the gradient of the distance transform, by the clearance they lack plus
    ``margin`` [m]. The ends stay where they are. A path that grazes a door frame or a wall
    corner keeps its shape and gains the clearance it lacked; callers check it again."""
    pts = densify(np.asarray(points, dtype=float).reshape(-1, 2), cmap.grid.resolution)
    if len(pts) < 3:
        return pts
    need = cmap.robot_radius + 0.5 * cmap.grid.resolution + margin
    for _ in range(iterations):
        inner = pts[1:-1]
        r, c, inside = cmap.cells(inner)
        lack = np.where(inside, need - cmap.edt[r, c].astype(np.float64), 0.0)
        bad = lack > 0
        if not bad.any():
            break
        g = np.column_stack(cmap.gradient(r, c))
        norm = np.hypot(g[:, 0], g[:, 1])
        ok = bad & (norm > 1e-9)
        inner[ok] += g[ok] / norm[ok, None] * lack[ok, None]
        pts[1:-1] = inner
    return pts
