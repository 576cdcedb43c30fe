"""Grid Eikonal planning with the Fast Marching Method (scikit-fmm), the paper's FMM baseline.

``geodesic_field`` solves ``|grad T| = 1`` (unit speed, so T is the geodesic distance [m]) from
the goal over the robot's safe cells, optionally restricted to a domain mask (one room, for the
planner's fallback). ``extract_path`` descends the field from the start over 8-connected safe
cells (a diagonal move only where both orthogonal neighbours are safe, so no corner is cut)
and ``shortcut`` then straightens the staircase with line-of-sight checks against the same
collision rule, which keeps clearance by construction.

``plan_fmm_windowed`` plans in a box around start and goal first and keeps that path only when
it is provably the whole grid's shortest: any path that leaves the box is at least as long as
the straight distances from start and from goal to the box's open edges. A box whose path
is no such proof is grown to half that path's length, which makes it one. On a large map the
box is a small part of it, and so are the solver's arrays. When the whole grid must be solved,
``StartFields`` lets the requests from one start share one solve: the field from the start
serves every goal (the geodesic is symmetric; the path is descended from the goal and
reversed), as when an explorer weighs several candidate views from where the robot stands.
Before any solve it floods the safe cells from the start (``reach``, OpenCV's flood fill, a
byte a cell): a goal outside the start's component is refused without marching the grid, and
the whole-grid solve covers that component's box only.

On a large map the whole grid is marched on 2 x 2 blocks first (``CoarseField``): a block
counts when all four of its cells are in the start's component, so two blocks that share an
edge are joined through safe cells, and a path down the blocks' field is safe by the same
collision rule before it is shortened and checked. The solver's arrays are then a quarter of
the cells; the path is near the shortest, not a proof of it, and a goal no block serves (a
passage narrower than a block) is marched on the grid's own cells as before.
"""

from __future__ import annotations

import contextlib
import math
import threading
from dataclasses import dataclass
from typing import Any, TypeVar

import cv2
import numpy as np
import numpy.typing as npt
import skfmm

from mntf_planner.core.clearance import ClearanceMap, path_is_safe, polyline_length, segments_safe
from mntf_planner.errors import NoValidPath

_NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])
_STEP = np.hypot(_NEIGHBOURS[:, 0], _NEIGHBOURS[:, 1])
_T = TypeVar("_T", bound=np.generic)


@dataclass(frozen=True, eq=False)
class Window:
    """A search domain: the cells (``r0 + i``, ``c0 + j``) where ``mask[i, j]``.

    A room's domain is a small box of a large map; searches and their distance fields stay in
    the box, so their cost follows the room, not the building.
    """

    r0: int
    c0: int
    mask: npt.NDArray[np.bool_]

    @property
    def box(self) -> tuple[slice, slice]:
        h, w = self.mask.shape
        return slice(self.r0, self.r0 + h), slice(self.c0, self.c0 + w)

    def clipped(self, shape: tuple[int, ...]) -> Window:
        """The part of the window on a grid of ``shape`` (rows, cols)."""
        h, w = self.mask.shape
        r0, c0 = max(self.r0, 0), max(self.c0, 0)
        r1, c1 = min(self.r0 + h, shape[0]), min(self.c0 + w, shape[1])
        if r1 <= r0 or c1 <= c0:
            return Window(0, 0, np.zeros((0, 0), dtype=bool))
        return Window(r0, c0, self.mask[r0 - self.r0 : r1 - self.r0, c0 - self.c0 : c1 - self.c0])

    def holds(self, cell: tuple[int, int]) -> bool:
        """Grid cell (row, col) is one of the window's cells."""
        i, j = cell[0] - self.r0, cell[1] - self.c0
        h, w = self.mask.shape
        return 0 <= i < h and 0 <= j < w and bool(self.mask[i, j])


