"""Morphological room segmentation with confirmed-room freezing (paper Sec. IV.A.1).

1. Free space ``F`` (grid value 0; occupied and unknown cells are walls) is eroded, via the
   exact EDT, by growing radii so that doorways close; connected components of what is left
   become candidate rooms as soon as they are small enough (see ``_seeds``: the iterative
   scheme of ipa_room_segmentation, which copes with doorways of different widths).
   Before that, *door lines* close the gaps of at most ``max_door_width`` between two
   collinear stretches of wall (``door_lines``): in a floor plan a doorway is where a wall
   stops and goes on, and the erosion alone meets the fronts of two rooms wherever they happen
   to meet, often a metre into one of them, or not at all when a doorway is as wide as the
   room behind it. *Bay lines* close the open side of a bay: the segment joining the ends of two
   parallel wall stretches that end level with each other (within 0.15 m), at most
   ``max_bay_width`` apart and each at least as long as that (lab bays, cubicle rows, a corridor
   opening into a hall), when nothing else lies between the two ends. Door and bay lines are
   walls for steps 1-2 and free again afterwards.
2. Rooms are grown back over ``F`` by a geodesic wavefront from the seeds (``_flood``), so no
   room reaches through a wall. Free regions no seed reaches become rooms of their own if at
   least ``min_room_area``; smaller ones stay unlabelled (unreachable specks).
3. A room longer than ``max_room_length`` (geodesic, between its two farthest cells) is cut
   into pieces of equal geodesic length along itself (``_split_long``): one network normalised
   over a 68 m corridor does not resolve its 2 m width (paper Sec. IV.A: subnetworks are kept
   small). The cuts are iso-distance lines across the corridor, so they become doorways of the
   navigation graph like any other contact; ``Room.part_of`` names the piece the others were
   cut from, so the room as a whole can still be scored against ground truth.
4. A room is *confirmed* when no stretch of its cells next to unknown space is longer than
   ``max_open_gap`` (a sensor hole behind furniture is not an opening; 0 demands none at all);
   unknown space thinner than ``min_unknown_width`` and within that of an occupied cell does
   not count (a wall's inside, the gaps of a dotted wall: exploration leaves it unknown), but
   thin unknown space away from walls does (``unseen_floor``: the fringe between the tips of
   rays at the sensor's range is the edge of floor not seen yet). Once exploration has finished every
   room is confirmed (``complete``). Confirmed rooms are frozen: later segmentations keep their id and their cells
   exactly and only segment the free space outside them. Unconfirmed rooms take the id of the
   previous room they overlap most, so ids stay stable while the map grows.

Rooms live in a world-anchored cell frame (map-frame cells of the given resolution), so that a
map whose origin moves as it grows keeps every frozen room in place.
"""

from __future__ import annotations

import functools
import hashlib
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
import numpy.typing as npt
from scipy import ndimage

from mntf_common.core.grid import GridMap, anchor_offset, unseen_floor, unseen_floor_reach

_EIGHT = np.ones((3, 3), dtype=bool)
# Ends beyond an end's own wall that bay lines try (``_row_bay_lines``): the rows of the wall
# across the bay, its face first (behind a face broken by holes, the next row).
_BAY_CANDIDATES = 8
# Cells of bay-line segments walked at once: bounds the walk's arrays (about 50 bytes a cell).
_BAY_WALK_CELLS = 1 << 20


@dataclass(frozen=True)
class SegmentationOptions:
    erosion_levels: tuple[float, ...] = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)  # [m] erosion radii tried in turn
    max_room_area: float = 40.0  # [m^2] eroded area under which a component becomes a room
    # ... and the room it grows back to (its free cells within the erosion radius) at most this
    # (0: no limit). The eroded area alone lets a corridor with open bays along it pass as one
    # room at a large radius, because the erosion shrinks it most; one network over such a
    # room learns its gradients poorly.
    max_grown_area: float = 60.0  # [m^2]
    min_seed_area: float = 0.3  # [m^2] eroded components smaller than this are noise
    min_room_area: float = 1.0  # [m^2] seedless free regions at least this large become rooms
    min_component_area: float = 8.0  # [m^2] enclosed free pockets smaller than this (hollow walls) get no room
    free_threshold: int = 0  # [occupancy] cells at or below this (and >= 0) are free
    max_open_gap: float = (
        0.5  # [m] stretches of room boundary on unknown space up to this long are sensor holes, not openings
    )
    max_room_length: float = 20.0  # [m] longer rooms (corridors) are cut into pieces this long at most (0: never)
    min_unknown_width: float = (
        0.4  # [m] thinner unknown space within this of a wall (wall insides, wall holes) opens no room
    )
    # Gaps between two collinear wall stretches at most this wide are doorways (door lines, step
    # 1); 0 turns them off. Double doors are about 1.5 m; wider gaps are openings the erosion
    # decides on.
    max_door_width: float = 1.5  # [m]
    # Two parallel wall stretches whose ends lie level with each other, at most this far apart
    # and each at least as long as the gap, are the side walls of a bay: the line joining their
    # ends is its open side (bay lines, step 1; 0 turns them off). Lab bays and cubicle rows
    # open their whole width onto a corridor, wider than any door.
    max_bay_width: float = 4.0  # [m]
    # A wall stretch is at least this long along its direction, and longer along it than
    # across it (so a thick wall seen end-on is no stretch across a corridor).
    min_wall_run: float = 0.3  # [m]
    # Rooms smaller than this that door lines close off (closets, shafts) join the room their
    # door opens on: one network each would be mostly boundary.
    min_closed_room_area: float = 4.0  # [m^2]
    # One room over all free space, no doorways: the non-modular baseline (ANTFields, one network
    # over the whole growing map, Table I). Confirmed when no opening is left, never frozen:
    # free space seen later joins it.
    single_room: bool = False


