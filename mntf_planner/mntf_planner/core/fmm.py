"""Grid Eikonal planning with the Fast Marching Method (scikit-fmm), the paper's FMM baseline.

``geodesic_field`` solves ``|grad T| = 1`` (unit speed, so T is the geodesic distance [m]) from
the goal over the robot's safe cells, optionally restricted to a domain mask (one room, for the
planner's fallback). ``extract_path`` descends the field from the start over 8-connected safe
cells (a diagonal move only where both orthogonal neighbours are safe, so no corner is cut)
and ``shortcut`` then straightens the staircase with line-of-sight checks against the same
collision rule, which keeps clearance by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import skfmm

from mntf_planner.core.clearance import ClearanceMap, path_is_safe, polyline_length, segments_safe
from mntf_planner.errors import NoValidPath

_NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])
_STEP = np.hypot(_NEIGHBOURS[:, 0], _NEIGHBOURS[:, 1])


@dataclass(frozen=True, eq=False)
class GeodesicField:
    """Distance-to-goal [m] on the grid (inf where unreachable) and the goal cell."""

    distance: npt.NDArray[np.float64]
    goal_cell: tuple[int, int]


def geodesic_field(
    cmap: ClearanceMap,
    goal_cell: tuple[int, int],
    domain: npt.NDArray[np.bool_] | None = None,
) -> GeodesicField:
    """FMM distance field from ``goal_cell`` over safe cells (and ``domain`` when given)."""
    allowed = cmap.safe if domain is None else (cmap.safe & domain)
    gr, gc = goal_cell
    if not allowed[gr, gc]:
        raise NoValidPath(f"goal cell {goal_cell} is not a safe cell of the domain")
    # Crop to the bounding box of the allowed region holding the goal: FMM cost scales with area.
    rows = np.flatnonzero(allowed.any(axis=1))
    cols = np.flatnonzero(allowed.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    sub = allowed[r0:r1, c0:c1]
    phi = np.ones(sub.shape)
    phi[gr - r0, gc - c0] = -1.0
    masked = np.ma.MaskedArray(phi, mask=~sub)
    res = cmap.grid.resolution
    try:
        d = skfmm.distance(masked, dx=res)
    except ValueError as exc:  # raised when the zero contour vanishes under the mask
        raise NoValidPath(f"fast marching failed: {exc}") from exc
    dist = np.full(allowed.shape, np.inf)
    filled = np.ma.filled(d, np.inf)
    # skfmm measures to the zero contour (half a cell from the goal centre): add it back.
    filled = np.where(np.isfinite(filled), np.abs(filled) + 0.5 * res, np.inf)
    filled[gr - r0, gc - c0] = 0.0
    dist[r0:r1, c0:c1] = filled
    return GeodesicField(dist, (gr, gc))


def extract_path(cmap: ClearanceMap, fld: GeodesicField, start_cell: tuple[int, int]) -> npt.NDArray[np.int64]:
    """Steepest 8-connected descent of the distance field from ``start_cell`` to the goal."""
    dist = fld.distance
    safe = np.isfinite(dist)
    rows, cols = dist.shape
    r, c = start_cell
    if not safe[r, c]:
        raise NoValidPath("start is not connected to the goal through safe cells")
    cells = [(r, c)]
    limit = rows * cols
    while (r, c) != fld.goal_cell:
        best, best_val = None, dist[r, c]
        for k, (dr, dc) in enumerate(_NEIGHBOURS):
            nr, nc = r + dr, c + dc
            if not (0 <= nr < rows and 0 <= nc < cols) or not safe[nr, nc]:
                continue
            if dr and dc and not (safe[r + dr, c] and safe[r, c + dc]):
                continue
            # Prefer the neighbour that lowers the distance most per metre moved.
            val = dist[nr, nc] + 1e-9 * _STEP[k]
            if val < best_val:
                best, best_val = (nr, nc), val
        if best is None:
            raise NoValidPath("distance field descent stalled (no lower safe neighbour)")
        r, c = best
        cells.append(best)
        if len(cells) > limit:
            raise NoValidPath("distance field descent did not reach the goal")
    return np.array(cells, dtype=np.int64)


def shortcut(cmap: ClearanceMap, points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Greedy line-of-sight smoothing: keep only the vertices needed to stay safe.

    From each kept vertex the candidates i+1, i+2, i+4, ... are checked in one vectorised call,
    then the gap after the farthest visible one is bisected (visibility is not strictly monotone
    along the path, so this is a heuristic; safety is still exact: every kept straight segment
    passed the checker)."""
    pts = np.asarray(points, dtype=float)
    if len(pts) <= 2:
        return pts
    out = [pts[0]]
    i, n = 0, len(pts)
    while i < n - 1:
        cand = i + (1 << np.arange(int(np.log2(n - 1 - i)) + 1))
        cand = np.append(cand[cand < n - 1], n - 1)
        ok = segments_safe(cmap, np.repeat(pts[i][None], len(cand), axis=0), pts[cand])
        # The first candidate that fails ends the doubling, as a sequential search would.
        first_bad = int(np.argmin(ok)) if not ok.all() else len(cand)
        lo = int(cand[first_bad - 1]) if first_bad > 0 else i + 1
        hi = int(cand[first_bad]) - 1 if first_bad < len(cand) else lo
        while lo < hi:
            mid = (lo + hi + 1) // 2
            if segments_safe(cmap, pts[i][None], pts[mid][None])[0]:
                lo = mid
            else:
                hi = mid - 1
        i = max(lo, i + 1)
        out.append(pts[i])
    return np.array(out)


@dataclass(frozen=True, eq=False)
class GridPath:
    points: npt.NDArray[np.float64]  # [m] (N, 2), frame map, start first
    length: float  # [m] length of the returned polyline
    geodesic: float  # [m] FMM distance from start to goal (the shortest-path reference)


def plan_fmm(
    cmap: ClearanceMap,
    start: tuple[float, float],
    goal: tuple[float, float],
    domain: npt.NDArray[np.bool_] | None = None,
    smooth: bool = True,
) -> GridPath:
    """Plan start -> goal [m] on the grid; raises NoValidPath when no safe route exists."""
    grid = cmap.grid
    sr, sc = (int(v) for v in grid.world_to_cell(start[0], start[1]))
    gr, gc = (int(v) for v in grid.world_to_cell(goal[0], goal[1]))
    fld = geodesic_field(cmap, (gr, gc), domain)
    if not np.isfinite(fld.distance[sr, sc]):
        raise NoValidPath("no safe route between start and goal on the grid")
    cells = extract_path(cmap, fld, (sr, sc))
    xs, ys = grid.cell_to_world(cells[:, 0], cells[:, 1])
    pts = np.column_stack([xs, ys])
    pts[0] = start
    pts[-1] = goal
    if not path_is_safe(cmap, pts):
        # The exact endpoints can sit in a corner of their cell: keep the cell centres then.
        pts = np.column_stack([xs, ys])
    if smooth:
        pts = shortcut(cmap, pts)
    if not path_is_safe(cmap, pts):
        raise NoValidPath("grid path failed the clearance check")
    return GridPath(pts, polyline_length(pts), float(fld.distance[sr, sc]))