def reach(cmap: ClearanceMap, cell: tuple[int, int]) -> Window | None:
    """The safe cells 4-connected to ``cell`` over their bounding box (None when ``cell`` is
    no safe cell): exactly the cells a march from ``cell`` reaches, since the solver's stencil
    joins a cell to its four axis neighbours only (two safe cells touching at a corner are not
    joined, and the descent never cuts such a corner either). A byte a cell while it runs,
    against the solver's 35."""
    safe = cmap.safe
    r, c = cell
    if not (0 <= r < safe.shape[0] and 0 <= c < safe.shape[1]) or not safe[r, c]:
        return None
    mask = np.zeros((safe.shape[0] + 2, safe.shape[1] + 2), dtype=np.uint8)
    # MASK_ONLY leaves the image as it is: the safe mask is read through a byte view, no copy.
    flags = 4 | cv2.FLOODFILL_MASK_ONLY | (1 << 8)
    _, _, _, (x, y, w, h) = cv2.floodFill(safe.view(np.uint8), mask, (c, r), 0, 0, 0, flags)
    return Window(y, x, mask[1 + y : 1 + y + h, 1 + x : 1 + x + w].astype(bool))


@dataclass(frozen=True, eq=False)
class GeodesicField:
    """Distance-to-goal [m] over a box of the grid (inf where unreachable) and the goal cell."""

    distance: npt.NDArray[np.floating[Any]]  # [m] over the box starting at ``offset``
    goal_cell: tuple[int, int]
    offset: tuple[int, int] = (0, 0)  # grid (row, col) of distance[0, 0]

    def at(self, rows: npt.ArrayLike, cols: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """[m] distance at grid cells (inf outside the box)."""
        r = np.asarray(rows, dtype=np.int64) - self.offset[0]
        c = np.asarray(cols, dtype=np.int64) - self.offset[1]
        h, w = self.distance.shape
        inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
        out = np.full(np.shape(r), np.inf)
        out[inside] = self.distance[r[inside], c[inside]]
        return out


def geodesic_field(
    cmap: ClearanceMap,
    goal_cell: tuple[int, int],
    domain: npt.NDArray[np.bool_] | Window | None = None,
) -> GeodesicField:
    """FMM distance field from ``goal_cell`` over safe cells (and ``domain`` when given: a
    mask of the whole grid or a :class:`Window`)."""
    if isinstance(domain, Window):
        w = domain.clipped(cmap.safe.shape)
        allowed = cmap.safe[w.box] & w.mask
        br, bc = w.r0, w.c0
    else:
        allowed = cmap.safe if domain is None else (cmap.safe & domain)
        br, bc = 0, 0
    gr, gc = goal_cell
    filled, (r0, c0) = _march(allowed, (gr - br, gc - bc), cmap.grid.resolution, f"goal cell {goal_cell}")
    return GeodesicField(filled, (gr, gc), (br + r0, bc + c0))


def _march(
    allowed: npt.NDArray[np.bool_], cell: tuple[int, int], dx: float, what: str
) -> tuple[npt.NDArray[np.float64], tuple[int, int]]:
    """Distance [m] from ``cell`` over the ``allowed`` cells of spacing ``dx`` [m], on the
    bounding box of the allowed cells, and that box's offset in ``allowed``."""
    lr, lc = cell
    if not (0 <= lr < allowed.shape[0] and 0 <= lc < allowed.shape[1]) or not allowed[lr, lc]:
        raise NoValidPath(f"{what} is not a safe cell of the domain")
    # Crop to the bounding box of the allowed region holding the goal: FMM cost scales with area.
    rows = np.flatnonzero(allowed.any(axis=1))
    cols = np.flatnonzero(allowed.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    sub = allowed[r0:r1, c0:c1]
    phi = np.ones(sub.shape)
    phi[lr - r0, lc - c0] = -1.0
    masked = np.ma.MaskedArray(phi, mask=~sub)
    try:
        d = skfmm.distance(masked, dx=dx)
    except ValueError as exc:  # raised when the zero contour vanishes under the mask
        raise NoValidPath(f"fast marching failed: {exc}") from exc
    # In place, each input freed as soon as it is used: on a whole large map every temporary
    # is another map-sized float64 array (64 MB at 20,000 m²).
    del masked, phi
    filled = np.ma.filled(d, np.inf)
    del d
    # skfmm measures to the zero contour (half a cell from the goal centre): add it back.
    np.abs(filled, out=filled)
    filled += 0.5 * dx  # unreachable cells stay inf
    filled[lr - r0, lc - c0] = 0.0
    return filled, (r0, c0)


def extract_path(cmap: ClearanceMap, fld: GeodesicField, start_cell: tuple[int, int]) -> npt.NDArray[np.int64]:
    """Steepest 8-connected descent of the distance field from ``start_cell`` to the goal
    (grid cells; the descent runs in the field's box)."""
    dist = fld.distance
    safe = np.isfinite(dist)
    rows, cols = dist.shape
    r0, c0 = fld.offset
    r, c = start_cell[0] - r0, start_cell[1] - c0
    goal = (fld.goal_cell[0] - r0, fld.goal_cell[1] - c0)
    if not (0 <= r < rows and 0 <= c < cols) or not safe[r, c]:
        raise NoValidPath("start is not connected to the goal through safe cells")
    cells = [(r, c)]
    limit = rows * cols
    while (r, c) != goal:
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
    return np.array(cells, dtype=np.int64) + np.array([r0, c0], dtype=np.int64)


def descent(fld: GeodesicField) -> npt.NDArray[np.int64]:
    """Each cell's next cell on :func:`extract_path`'s descent, as a flat index into the
    field's box (-1: the descent stalls there), for a field that many starts descend: the
    same neighbour rule, tried in the same order with the same strict comparison, over the
    whole box at once, so that each start then only follows pointers."""
    dist = fld.distance
    rows, cols = dist.shape
    pad_d = np.full((rows + 2, cols + 2), np.inf)
    pad_d[1:-1, 1:-1] = dist
    pad_s = np.isfinite(pad_d)

    def shifted(a: npt.NDArray[_T], dr: int, dc: int) -> npt.NDArray[_T]:
        return a[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]

    best = dist.copy()
    nxt = np.full((rows, cols), -1, dtype=np.int64)
    here = np.arange(rows * cols, dtype=np.int64).reshape(rows, cols)
    for k, (dr, dc) in enumerate(_NEIGHBOURS.tolist()):
        ok = shifted(pad_s, dr, dc)
        if dr and dc:
            ok = ok & shifted(pad_s, dr, 0) & shifted(pad_s, 0, dc)
        val = shifted(pad_d, dr, dc) + 1e-9 * _STEP[k]
        better = ok & (val < best)
        best[better] = val[better]
        nxt[better] = here[better] + (dr * cols + dc)
    return nxt


def follow_descent(
    fld: GeodesicField, nxt: npt.NDArray[np.int64], start_cell: tuple[int, int]
) -> npt.NDArray[np.int64]:
    """:func:`extract_path` by the pointers of :func:`descent` (the same cells, the same errors)."""
    rows, cols = fld.distance.shape
    r0, c0 = fld.offset
    r, c = start_cell[0] - r0, start_cell[1] - c0
    if not (0 <= r < rows and 0 <= c < cols) or not np.isfinite(fld.distance[r, c]):
        raise NoValidPath("start is not connected to the goal through safe cells")
    goal = (fld.goal_cell[0] - r0) * cols + (fld.goal_cell[1] - c0)
    flat = nxt.ravel()
    i = r * cols + c
    cells = [i]
    limit = rows * cols
    while i != goal:
        i = int(flat[i])
        if i < 0:
            raise NoValidPath("distance field descent stalled (no lower safe neighbour)")
        cells.append(i)
        if len(cells) > limit:
            raise NoValidPath("distance field descent did not reach the goal")
    at = np.array(cells, dtype=np.int64)
    return np.column_stack([at // cols + r0, at % cols + c0])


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
    domain: npt.NDArray[np.bool_] | Window | None = None,
    smooth: bool = True,
) -> GridPath:
    """Plan start -> goal [m] on the grid; raises NoValidPath when no safe route exists."""
    gr, gc = (int(v) for v in cmap.grid.world_to_cell(goal[0], goal[1]))
    return path_on_field(cmap, geodesic_field(cmap, (gr, gc), domain), start, goal, smooth)


def path_on_field(
    cmap: ClearanceMap,
    fld: GeodesicField,
    start: tuple[float, float],
    goal: tuple[float, float],
    smooth: bool = True,
    steps: npt.NDArray[np.int64] | None = None,
) -> GridPath:
    """``plan_fmm`` on a field already solved for ``goal``'s cell: one field (and its
    ``steps``, :func:`descent`) serves every start bound for the same goal (the roadmap's
    entry pairs of a room)."""
    grid = cmap.grid
    sr, sc = (int(v) for v in grid.world_to_cell(start[0], start[1]))
    geodesic = float(fld.at(sr, sc))
    if not np.isfinite(geodesic):
        raise NoValidPath("no safe route between start and goal on the grid")
    cells = extract_path(cmap, fld, (sr, sc)) if steps is None else follow_descent(fld, steps, (sr, sc))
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
    return GridPath(pts, polyline_length(pts), geodesic)


def _block_centres(
    cmap: ClearanceMap, origin: tuple[int, int], k: int, blocks: npt.NDArray[np.int64]
) -> npt.NDArray[np.float64]:
    """[m] (N, 2) map-frame centres of blocks (row, col) of ``k`` x ``k`` cells, block (0, 0)
    starting at grid cell ``origin``."""
    half = 0.5 * k - 0.5  # from a block's first cell to its centre [cells]
    xs, ys = cmap.grid.cell_to_world(origin[0] + k * blocks[:, 0] + half, origin[1] + k * blocks[:, 1] + half)
    return np.column_stack([xs, ys])


def _nearest_block(
    cmap: ClearanceMap,
    origin: tuple[int, int],
    k: int,
    xy: tuple[float, float],
    usable: npt.NDArray[np.bool_],
    ring: int = 2,
) -> tuple[tuple[int, int], float] | None:
    """The block nearest ``xy`` [m] among the ``usable`` ones (a mask over blocks) within
    ``ring`` blocks of the one holding it whose centre a straight segment from ``xy`` reaches
    on safe cells, and that segment's length [m] (None: no such block)."""
    r, c = (int(v) for v in cmap.grid.world_to_cell(xy[0], xy[1]))
    br, bc = (r - origin[0]) // k, (c - origin[1]) // k
    rows, cols = usable.shape
    ii, jj = np.mgrid[max(br - ring, 0) : min(br + ring + 1, rows), max(bc - ring, 0) : min(bc + ring + 1, cols)]
    cand = np.column_stack([ii.ravel(), jj.ravel()]).astype(np.int64)
    cand = cand[usable[cand[:, 0], cand[:, 1]]]
    if not len(cand):
        return None
    at = _block_centres(cmap, origin, k, cand)
    gap = np.hypot(at[:, 0] - xy[0], at[:, 1] - xy[1])
    order = np.argsort(gap, kind="stable")
    ok = segments_safe(cmap, np.repeat(np.asarray(xy, dtype=float)[None], len(order), axis=0), at[order])
    if not ok.any():
        return None
    best = int(order[int(np.argmax(ok))])
    return (int(cand[best, 0]), int(cand[best, 1])), float(gap[best])


@dataclass(frozen=True, eq=False)
class CoarseField:
    """Distance [m] from a start over blocks of ``k`` x ``k`` grid cells, each block one whose
    cells all belong to the start's :func:`reach`, so that a move between two blocks that share
    an edge stays on safe cells. For ``k`` = 2 the solver marches a quarter of the cells, about
    9 bytes per grid cell against 35, and the field kept is a byte per grid cell."""

    blocks: GeodesicField  # over block indices; ``goal_cell`` is the source block
    origin: tuple[int, int]  # grid (row, col) of block (0, 0)'s first cell
    k: int  # [cells] block side


def coarse_field(cmap: ClearanceMap, within: Window, start: tuple[float, float], k: int = 2) -> CoarseField:
    """The :class:`CoarseField` of ``start`` [m] over the blocks of ``within`` (the start's
    reach), solved from the usable block nearest the start that it sees (NoValidPath: none)."""
    h, w = within.mask.shape[0] // k, within.mask.shape[1] // k
    # A block is usable when all its cells are: the min-pool of the reach over k x k blocks.
    usable: npt.NDArray[np.bool_] = np.asarray(within.mask[: h * k, : w * k].reshape(h, k, w, k).all(axis=(1, 3)))
    origin = (within.r0, within.c0)
    src = _nearest_block(cmap, origin, k, start, usable)
    if src is None:
        raise NoValidPath("no block of the coarse grid next to the start")
    dist, (r0, c0) = _march(usable, src[0], k * cmap.grid.resolution, "the start's block")
    del usable
    return CoarseField(GeodesicField(dist.astype(np.float32), src[0], (r0, c0)), origin, k)


def coarse_path(
    cmap: ClearanceMap, cf: CoarseField, start: tuple[float, float], goal: tuple[float, float], smooth: bool = True
) -> GridPath:
    """A path start -> goal [m] through ``cf``'s blocks: from the goal to the nearest block of
    the field it sees, down the field's steepest descent to the start's block, reversed, then
    shortened and checked on the grid like any grid path (NoValidPath when a step fails). Its
    length is within a block or two of the grid's shortest path, not a proof of it."""
    d = cf.blocks.distance
    r0, c0 = cf.blocks.offset
    usable = np.zeros((d.shape[0] + r0, d.shape[1] + c0), dtype=bool)
    usable[r0:, c0:] = np.isfinite(d)
    entry = _nearest_block(cmap, cf.origin, cf.k, goal, usable)
    del usable
    if entry is None:
        raise NoValidPath("the goal sees no block of the coarse grid that the start reaches")
    blocks = extract_path(cmap, cf.blocks, entry[0])[::-1]
    centres = _block_centres(cmap, cf.origin, cf.k, blocks)
    src = centres[0]
    pts = np.vstack([np.asarray(start, dtype=float)[None], centres, np.asarray(goal, dtype=float)[None]])
    geodesic = math.hypot(start[0] - src[0], start[1] - src[1]) + float(cf.blocks.at(*entry[0])) + entry[1]
    if smooth:
        pts = shortcut(cmap, pts)
    if not path_is_safe(cmap, pts):
        raise NoValidPath("the coarse grid's path failed the clearance check")
    return GridPath(pts, polyline_length(pts), geodesic)


class StartFields:
    """The whole grid's distance field from the last start solved, for the next goals planned
    from that start on the same clearance map (one solve instead of one per goal).

    A whole-map solve of an 11,000 m^2 map takes one to two seconds and 170 MB while it runs
    (scikit-fmm's inputs, flags and output: about 35 bytes a cell of the safe cells' box); the
    field kept is 4 bytes a cell of that box (float32). One field is kept, of one clearance
    map; a solve holds the lock, so concurrent requests never run two whole-map solves at once.
    With it the start's :func:`reach` is kept (a byte a cell of its box): a goal it does not
    hold needs no solve to be refused, as when a view lies behind a doorway too narrow for the
    radius asked.
    """

    def __init__(self, map_work: threading.RLock | None = None) -> None:
        """``map_work``: the owner's lock for map-sized work, held by every grid solve
        (:meth:`solving`), so that none runs beside the owner's other map-sized steps."""
        self._lock = threading.Lock()  # the kept key, field and reach
        self._map_work = map_work if map_work is not None else threading.RLock()
        self._key: tuple[ClearanceMap, tuple[int, int]] | None = None
        self._field: GeodesicField | None = None
        self._reach: Window | None = None  # of ``_key``'s start on its map
        self._coarse: CoarseField | None = None  # of ``_key``'s start on its map
        self.solves = 0  # whole-map solves made
        self.hits = 0  # goals served by a field solved before
        self.refusals = 0  # goals refused by the start's reach, with no solve
        self.box_solves = 0  # boxes solved by plan_fmm_windowed before or instead of the whole grid
        self.coarse_solves = 0  # whole-map solves on the coarse grid (:class:`CoarseField`)
        self.coarse_misses = 0  # goals a coarse field did not serve, planned on the whole grid then

    def _take(self, cmap: ClearanceMap, start_cell: tuple[int, int]) -> Window | None:
        """(Under the lock.) Make ``(cmap, start_cell)`` the key, the start's reach computed."""
        key = self._key
        if key is None or key[0] is not cmap or key[1] != start_cell:
            # The old field and reach go before the new ones are made.
            self._key, self._field, self._reach, self._coarse = None, None, None, None
            self._reach = reach(cmap, start_cell)
            self._key = (cmap, start_cell)
        return self._reach

    def reaches(self, cmap: ClearanceMap, start_cell: tuple[int, int], goal_cell: tuple[int, int]) -> bool:
        """``goal_cell`` is safe and connected to ``start_cell`` through safe cells (False also
        when the start is no safe cell); a False counts as a refusal."""
        with self._lock:
            w = self._take(cmap, start_cell)
            ok = w is not None and w.holds(goal_cell)
            self.refusals += not ok
            return ok

    def field(self, cmap: ClearanceMap, start_cell: tuple[int, int]) -> GeodesicField:
        """The field from ``start_cell`` over ``cmap``'s safe cells connected to it
        (NoValidPath as :func:`geodesic_field`)."""
        with self._lock:
            w = self._take(cmap, start_cell)
            if self._field is not None:
                self.hits += 1
                return self._field
            with self._map_work:
                fld = geodesic_field(cmap, start_cell, w)
                # Kept in float32, half the solver's float64, as it is held until the next map:
                # metres to 1e-4 over a kilometre, where the descent's next cell is most of a
                # cell lower.
                fld = GeodesicField(fld.distance.astype(np.float32), fld.goal_cell, fld.offset)
            self._field = fld
            self.solves += 1
            return fld

    def coarse(self, cmap: ClearanceMap, start: tuple[float, float]) -> CoarseField:
        """The :class:`CoarseField` from ``start`` [m] over ``cmap``'s safe cells connected to
        it, kept for the next goals from the same start (NoValidPath as :func:`coarse_field`)."""
        sr, sc = (int(v) for v in cmap.grid.world_to_cell(start[0], start[1]))
        with self._lock:
            w = self._take(cmap, (sr, sc))
            if w is None:
                raise NoValidPath("the start is no safe cell")
            if self._coarse is not None:
                self.hits += 1
                return self._coarse
            with self._map_work:
                cf = coarse_field(cmap, w, start)
            self._coarse = cf
            self.coarse_solves += 1
            return cf

    def solving(self) -> threading.RLock:
        """The lock a grid solve holds while it runs (a box solve too: a box around a far
        goal can be as large as the map)."""
        return self._map_work

    def reach_box(self, cmap: ClearanceMap, start_cell: tuple[int, int]) -> tuple[int, int, int, int] | None:
        """(row0, row1, col0, col1), the half-open box of the cells a path from ``start_cell``
        can reach on ``cmap`` (None when the start is no safe cell): every path stays in it."""
        with self._lock:
            w = self._take(cmap, start_cell)
            if w is None:
                return None
            h, wd = w.mask.shape
            return w.r0, w.r0 + h, w.c0, w.c0 + wd

    def holds(self, cmap: ClearanceMap, start_cell: tuple[int, int]) -> bool:
        """A field from ``start_cell`` over ``cmap`` is kept (a goal then needs no solve)."""
        key = self._key
        return key is not None and key[0] is cmap and key[1] == start_cell and self._field is not None

    def clear(self) -> None:
        """Drop the field and reach kept (their map is no longer the latest), and the map the
        key holds. Never waits: not for a solve running meanwhile (the next one replaces what
        that one keeps), nor for the owner's other map-sized work. Without the lock a reader
        may see the key dropped and a field still set, or the reverse: either makes the next
        request take its start afresh, and a field is only ever stored by the locked step
        that set its key."""
        self._key = None
        self._field, self._reach, self._coarse = None, None, None


def plan_fmm_from_start(
    cmap: ClearanceMap,
    fields: StartFields,
    start: tuple[float, float],
    goal: tuple[float, float],
    smooth: bool = True,
    coarse_cells: int = 0,
) -> GridPath:
    """:func:`plan_fmm` on the whole grid with the field from ``start`` (kept in ``fields``):
    the steepest descent from the goal, reversed, then shortened like any grid path. The
    geodesic is the field's value at the goal (the discrete fields from either end agree to
    about 1e-3 of it).

    When the start's reach spans a box of more than ``coarse_cells`` cells (0: never) and no
    field of the whole grid is kept for it, the path comes from the start's
    :class:`CoarseField` (:func:`coarse_path`): near the shortest, not a proof of it, for a
    quarter of the solver's memory. A goal the coarse field does not serve (a passage narrower
    than its blocks, a path that fails the check) is planned on the whole grid as before."""
    grid = cmap.grid
    sr, sc = (int(v) for v in grid.world_to_cell(start[0], start[1]))
    if coarse_cells > 0 and not fields.holds(cmap, (sr, sc)):
        box = fields.reach_box(cmap, (sr, sc))
        if box is not None and (box[1] - box[0]) * (box[3] - box[2]) > coarse_cells:
            try:
                return coarse_path(cmap, fields.coarse(cmap, start), start, goal, smooth)
            except NoValidPath:
                fields.coarse_misses += 1
    fld = fields.field(cmap, (sr, sc))
    back = path_on_field(cmap, fld, goal, start, smooth=False)
    pts = back.points[::-1].copy()
    if smooth:
        pts = shortcut(cmap, pts)
    if not path_is_safe(cmap, pts):
        raise NoValidPath("grid path failed the clearance check")
    return GridPath(pts, polyline_length(pts), back.geodesic)


def way_out(cell: tuple[int, int], open_edges: list[tuple[int, int]], res: float) -> float:
    """[m] the straight distance from ``cell`` to the nearest of a box's ``open_edges``
    ((axis, row or column) pairs): no path leaves the box shorter than that."""
    return float(min(abs(cell[axis] - at) for axis, at in open_edges) * res)


def plan_fmm_windowed(
    cmap: ClearanceMap,
    start: tuple[float, float],
    goal: tuple[float, float],
    min_margin: float = 10.0,  # [m]
    smooth: bool = True,
    fields: StartFields | None = None,
    whole_share: float = 0.5,
    coarse_cells: int = 0,
) -> GridPath:
    """``plan_fmm`` on the whole grid, solved in boxes first: start and goal's bounding box
    grown on every side by a margin, at first their distance (at least ``min_margin``). A
    box's path is the answer when its geodesic ``G`` is no longer than the shortest way out of
    the box and back (the straight distance from start to the nearest open box edge, plus
    goal's): then no path through the rest of the grid can be shorter. A box edge is open when
    cells a path from the start can reach lie beyond it: with ``fields``, the start's
    :func:`reach` bounds every path, so an edge on or past the reach's box is closed.

    A box whose path is no proof is grown to a margin of ``G / 2``, which makes its path one
    (both ways out are then at least ``G / 2``); a box with no path at all, to three times its
    margin. The grown box is solved while it covers at most ``whole_share`` of the domain
    (the reach's box, or the grid); past that the whole grid is solved (from the start with
    ``fields``, which keeps that field for the next goals from the same start: those need no
    box then). A solve's arrays follow the area of its box (35 bytes a cell), so a route that
    needs a few tens of metres around it never holds the whole map's. With ``fields`` a goal
    that the start's safe cells do not reach is refused first, with no solve at all.

    With ``fields`` and ``coarse_cells`` > 0, no box of more than ``coarse_cells`` cells is
    solved: past that size the whole map is planned as :func:`plan_fmm_from_start` does, on its
    coarse grid first, so that no solve on the grid's own cells spans more than that many
    cells unless the coarse grid misses the goal."""
    grid = cmap.grid
    res = grid.resolution
    sr, sc = (int(v) for v in grid.world_to_cell(start[0], start[1]))
    gr, gc = (int(v) for v in grid.world_to_cell(goal[0], goal[1]))
    rows, cols = cmap.safe.shape

    def whole() -> GridPath:
        if fields is None:
            return plan_fmm(cmap, start, goal, smooth=smooth)
        return plan_fmm_from_start(cmap, fields, start, goal, smooth, coarse_cells)

    if fields is not None and not fields.reaches(cmap, (sr, sc), (gr, gc)):
        raise NoValidPath(
            "no safe route between start and goal on the grid (the start's safe cells do not reach the goal)"
        )
    if fields is not None and fields.holds(cmap, (sr, sc)):
        return whole()  # the whole grid's field from this start is kept: no box to solve
    bound = fields.reach_box(cmap, (sr, sc)) if fields is not None else None
    lo_r, hi_r, lo_c, hi_c = bound if bound is not None else (0, rows, 0, cols)
    domain = (hi_r - lo_r) * (hi_c - lo_c)
    coarse = fields is not None and coarse_cells > 0
    margin = max(min_margin, math.hypot(start[0] - goal[0], start[1] - goal[1])) / res  # [cells]
    first = True
    while True:
        r0, r1 = max(int(min(sr, gr) - margin), lo_r), min(int(max(sr, gr) + margin) + 1, hi_r)
        c0, c1 = max(int(min(sc, gc) - margin), lo_c), min(int(max(sc, gc) + margin) + 1, hi_c)
        # Edges on the domain's border cannot be crossed: they bound nothing.
        edges = [(r0 > lo_r, 0, r0), (r1 < hi_r, 0, r1 - 1), (c0 > lo_c, 1, c0), (c1 < hi_c, 1, c1 - 1)]
        open_edges = [(axis, at) for is_open, axis, at in edges if is_open]
        # The first box is always tried (it is small); a grown one only while it is well short
        # of the whole domain, whose solve the next goals from this start can share.
        cells = (r1 - r0) * (c1 - c0)
        if not open_edges or (not first and cells > whole_share * domain) or (coarse and cells > coarse_cells):
            return whole()
        first = False
        try:
            if fields is not None:
                fields.box_solves += 1
            with fields.solving() if fields is not None else contextlib.nullcontext():
                box = geodesic_field(cmap, (gr, gc), Window(r0, c0, np.ones((r1 - r0, c1 - c0), dtype=bool)))
            gp = path_on_field(cmap, box, start, goal, smooth)
            del box  # the box's field, before a larger solve may follow
        except NoValidPath:
            margin *= 3.0
            continue
        if gp.geodesic <= way_out((sr, sc), open_edges, res) + way_out((gr, gc), open_edges, res):
            return gp
        # Two cells more than half the geodesic: ways out of at least G / 2 each, whatever the
        # rounding of the box to cells.
        margin = max(margin * 1.5, gp.geodesic / (2.0 * res) + 2.0)