@dataclass(frozen=True, eq=False)
class Room:
    id: int
    cells: npt.NDArray[np.int64]  # (N, 2) world-anchored (row, col) cells, sorted
    confirmed: bool
    part_of: int = 0  # id of the piece of the same long room this one was cut with (0: not cut)

    @property
    def area_cells(self) -> int:
        return len(self.cells)

    @functools.cached_property
    def bounds(self) -> tuple[int, int, int, int]:
        """World-anchored (row0, col0, row1, col1) of the cells, ends exclusive. Cached: a
        frozen room is the same object in every later segmentation."""
        cols = self.cells[:, 1]  # rows are sorted: the first and the last cell hold theirs
        return int(self.cells[0, 0]), int(cols.min()), int(self.cells[-1, 0]) + 1, int(cols.max()) + 1

    @functools.cached_property
    def outline(self) -> npt.NDArray[np.int64]:
        """(K, 2) world-anchored (row, col) cells on the outer contour of the room's largest
        part, simplified to within one cell (OpenCV's border following and Douglas-Peucker);
        (0, 2) for no cells. Cached like ``bounds``: the room message carries every room's
        outline on every update, and a frozen room's never changes."""
        if len(self.cells) == 0:
            return np.zeros((0, 2), np.int64)
        r0, c0, r1, c1 = self.bounds
        # A one-cell margin: a contour never runs along the mask's own border.
        mask = np.zeros((r1 - r0 + 2, c1 - c0 + 2), np.uint8)
        mask[self.cells[:, 0] - r0 + 1, self.cells[:, 1] - c0 + 1] = 1
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return np.zeros((0, 2), np.int64)
        cont = cv2.approxPolyDP(max(contours, key=cv2.contourArea), 1.0, True)[:, 0, :]
        return np.column_stack([cont[:, 1] + r0 - 1, cont[:, 0] + c0 - 1]).astype(np.int64)


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Labels on the grid it was computed from (0 = no room) plus the rooms by id."""

    grid: GridMap
    labels: npt.NDArray[np.int32]
    rooms: dict[int, Room]
    offset: tuple[int, int]  # world-anchored (row, col) of grid cell (0, 0)

    def whole_room_labels(self) -> npt.NDArray[np.int32]:
        """``labels`` with the pieces of each cut room joined again (scoring against ground truth)."""
        # One lookup table: a mask per piece would cost pieces x cells.
        table = np.arange(max(int(self.labels.max(initial=0)), max(self.rooms, default=0)) + 1, dtype=np.int32)
        for room in self.rooms.values():
            if room.part_of and room.part_of != room.id:
                table[room.id] = room.part_of
        return table[self.labels]


def free_mask(grid: GridMap, opts: SegmentationOptions) -> npt.NDArray[np.bool_]:
    return np.asarray((grid.data >= 0) & (grid.data <= opts.free_threshold))


def _dilate(mask: npt.NDArray[np.bool_], eight: bool, iterations: int = 1) -> npt.NDArray[np.bool_]:
    """Binary dilation by the 3x3 cross (4-neighbours) or square (8-neighbours), nothing from
    beyond the border (scipy's ``binary_dilation``, done by OpenCV several times faster)."""
    kernel = cv2.getStructuringElement(cv2.MORPH_RECT if eight else cv2.MORPH_CROSS, (3, 3))
    return np.asarray(cv2.dilate(mask.astype(np.uint8), kernel, iterations=iterations), dtype=bool)


def _edt(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float32]:
    """[cells] exact Euclidean distance of each True cell to the nearest False one (OpenCV's
    precise transform: scipy's result, an order of magnitude faster on large maps)."""
    return np.asarray(cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE))


def _nearest_label(labels: npt.NDArray[np.int32]) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.int32]]:
    """For every cell, the [cells] distance to the nearest labelled cell and that cell's label.

    OpenCV's labelled transform uses a 5x5 chamfer mask: about 1 % of cells get a labelled cell
    up to two cells farther than the nearest. Both uses tolerate it: the seeds' grown area is a
    threshold test, and ``_grow`` repairs what its nearest-seed guess gets wrong."""
    labelled = labels > 0  # OpenCV measures to its zero pixels: these
    dist, idx = cv2.distanceTransformWithLabels(
        (~labelled).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5, labelType=cv2.DIST_LABEL_PIXEL
    )
    lut = np.zeros(int(idx.max()) + 1, np.int32)  # OpenCV's index of each labelled cell -> its label
    lut[idx[labelled]] = labels[labelled]
    return np.asarray(dist), lut[idx]


def _runs(mask: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], int]:
    """Runs of True along each row: flat start and end (exclusive) indices in a frame of
    ``cols + 1`` columns (a False column closes every row), and that frame's width."""
    rows, cols = mask.shape
    padded = np.zeros((rows, cols + 2), np.int8)
    padded[:, 1:-1] = mask
    step = np.diff(padded, axis=1).ravel()  # (rows, cols + 1): +1 where a run starts, -1 after it ends
    return np.flatnonzero(step == 1), np.flatnonzero(step == -1), cols + 1


def _paint_runs(
    shape: tuple[int, int],
    width: int,
    starts: npt.NDArray[np.int64],
    ends: npt.NDArray[np.int64],
    values: npt.NDArray[np.int32],
) -> npt.NDArray[np.int32]:
    """Each run's value on its cells, 0 elsewhere (runs from ``_runs``: a start is never
    another run's end, so plain assignment suffices)."""
    acc = np.zeros(shape[0] * width + 1, np.int32)
    acc[starts] = values
    acc[ends] -= values
    return np.cumsum(acc[:-1], dtype=np.int32).reshape(shape[0], width)[:, : shape[1]]


