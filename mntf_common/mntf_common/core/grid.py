"""Occupancy grid as a numpy array with its geometry.

Conventions follow nav_msgs/OccupancyGrid and REP-105: cell (row 0, col 0) is the lower-left
cell whose corner sits at ``origin``; rows grow along +y, columns along +x; values are -1
unknown, 0 free, 100 occupied (anything in 1..100 is treated as occupied above
``occupied_threshold``). Rotated origins are not supported (map_server worlds have yaw 0 in
practice); a non-zero yaw is refused by the loaders rather than silently misused.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from mntf_common.errors import GridError

UNKNOWN = -1
FREE = 0
OCCUPIED = 100


@dataclass(frozen=True, eq=False)
class GridMap:
    """A 2-D occupancy grid with its placement in the map frame."""

    data: npt.NDArray[np.int8]  # (rows, cols), row 0 at y = origin_y
    resolution: float  # [m/cell]
    origin_x: float  # [m] x of the lower-left corner of cell (0, 0), frame map
    origin_y: float  # [m] y of the lower-left corner of cell (0, 0), frame map

    def __post_init__(self) -> None:
        if self.data.ndim != 2:
            raise GridError(f"grid must be 2-D, got shape {self.data.shape}")
        if not np.isfinite(self.resolution) or self.resolution <= 0.0:
            raise GridError(f"grid resolution must be positive, got {self.resolution}")
        if not (np.isfinite(self.origin_x) and np.isfinite(self.origin_y)):
            raise GridError("grid origin must be finite")

    @property
    def rows(self) -> int:
        return int(self.data.shape[0])

    @property
    def cols(self) -> int:
        return int(self.data.shape[1])

    @property
    def width_m(self) -> float:
        return self.cols * self.resolution

    @property
    def height_m(self) -> float:
        return self.rows * self.resolution

    def free_mask(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.data == FREE)

    def occupied_mask(self, threshold: int = 50) -> npt.NDArray[np.bool_]:
        return np.asarray(self.data >= threshold)

    def unknown_mask(self) -> npt.NDArray[np.bool_]:
        return np.asarray(self.data < 0)

    def world_to_cell(self, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """Return (row, col) indices of the cells holding map-frame points (may be outside)."""
        col = np.floor((np.asarray(x, dtype=float) - self.origin_x) / self.resolution)
        row = np.floor((np.asarray(y, dtype=float) - self.origin_y) / self.resolution)
        return row.astype(np.int64), col.astype(np.int64)

    def cell_to_world(
        self, row: npt.ArrayLike, col: npt.ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Return the map-frame centre (x, y) of cells."""
        x = self.origin_x + (np.asarray(col, dtype=float) + 0.5) * self.resolution
        y = self.origin_y + (np.asarray(row, dtype=float) + 0.5) * self.resolution
        return x, y

    def in_bounds(self, row: npt.ArrayLike, col: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        r = np.asarray(row)
        c = np.asarray(col)
        return (r >= 0) & (r < self.rows) & (c >= 0) & (c < self.cols)

    def contains(self, x: float, y: float) -> bool:
        r, c = self.world_to_cell(x, y)
        return bool(self.in_bounds(r, c))

    def with_data(self, data: npt.NDArray[np.int8]) -> GridMap:
        return GridMap(data, self.resolution, self.origin_x, self.origin_y)

    def crop(self, r0: int, c0: int, r1: int, c1: int) -> GridMap:
        """Cells ``[r0, r1) x [c0, c1)`` (clipped to the grid) as a grid of their own, placed
        where they are: a copy, so that holding it does not hold the whole map's array."""
        r0, c0 = max(int(r0), 0), max(int(c0), 0)
        r1, c1 = max(min(int(r1), self.rows), r0), max(min(int(c1), self.cols), c0)
        return GridMap(
            self.data[r0:r1, c0:c1].copy(),
            self.resolution,
            self.origin_x + c0 * self.resolution,
            self.origin_y + r0 * self.resolution,
        )


def open_unknown(grid: GridMap, min_width: float) -> npt.NDArray[np.bool_]:
    """Unknown cells of ``grid`` in unknown space at least ``min_width`` [m] across.

    A morphological opening of the unknown mask with a disc of ``min_width``: thinner unknown
    space is never seen into (the inside of a thick wall, the cells of a thin wall no ray
    happened to hit: at 1 deg azimuth rays are 17 cm apart at 10 m, a 5 cm wall line comes out
    dotted), so it is neither a frontier to visit nor an opening that keeps a room unconfirmed.
    The grid's border counts as unknown, so that space beyond the edge is not cut back.
    """
    unknown = grid.data < 0
    k = int(round(min_width / grid.resolution)) | 1  # odd: OpenCV centres only odd kernels
    if k < 3:
        return np.asarray(unknown, dtype=bool)
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    padded = np.pad(unknown.astype(np.uint8), k, constant_values=1)
    opened = cv2.morphologyEx(padded, cv2.MORPH_OPEN, disk)[k:-k, k:-k]
    return np.asarray(opened, dtype=bool)


def unseen_floor_reach(min_width: float, resolution: float) -> int:
    """[cells] how far beyond a box :func:`unseen_floor` reads: the opening's disc across
    (``min_width`` rounded to an odd number of cells, at most one more than rounded up) and the
    distance test's ``min_width``, plus a cell of margin."""
    return int(np.ceil(min_width / resolution)) + 3


def unseen_floor(
    grid: GridMap, min_width: float, free_threshold: int = 0, box: tuple[int, int, int, int] | None = None
) -> npt.NDArray[np.bool_]:
    """Unknown cells that may hide more floor: those of :func:`open_unknown`, and the thinner
    unknown space farther than ``min_width`` [m] from every occupied cell (value above
    ``free_threshold``).

    ``box``: (r0, r1, c0, c1) [cells], clipped to the grid: the answer for those cells only,
    computed on a crop widened by the reach of both tests (the opening's disc across and
    ``min_width``), so that it equals the whole map's there at a fraction of the cost.

    Thin unknown space is not always part of a wall. Where the rays of one scan end at the
    sensor's range, their tips leave a fringe of unknown cells between them, thinner than
    ``min_width``, all along the edge of what is seen, with the wide unknown space behind it;
    far from walls, thin gaps between two scans' coverage lie in the middle of a floor. Only
    unknown space near an occupied cell is a wall's inside or an unhit stretch of its face:
    the rest is floor not seen yet. (A disc of ``min_width`` across the fringe reaches no
    occupied cell, while every cell of a wall thinner than ``min_width``, or of a gap in a
    dotted wall line, lies within ``min_width`` of one of its hits.)
    """
    if box is not None:
        r0, r1 = max(box[0], 0), min(box[1], grid.rows)
        c0, c1 = max(box[2], 0), min(box[3], grid.cols)
        pad = unseen_floor_reach(min_width, grid.resolution)
        a0, b0 = max(r0 - pad, 0), max(c0 - pad, 0)
        part = grid.crop(a0, b0, r1 + pad, c1 + pad)
        inner = unseen_floor(part, min_width, free_threshold)
        return np.asarray(inner[r0 - a0 : r1 - a0, c0 - b0 : c1 - b0], dtype=bool)
    wide = open_unknown(grid, min_width)
    thin = (grid.data < 0) & ~wide
    if not thin.any():
        return wide
    # [m] to the nearest occupied cell (+inf when there is none); unknown and free cells alike
    dist = obstacle_distance(grid.data <= free_threshold) * grid.resolution
    return np.asarray(wide | (thin & (dist > min_width)), dtype=bool)


def anchor_offset(grid: GridMap) -> tuple[int, int]:
    """World-anchored index of the grid's cell (0, 0): map-frame origin at cell (0, 0), so that
    a cell keeps its index while a growing map's origin moves."""
    return int(round(grid.origin_y / grid.resolution)), int(round(grid.origin_x / grid.resolution))


DISTANCE_DTYPES = (np.float64, np.float32)


def obstacle_distance(
    free: npt.NDArray[np.bool_], scale: float = 1.0, dtype: type[np.floating[Any]] = np.float64
) -> npt.NDArray[Any]:
    """[cells] Euclidean distance from each cell's centre to the nearest cell that is not
    ``free`` (0 on those), as ``scipy.ndimage.distance_transform_edt(free)`` gives it, and +inf
    everywhere when every cell is free; times ``scale`` (e.g. the resolution, for metres).

    OpenCV's exact algorithm (``DIST_MASK_PRECISE``, Felzenszwalb and Huttenlocher's lower
    envelope of parabolas) runs several times faster than scipy's on map-sized grids; it works
    in float32, so the squared distances, which are integers between cell centres, are rounded
    back to them: in float64 the result equals scipy's to the last bit for distances up to
    about a thousand cells, and within float32's relative precision beyond. ``dtype`` float32
    gives the correctly rounded float32 of the same distance (the square roots of those
    integers) at half the memory: a map-sized float64 array is 90 MB at 11,000 m^2."""
    if dtype not in DISTANCE_DTYPES:
        raise ValueError(f"distance dtype must be one of {DISTANCE_DTYPES}, got {dtype!r}")
    free = np.asarray(free, dtype=bool)
    if free.all():
        return np.full(free.shape, np.inf, dtype=dtype)
    d = cv2.distanceTransform(free.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    if dtype is np.float64:
        d = d.astype(np.float64)
    # In place: three map-sized temporaries cost a third of the transform's own time.
    np.multiply(d, d, out=d)
    np.rint(d, out=d)
    np.sqrt(d, out=d)
    if scale != 1.0:
        np.multiply(d, dtype(scale), out=d)
    return np.asarray(d)


def beyond_window(
    rows: npt.NDArray[np.integer[Any]],
    cols: npt.NDArray[np.integer[Any]],
    window: tuple[int, int, int, int],
    shape: tuple[int, int],
) -> npt.NDArray[np.float64]:
    """[cells] (len(rows), len(cols)): from each cell (rows x cols, inside ``window`` = (i0,
    i1, j0, j1) of a grid of ``shape``) to the nearest cell beyond one of the window's edges
    (inf where every edge is on the grid's border). No obstacle outside the window lies nearer,
    so a transform of the window is exact at the cells whose distance is at most this."""
    i0, i1, j0, j1 = window
    h, w = shape
    rb = np.full(len(rows), np.inf)
    cb = np.full(len(cols), np.inf)
    if i0 > 0:
        rb = np.minimum(rb, rows - i0 + 1)
    if i1 < h:
        rb = np.minimum(rb, i1 - rows)
    if j0 > 0:
        cb = np.minimum(cb, cols - j0 + 1)
    if j1 < w:
        cb = np.minimum(cb, j1 - cols)
    return np.asarray(np.minimum(rb[:, None], cb[None, :]), dtype=np.float64)


def obstacle_distance_update(
    old_free: npt.NDArray[np.bool_],
    old_distance: npt.NDArray[Any],
    free: npt.NDArray[np.bool_],
    scale: float = 1.0,
) -> npt.NDArray[Any]:
    """``obstacle_distance(free, scale, old_distance.dtype)``, given that ``old_distance`` is
    that of ``old_free`` (same shape; ``scale``: e.g. the resolution, for metres): recomputed
    only where a changed cell can have moved a distance.

    A map that grows by a sensor sweep changes a small part of its cells, and a whole-map
    transform per map (0.2 s at 11,000 m²) kept an explorer busy. With R the box of changed
    cells, a cell p can change only if ``old_distance[p] >= dist(p, R)`` (its nearest
    obstacle is in R, or a new one in R is nearer): those cells A are transformed again in the
    box of A widened by a margin, doubled until every cell of A is nearer to an obstacle
    inside the box than to the box's inner edges (so no obstacle outside it can be nearer).
    The result equals the whole-map transform (the same exact algorithm on a box)."""
    old_free = np.asarray(old_free, dtype=bool)
    free = np.asarray(free, dtype=bool)
    dtype = np.float32 if old_distance.dtype == np.float32 else np.float64
    if old_free.shape != free.shape or old_distance.shape != free.shape:
        return obstacle_distance(free, scale, dtype)
    changed = old_free != free
    rows = np.flatnonzero(changed.any(axis=1))
    if not len(rows):
        return old_distance
    cols = np.flatnonzero(changed.any(axis=0))
    h, w = free.shape
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    top = float(old_distance.max())
    if not np.isfinite(top):
        return obstacle_distance(free, scale, dtype)  # nothing was an obstacle: every distance was inf
    reach = int(np.ceil(top / scale)) + 1
    # The cells that can change lie within ``reach`` of R; squared distances in cells, with a
    # tolerance that only ever takes in more cells (exact either way), relative too, for the
    # rounding of float32 distances.
    s0, s1, t0, t1 = max(r0 - reach, 0), min(r1 + reach, h), max(c0 - reach, 0), min(c1 + reach, w)
    dr = np.maximum(np.maximum(r0 - np.arange(s0, s1), np.arange(s0, s1) - (r1 - 1)), 0)
    dc = np.maximum(np.maximum(c0 - np.arange(t0, t1), np.arange(t0, t1) - (c1 - 1)), 0)
    od = old_distance[s0:s1, t0:t1].astype(np.float64) / scale
    affected = od * od * (1.0 + 1e-5) >= (dr * dr)[:, None] + (dc * dc)[None, :] - 1e-3
    ar = np.flatnonzero(affected.any(axis=1))
    ac = np.flatnonzero(affected.any(axis=0))
    a0, a1, b0, b1 = s0 + int(ar[0]), s0 + int(ar[-1]) + 1, t0 + int(ac[0]), t0 + int(ac[-1]) + 1
    mask = affected[a0 - s0 : a1 - s0, b0 - t0 : b1 - t0]
    margin = int(np.ceil(float(od[a0 - s0 : a1 - s0, b0 - t0 : b1 - t0].max()))) + 1
    rows_a, cols_a = np.arange(a0, a1), np.arange(b0, b1)
    while True:
        i0, i1, j0, j1 = max(a0 - margin, 0), min(a1 + margin, h), max(b0 - margin, 0), min(b1 + margin, w)
        sub = obstacle_distance(free[i0:i1, j0:j1], 1.0, dtype)[a0 - i0 : a1 - i0, b0 - j0 : b1 - j0]
        if bool(np.all((sub <= beyond_window(rows_a, cols_a, (i0, i1, j0, j1), (h, w))) | ~mask)):
            break
        margin *= 2
    out = old_distance.copy()
    if scale != 1.0:
        np.multiply(sub, dtype(scale), out=sub)  # the whole transform's rounding, in its dtype
    out[a0:a1, b0:b1] = np.where(mask, sub, old_distance[a0:a1, b0:b1])
    return out