def _run_length(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.int32]:
    """For every True cell, the length of the run along its row it belongs to (0 elsewhere)."""
    starts, ends, width = _runs(mask)
    return _paint_runs(mask.shape, width, starts, ends, (ends - starts).astype(np.int32))


def _stretches(
    wall: npt.NDArray[np.bool_], along: npt.NDArray[np.int32], across: npt.NDArray[np.int32], min_run: int
) -> npt.NDArray[np.bool_]:
    """Wall stretches along rows: wall cells whose run along the row is at least ``min_run``
    and longer than their run across it."""
    return wall & (along >= min_run) & (along > across)


def _row_door_lines(stretch: npt.NDArray[np.bool_], max_gap: int) -> npt.NDArray[np.bool_]:
    """Door lines along rows: gaps of at most ``max_gap`` cells between two wall stretches
    (``_stretches``)."""
    cols = stretch.shape[1]
    starts, ends, width = _runs(~stretch)
    col0, col1 = starts % width, ends % width
    bounded = (col0 > 0) & (col1 < cols) & (ends - starts <= max_gap)  # a stretch on both sides
    ones = np.ones(int(bounded.sum()), np.int32)
    return _paint_runs(stretch.shape, width, starts[bounded], ends[bounded], ones) > 0


def _row_bay_lines(
    wall: npt.NDArray[np.bool_],
    free: npt.NDArray[np.bool_],
    stretch: npt.NDArray[np.bool_],
    max_gap: int,
    tolerance: int,
    resume: int,
) -> npt.NDArray[np.bool_]:
    """Bay lines across rows: the open sides of bays whose side walls run along rows.

    Every wall stretch (``_stretches``) has two ends. An end counts only where the
    cell beyond it is free (a stretch that stops at a thick wall, a bay's back wall, ends in
    it; one that stops at unknown space may go on unseen) and no stretch of the same row
    resumes within ``resume`` cells (the edge of a doorway or of a hole in a scanned wall; the
    wall's length spans such holes). Two ends of the same kind (left with left, right with
    right) in different rows, at most ``tolerance`` columns apart, are joined if the segment
    between them, walked from one to the other, leaves the first wall, crosses at most
    ``max_gap`` cells that are no wall and enters the second wall without meeting a third (a
    single free cell between two wall cells is a hole in the wall), and both walls are at
    least as long as that crossing (a bay is at least as deep as it is wide). The rows of one
    thick wall are ends of the same kind side by side, bounding nothing: an end looks only
    past its own wall's rows, and tries at most ``_BAY_CANDIDATES`` ends there, the nearest
    (each row of the wall across: the one behind a face broken by holes may be long enough
    where the face is not)."""
    cols = wall.shape[1]
    starts, ends, width = _runs(stretch)
    out = np.zeros(wall.shape, dtype=bool)
    if len(starts) < 2:
        return out
    rows = starts // width
    same_row = rows[1:] == rows[:-1]
    # the wall goes on past the end: the previous run (left ends) or the next (right ends) is near
    near = same_row & (starts[1:] - ends[:-1] <= resume)
    resumed_left = np.r_[False, near]
    resumed_right = np.r_[near, False]
    # a wall's length spans the holes it resumes after
    wall_of = np.cumsum(np.r_[True, ~near]) - 1
    first = np.flatnonzero(np.r_[True, ~near])
    last = np.r_[first[1:] - 1, len(starts) - 1]
    length = (ends[last] - starts[first])[wall_of]
    for tip_col, resumed, step in ((starts % width, resumed_left, -1), (ends % width - 1, resumed_right, 1)):
        beyond = tip_col + step
        inside = (beyond >= 0) & (beyond < cols)
        resumed = resumed | ~inside
        resumed[inside] |= ~free[rows[inside], beyond[inside]]
        real = np.flatnonzero(~resumed)
        if len(real) < 2:
            continue
        # b lies beyond a's own wall: past the wall cells below a (a thick wall's rows are
        # ends level with each other and bound nothing)
        thick = np.zeros(len(rows), np.int64)
        going = ~resumed
        for k in range(1, max_gap + 2):
            below = rows + k
            going &= below < wall.shape[0]
            going[going] = wall[below[going], tip_col[going]]
            if not going.any():
                break
            thick[going] = k
        # Real ends sorted by column, then row: for each end and each column within
        # ``tolerance``, the first few ends below its wall are one binary search away. A bounded
        # number of candidates per end, however dense a map message is in level ends.
        span = int(rows.max()) + max_gap + 3
        key = tip_col[real] * span + rows[real]
        order = np.argsort(key, kind="stable")
        sorted_key, sorted_end = key[order], real[order]
        cand_a, cand_b = [], []
        for d in range(-tolerance, tolerance + 1):
            col = tip_col[real] + d
            lo = col * span + rows[real] + thick[real] + 1
            hi = col * span + rows[real] + max_gap + 1
            pos = np.searchsorted(sorted_key, lo, side="left")
            for k in range(_BAY_CANDIDATES):
                idx = pos + k
                ok = idx < len(sorted_key)
                ok[ok] = sorted_key[idx[ok]] <= hi[ok]
                if not ok.any():
                    break
                cand_a.append(real[ok])
                cand_b.append(sorted_end[idx[ok]])
        if not cand_a:
            continue
        a, b = np.concatenate(cand_a), np.concatenate(cand_b)
        drow = rows[b] - rows[a]
        # Only the nearest few ends beyond it: the rows of the wall across the bay; farther
        # ends lie behind that wall. (Where rooms stand in rows, every wall's ends are level
        # with dozens of others.)
        order = np.lexsort((drow, a))
        a, b, drow = a[order], b[order], drow[order]
        group = np.flatnonzero(np.r_[True, a[1:] != a[:-1]])
        rank = np.arange(len(a)) - np.repeat(group, np.diff(np.r_[group, len(a)]))
        nearest = rank < _BAY_CANDIDATES
        a, b = a[nearest], b[nearest]
        # walk each segment row by row, its column interpolated between the two ends, a chunk
        # of segments at a time (each at most max_gap + 2 cells)
        chunk = max(1, _BAY_WALK_CELLS // (max_gap + 2))
        for i in range(0, len(a), chunk):
            _walk_bay_lines(out, wall, rows, tip_col, length, a[i : i + chunk], b[i : i + chunk], max_gap)
    return out


def _walk_bay_lines(
    out: npt.NDArray[np.bool_],
    wall: npt.NDArray[np.bool_],
    rows: npt.NDArray[np.int64],
    tip_col: npt.NDArray[np.int64],
    length: npt.NDArray[np.int64],
    a: npt.NDArray[np.int64],
    b: npt.NDArray[np.int64],
    max_gap: int,
) -> None:
    """Marks in ``out`` the cells of the segments from end ``a`` to end ``b`` below it that
    are bay lines (see ``_row_bay_lines``)."""
    if not len(a):
        return
    drow = rows[b] - rows[a]
    n = drow + 1
    seg = np.repeat(np.arange(len(a)), n)
    t = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
    rr = rows[a][seg] + t
    cc = np.rint(tip_col[a][seg] + (tip_col[b][seg] - tip_col[a][seg]) * t / drow[seg]).astype(np.int64)
    cc = np.clip(cc, 0, wall.shape[1] - 1)
    w = wall[rr, cc]
    # a single cell missing between wall cells is a hole in a scanned wall, still wall
    inner = (seg[2:] == seg[:-2]) & w[:-2] & w[2:]
    w[1:-1] |= inner
    # one run of non-wall cells between the two walls: exactly one wall -> non-wall step
    leave = np.zeros(len(w), dtype=bool)
    leave[1:] = w[:-1] & ~w[1:] & (seg[1:] == seg[:-1])
    leaves = np.bincount(seg, weights=leave, minlength=len(a))
    gap = np.bincount(seg, weights=~w, minlength=len(a))
    ok = (leaves == 1) & (gap >= 1) & (gap <= max_gap) & (length[a] >= gap) & (length[b] >= gap)
    on = ok[seg] & ~w
    out[rr[on], cc[on]] = True


def door_lines(
    wall: npt.NDArray[np.bool_], free: npt.NDArray[np.bool_], opts: SegmentationOptions, res: float
) -> npt.NDArray[np.bool_]:
    """Free cells on a doorway: between the ends of two collinear wall stretches, across a gap
    of at most ``max_door_width``, along rows and along columns; and on the open side of a bay,
    between the level ends of two parallel stretches at most ``max_bay_width`` apart (step 1).

    A stretch must be longer along the gap's direction than across it, so the two walls of a
    narrow corridor, each thick but short when cut across, never count as one wall with a gap.
    Walls at an angle to the grid are found only where they run within a cell of a row or
    column; elsewhere the erosion decides alone, as without door lines."""
    lines = np.zeros(free.shape, dtype=bool)
    if opts.max_door_width <= 0 and opts.max_bay_width <= 0:
        return lines
    min_run = max(2, round(opts.min_wall_run / res))
    wall_t = np.ascontiguousarray(wall.T)  # columns as rows: runs are read along memory
    horizontal = _run_length(wall)
    vertical_t = _run_length(wall_t)
    along_rows = _stretches(wall, horizontal, np.ascontiguousarray(vertical_t.T), min_run)
    along_cols_t = _stretches(wall_t, vertical_t, np.ascontiguousarray(horizontal.T), min_run)
    if opts.max_door_width > 0:
        max_gap = int(opts.max_door_width / res)
        lines |= _row_door_lines(along_rows, max_gap)
        lines |= _row_door_lines(along_cols_t, max_gap).T
    if opts.max_bay_width > 0:
        max_gap = int(opts.max_bay_width / res)
        # Ends count as level within 0.15 m: scanned walls end raggedly.
        tolerance = max(1, round(0.15 / res))
        resume = max(1, int(opts.max_door_width / res))
        free_t = np.ascontiguousarray(free.T)
        lines |= _row_bay_lines(wall, free, along_rows, max_gap, tolerance, resume)
        lines |= _row_bay_lines(wall_t, free_t, along_cols_t, max_gap, tolerance, resume).T
    return lines & free


def _flood(labels: npt.NDArray[np.int32], free: npt.NDArray[np.bool_]) -> npt.NDArray[np.int32]:
    """Grow labels over free cells, one 4-neighbour ring per pass, until nothing changes.

    A label only ever moves to a free 4-neighbour, so no room reaches through a wall. A cell
    reached by several labels in the same pass takes the largest. Each pass visits only the
    cells labelled in the pass before (a breadth-first wavefront): the work is proportional to
    the cells filled, not to the map's size times the passes.
    """
    lab = np.ascontiguousarray(labels, dtype=np.int32).copy()
    todo = np.ascontiguousarray(free & (lab == 0))
    rows, cols = lab.shape
    flat, open_ = lab.ravel(), todo.ravel()  # views: filled in place
    front = np.flatnonzero(_dilate(todo, eight=False) & (lab > 0))
    while len(front):
        r, c = np.divmod(front, cols)
        cand, vals = [], []
        for ok, step in ((r + 1 < rows, cols), (r > 0, -cols), (c + 1 < cols, 1), (c > 0, -1)):
            src = front[ok]
            nb = src + step
            take = open_[nb]
            cand.append(nb[take])
            vals.append(flat[src[take]])
        cells, labs = np.concatenate(cand), np.concatenate(vals)
        if not len(cells):
            break
        order = np.lexsort((labs, cells))  # by cell, then label: the last of a cell's run is its largest
        cells, labs = cells[order], labs[order]
        last = np.r_[cells[1:] != cells[:-1], True]
        front = cells[last]
        flat[front] = labs[last]
        open_[front] = False
    return lab


def _grow(seeds: npt.NDArray[np.int32], free: npt.NDArray[np.bool_]) -> npt.NDArray[np.int32]:
    """Geodesic growth of seeds over free space, fast: nearest seed first, then repair.

    Every free cell first takes its Euclidean-nearest seed (one EDT). Where that reached
    through a wall, the piece is not connected to its seed through free cells of its label:
    such pieces are cleared and re-grown from their neighbours by ``_flood``, which only takes
    a few passes because they are small.
    """
    if not seeds.any():
        return np.zeros_like(seeds)
    _, nearest = _nearest_label(seeds)
    labels = np.where(free, nearest, 0).astype(np.int32)
    for lab, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        m = labels[sl] == lab
        cc, k = ndimage.label(m)
        if k <= 1:
            continue
        held = np.unique(cc[(seeds[sl] == lab) & m])
        orphan = m & ~np.isin(cc, held[held > 0])
        labels[sl][orphan] = 0
    return _flood(labels, free)


def _geodesic(mask: npt.NDArray[np.bool_], start: tuple[int, int], res: float) -> npt.NDArray[np.float64]:
    """[m] distance from ``start`` through ``mask`` (scikit-fmm); -1 where it does not reach."""
    import skfmm

    phi = np.ones(mask.shape)
    phi[start] = -1.0
    d = skfmm.distance(np.ma.MaskedArray(phi, mask=~mask), dx=res)
    return np.asarray(np.ma.filled(np.abs(d), -1.0), dtype=np.float64)


def _geodesic_coarse(mask: npt.NDArray[np.bool_], start: tuple[int, int], res: float) -> npt.NDArray[np.float64]:
    """``_geodesic`` on a grid of twice the cell size, read back on ``mask``'s cells.

    Only where to cut a long room depends on it, to a cell or two; marching over a quarter of
    the cells is what makes it cheap. A coarse cell is free when any of its four cells is, so
    a passage one cell wide stays connected."""
    rows, cols = mask.shape
    padded = np.zeros((rows + rows % 2, cols + cols % 2), dtype=bool)
    padded[:rows, :cols] = mask
    coarse = np.asarray(padded.reshape(padded.shape[0] // 2, 2, padded.shape[1] // 2, 2).any(axis=(1, 3)), dtype=bool)
    d = _geodesic(coarse, (start[0] // 2, start[1] // 2), 2 * res)
    full = np.repeat(np.repeat(d, 2, axis=0), 2, axis=1)[:rows, :cols]
    return np.where(mask, full, -1.0)


def _split_long(
    labels: npt.NDArray[np.int32], opts: SegmentationOptions, res: float
) -> tuple[npt.NDArray[np.int32], dict[int, int]]:
    """Cut rooms longer than ``max_room_length`` into pieces; returns the labels and, for
    every piece, the label of the room it was cut from."""
    parent: dict[int, int] = {}
    if opts.max_room_length <= 0:
        return labels, parent
    out = labels.copy()
    next_label = int(labels.max()) + 1
    min_cells = opts.min_room_area / (res * res)
    for lab, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None or math.hypot(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) * res <= opts.max_room_length:
            continue  # even the bounding box diagonal is short enough
        m = labels[sl] == lab
        # Two sweeps: the cell farthest from any cell is one end of the room's longest path.
        first = tuple(int(v[0]) for v in np.nonzero(m))
        d0 = _geodesic_coarse(m, (first[0], first[1]), res)
        end = np.unravel_index(int(np.argmax(d0)), m.shape)
        d = _geodesic_coarse(m, (int(end[0]), int(end[1])), res)
        length = float(d.max())
        k = math.ceil(length / opts.max_room_length)
        if k <= 1:
            continue
        band = np.minimum((d / (length / k)).astype(np.int64), k - 1)
        bands = np.where(m & (d >= 0), band + 1, 0).astype(np.int32)
        pieces = np.zeros(m.shape, np.int32)
        n_pieces = 0
        # Each band is labelled inside its own bounding box: a band is a short stretch of the
        # room, its box a small part of the room's.
        for b, bsl in enumerate(ndimage.find_objects(bands)):
            if bsl is None:
                continue
            comp, n = ndimage.label(bands[bsl] == b + 1, structure=_EIGHT)
            sizes = np.bincount(comp.ravel(), minlength=n + 1)
            keep = np.flatnonzero(sizes >= min_cells)  # slivers join a neighbouring piece below
            keep = keep[keep > 0]
            remap = np.zeros(n + 1, np.int32)
            remap[keep] = np.arange(n_pieces + 1, n_pieces + 1 + len(keep), dtype=np.int32)
            new = remap[comp]
            pieces[bsl][new > 0] = new[new > 0]
            n_pieces += len(keep)
        if n_pieces <= 1:
            continue
        pieces = _flood(pieces, m)
        # Piece 1 keeps the room's label, the others get new ones.
        ids = np.zeros(n_pieces + 1, np.int32)
        ids[1] = lab
        ids[2:] = np.arange(next_label, next_label + n_pieces - 1, dtype=np.int32)
        next_label += n_pieces - 1
        sel = pieces > 0
        out[sl][sel] = ids[pieces[sel]]
        for new_id in ids[1:]:
            parent[int(new_id)] = lab
    return out, parent


def _seeds(edt: npt.NDArray[np.float64], opts: SegmentationOptions, res: float) -> npt.NDArray[np.int32]:
    """Multi-level erosion seeds (ipa_room_segmentation's scheme, on the EDT).

    Eroding by growing radii r (``erosion_levels``), each connected component of
    ``{EDT > r}`` that no earlier seed covers becomes a room seed once its eroded area is at
    most ``max_room_area`` and the free area within ``r`` of it (what it grows back to, nearly)
    at most ``max_grown_area``; larger components keep eroding, and whatever is left at the last
    level is accepted too. Rooms behind narrow doorways thus split off early, and large halls
    joined by wide openings split later, at the radius that separates them.
    """
    seeds = np.zeros(edt.shape, np.int32)
    n_seeds = 0
    cell_area = res * res
    levels = list(opts.erosion_levels)
    free = edt > 0
    for i, r in enumerate(levels):
        core = (edt > r) & (seeds == 0)
        comp, n = ndimage.label(core, structure=_EIGHT)
        if n == 0:
            break
        sizes = np.bincount(comp.ravel(), minlength=n + 1) * cell_area
        small = sizes <= opts.max_room_area
        if opts.max_grown_area > 0:
            # Each free cell within r (plus a cell) of a component counts for the nearest one.
            d, nearest = _nearest_label(comp.astype(np.int32))
            near = free & (d * res <= r + res)
            grown = np.bincount(nearest[near], minlength=n + 1) * cell_area
            small &= grown <= opts.max_grown_area
        last = i == len(levels) - 1
        accept = (sizes >= opts.min_seed_area) & (small | last)
        accept[0] = False
        if n_seeds:
            # A component still touching an accepted seed at this level is its remnant.
            near = _dilate(seeds > 0, eight=True, iterations=2)
            accept[np.unique(comp[near & (comp > 0)])] = False
        ids = np.flatnonzero(accept)
        if len(ids):
            remap = np.zeros(n + 1, np.int32)
            remap[ids] = np.arange(n_seeds + 1, n_seeds + 1 + len(ids), dtype=np.int32)
            new = remap[comp]
            seeds = np.where(new > 0, new, seeds)
            n_seeds += len(ids)
    return seeds


def _rooms(
    open_free: npt.NDArray[np.bool_], doors: npt.NDArray[np.bool_], o: SegmentationOptions, res: float
) -> tuple[npt.NDArray[np.int32], dict[int, int]]:
    """Candidate rooms on the free space outside the frozen ones (steps 1-2); ``doors``: door
    lines, walls until the rooms are grown and then taken by the rooms beside them."""
    walled = open_free & ~doors
    rows, cols = walled.shape
    # 1. erosion -> seeds, at half resolution (a cell of the coarse grid is free only if its
    #    four fine cells are): seeds need not be exact, and it is four times cheaper.
    r2, c2 = rows // 2 * 2, cols // 2 * 2
    coarse = walled[:r2:2, :c2:2] & walled[1:r2:2, :c2:2] & walled[:r2:2, 1:c2:2] & walled[1:r2:2, 1:c2:2]
    edt = _edt(coarse).astype(np.float64) * (2 * res)
    seeds_c = _seeds(edt, o, 2 * res)
    seeds = np.zeros((rows, cols), np.int32)
    seeds[:r2, :c2] = np.repeat(np.repeat(seeds_c, 2, axis=0), 2, axis=1)
    seeds[~walled] = 0
    # 2. grow back over free space; free regions no seed reaches become rooms if big enough
    labels = _grow(seeds, walled)
    pockets, k = ndimage.label(walled & (labels == 0))
    if k:
        base = int(labels.max()) + 1
        sizes = np.bincount(pockets.ravel(), minlength=k + 1)
        big = np.flatnonzero(sizes * res * res >= o.min_room_area)
        big = big[big > 0]
        remap = np.zeros(k + 1, np.int32)
        remap[big] = np.arange(base, base + len(big), dtype=np.int32)
        labels = np.where(labels == 0, remap[pockets], labels)
    if doors.any():
        labels = _through_doors(labels, open_free, o.min_closed_room_area / (res * res))
    return _split_long(labels, o, res)


def _through_doors(
    labels: npt.NDArray[np.int32], free: npt.NDArray[np.bool_], min_cells: float
) -> npt.NDArray[np.int32]:
    """Door lines given back to the rooms beside them; rooms under ``min_cells`` that the door
    lines closed off (a closet, a shaft, a door's niche) join the room in front of them."""
    sizes = np.bincount(labels.ravel())
    small = sizes < min_cells
    small[0] = False
    kept = np.where(small[labels], 0, labels).astype(np.int32)
    out = _flood(kept, free)
    # A small room no door joins to another keeps its own label.
    alone = (out == 0) & (labels > 0)
    if not alone.any():
        return out  # the flood already filled all it can reach
    out[alone] = labels[alone]
    return _flood(out, free)


def _box(mask: npt.NDArray[np.bool_], sl: tuple[slice, slice]) -> tuple[int, int, int, int]:
    """``sl`` grown by a wall cell of margin on every side, starting on an even row and column
    (the erosion's coarse cells stay aligned), clipped to ``mask``."""
    r0 = max(sl[0].start - 2, 0) // 2 * 2
    c0 = max(sl[1].start - 2, 0) // 2 * 2
    return r0, c0, min(sl[0].stop + 2, mask.shape[0]), min(sl[1].stop + 2, mask.shape[1])


# A piece's rooms as ``_rooms`` gave them (labels in the piece's box, uint16 where they fit,
# and the pieces cut from one long room), by a digest of what ``_rooms`` was given.
_PieceMemo = dict[bytes, tuple[npt.NDArray[np.integer], dict[int, int]]]


def _cropped_rooms(
    open_free: npt.NDArray[np.bool_],
    doors: npt.NDArray[np.bool_],
    o: SegmentationOptions,
    res: float,
    memo: _PieceMemo | None = None,
) -> tuple[npt.NDArray[np.int32], dict[int, int]]:
    """``_rooms`` on each connected piece of the free space left to segment, each in its own
    bounding box, placed back on the grid with labels numbered on from piece to piece.

    Once rooms are frozen, what is left is a few unconfirmed rooms, often far apart (two ends of
    a long building): their joint bounding box can be most of the map, their own boxes are
    small. Every step of ``_rooms`` depends only on a piece's free cells and the walls next to
    them (free space of another piece lies behind a wall: it is never nearer than that wall),
    so each piece gives the rooms it would give with the others beside it.

    A piece smaller than both ``min_seed_area`` and ``min_room_area`` can hold no seed and is
    no seedless room, so ``_rooms`` would leave it unlabelled: it is skipped. Once rooms are
    frozen, the slivers of newly seen free cells along their edges are thousands of such pieces
    on a large map, each costing a whole ``_rooms`` call.

    ``memo``: the pieces of the last call, replaced by this call's. ``_rooms`` is a function of
    its piece's cells and door lines alone, so a piece given exactly what it was given last
    time (most unconfirmed rooms far from the robot: a map update changes one or two pieces)
    takes its last rooms instead of segmenting them again."""
    seen: _PieceMemo = {}
    salt = repr((o, res)).encode()
    pieces, n = ndimage.label(open_free, structure=_EIGHT)
    labels = np.zeros(open_free.shape, np.int32)
    cut_from: dict[int, int] = {}
    base = 0
    sizes = np.bincount(pieces.ravel(), minlength=n + 1)
    too_small = sizes * res * res < min(o.min_seed_area, o.min_room_area)
    for k, sl in enumerate(ndimage.find_objects(pieces), start=1):
        if sl is None or too_small[k]:
            continue
        r0, c0, r1, c1 = _box(open_free, sl)
        mine = pieces[r0:r1, c0:c1] == k
        mine_doors = doors[r0:r1, c0:c1] & mine
        hit = None
        if memo is not None:
            h = hashlib.blake2b(salt, digest_size=20)
            h.update(np.array(mine.shape, np.int64).tobytes())
            h.update(np.packbits(mine).tobytes())
            h.update(np.packbits(mine_doors).tobytes())
            key = h.digest()
            hit = seen.get(key) or memo.get(key)
        if hit is not None:
            part, cut = hit[0].astype(np.int32), hit[1]
        else:
            part, cut = _rooms(mine, mine_doors, o, res)
        if memo is not None:
            small = int(part.max()) <= np.iinfo(np.uint16).max
            seen[key] = (part.astype(np.uint16) if small else part, cut)
        sel = part > 0
        labels[r0:r1, c0:c1][sel] = part[sel] + base
        cut_from.update({lab + base: src + base for lab, src in cut.items()})
        base += int(part.max())
    if memo is not None:
        memo.clear()
        memo.update(seen)
    return labels, cut_from


class RoomSegmenter:
    """Stateful segmenter: remembers confirmed rooms and previous ids across calls."""

    def __init__(self, opts: SegmentationOptions) -> None:
        self.opts = opts
        self._frozen: dict[int, Room] = {}
        self._previous: dict[int, Room] = {}
        self._next_id = 1
        self._pieces: _PieceMemo = {}  # the last segmentation's pieces (``_cropped_rooms``)

    @property
    def confirmed_rooms(self) -> dict[int, Room]:
        return dict(self._frozen)

    def segment(self, grid: GridMap, complete: bool = False) -> Segmentation:
        """Segment ``grid``. ``complete``: the map is as known as it will get (exploration has
        finished), so every room is confirmed, open stretches or not: unknown space left in
        a finished map (the inside of furniture, a shadow no view reaches) is no opening."""
        o = self.opts
        res = grid.resolution
        off = anchor_offset(grid)
        free = free_mask(grid, o)
        rows, cols = grid.rows, grid.cols
        fixed = np.zeros((rows, cols), np.int32)
        for room in self._frozen.values():
            r = room.cells[:, 0] - off[0]
            c = room.cells[:, 1] - off[1]
            ok = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
            fixed[r[ok], c[ok]] = room.id
        # Enclosed specks of free space (the inside of hollow walls in scanned plans) are not rooms.
        comps, nc = ndimage.label(free)
        if nc:
            csize = np.bincount(comps.ravel(), minlength=nc + 1) * res * res
            tiny = csize < o.min_component_area
            tiny[0] = False
            free = free & ~tiny[comps]
        open_free = free & (fixed == 0)
        cut_from: dict[int, int] = {}
        if o.single_room:
            labels = open_free.astype(np.int32)
        else:
            # Door lines come from the whole map's walls: a wall stretch may reach far outside
            # the free space left to segment.
            doors = door_lines(grid.data > o.free_threshold, open_free, o, res)
            labels, cut_from = _cropped_rooms(open_free, doors, o, res, self._pieces)
        return self._identify(grid, labels, cut_from, fixed, complete)

    def _identify(
        self,
        grid: GridMap,
        labels: npt.NDArray[np.int32],
        cut_from: dict[int, int],
        fixed: npt.NDArray[np.int32],
        complete: bool,
    ) -> Segmentation:
        """Step 3: stable ids for the candidates, confirmation, freezing."""
        o = self.opts
        res = grid.resolution
        off = anchor_offset(grid)
        rows, cols = grid.rows, grid.cols
        # 3. ids: match to the previous unconfirmed rooms by overlap, else new; confirmation
        # Room cells 8-adjacent to unknown space: a room holding any is not confirmed. Unknown
        # space too thin to see into and near a wall is left out (a dotted wall's gaps, a
        # thick wall's inside: exploration never fills them); thin unknown space away from
        # walls is floor not seen yet, such as the fringe between the tips of rays that end at
        # the sensor's range: left out, it cuts a room's edge on the unseen rest of a hall
        # into stretches short enough to pass for sensor holes. Each candidate's box is
        # tested on its own crop (``unseen_floor``'s box): the frozen rooms that make most of
        # a large map need no test. Where the candidates' boxes add up to the map (the first
        # map, nothing frozen yet), one whole-map pass costs less.
        out = fixed.copy()
        rooms: dict[int, Room] = dict(self._frozen)
        prev_lookup = np.zeros((rows, cols), np.int32)
        for room in self._previous.values():
            if room.id in self._frozen:
                continue
            r = room.cells[:, 0] - off[0]
            c = room.cells[:, 1] - off[1]
            ok = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
            prev_lookup[r[ok], c[ok]] = room.id
        taken: set[int] = set(self._frozen)
        slices = ndimage.find_objects(labels)
        sizes = np.bincount(labels.ravel(), minlength=len(slices) + 1)
        # Largest candidates claim previous ids first, so a split keeps the id on the big part.
        order = sorted(
            (lab for lab, sl in enumerate(slices, start=1) if sl is not None), key=lambda lab: -int(sizes[lab])
        )
        near_all: npt.NDArray[np.bool_] | None = None
        margin = 2 * (unseen_floor_reach(o.min_unknown_width, res) + 1)  # [cells] a crop's widening
        if not complete and sum(_area(sl, margin) for sl in slices if sl is not None) >= rows * cols:
            near_all = _dilate(unseen_floor(grid, o.min_unknown_width, o.free_threshold), eight=True)
        rid_of: dict[int, int] = {}
        for lab in order:
            sl = slices[lab - 1]
            assert sl is not None
            m = labels[sl] == lab
            prev = prev_lookup[sl][m]
            prev = prev[prev > 0]
            rid = 0
            if len(prev):
                vals, counts = np.unique(prev, return_counts=True)
                for v in vals[np.argsort(-counts)]:
                    if int(v) not in taken:
                        rid = int(v)
                        break
            if rid == 0:
                rid = self._next_id
            self._next_id = max(self._next_id, rid + 1)
            taken.add(rid)
            rid_of[lab] = rid
            out[sl][m] = rid
            confirmed = complete or _closed(
                (near_all[sl] if near_all is not None else self._near_unknown(grid, sl)) & m, o.max_open_gap / res
            )
            rr, cc = np.nonzero(m)
            cells = np.column_stack([rr + sl[0].start + off[0], cc + sl[1].start + off[1]]).astype(np.int64)
            rooms[rid] = Room(rid, cells, confirmed)
        # Pieces of one long room name the lowest id among them.
        siblings: dict[int, list[int]] = {}
        for lab, src in cut_from.items():
            siblings.setdefault(src, []).append(rid_of[lab])
        for ids in siblings.values():
            for rid in ids:
                rooms[rid] = replace(rooms[rid], part_of=min(ids))
        for rid, room in rooms.items():
            # The single room is never frozen: new free space joins it, not a second room.
            if room.confirmed and rid not in self._frozen and not o.single_room:
                self._frozen[rid] = room
        self._previous = rooms
        return Segmentation(grid=grid, labels=out, rooms=rooms, offset=off)

    def _near_unknown(self, grid: GridMap, sl: tuple[slice, slice]) -> npt.NDArray[np.bool_]:
        """Cells of ``sl`` 8-adjacent to (or in) unseen floor (``unseen_floor``)."""
        o = self.opts
        r0, c0 = max(sl[0].start - 1, 0), max(sl[1].start - 1, 0)
        r1, c1 = min(sl[0].stop + 1, grid.rows), min(sl[1].stop + 1, grid.cols)
        near = _dilate(unseen_floor(grid, o.min_unknown_width, o.free_threshold, (r0, r1, c0, c1)), eight=True)
        return near[sl[0].start - r0 : sl[0].stop - r0, sl[1].start - c0 : sl[1].stop - c0]


def _area(sl: tuple[slice, slice], margin: int) -> int:
    """[cells] of a box widened by ``margin`` cells in each direction."""
    return int((sl[0].stop - sl[0].start + margin) * (sl[1].stop - sl[1].start + margin))


def _closed(open_cells: npt.NDArray[np.bool_], max_gap_cells: float) -> bool:
    """No stretch of room cells next to unknown space is longer than ``max_gap_cells``
    (bounding-box diagonal of each 8-connected stretch): small holes a sparse scan leaves
    behind furniture or in wall corners do not keep a room open; an opening does."""
    if not open_cells.any():
        return True
    if max_gap_cells <= 0:
        return False
    lab, n = ndimage.label(open_cells, structure=_EIGHT)
    for sl in ndimage.find_objects(lab):
        if sl is not None and np.hypot(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) > max_gap_cells:
            return False
    return True


def segment_once(grid: GridMap, opts: SegmentationOptions | None = None) -> Segmentation:
    """Segment a fully known map in one go (``mntf segment``, benchmarks)."""
    return RoomSegmenter(opts or SegmentationOptions()).segment(grid)
