"""Procedural multi-room buildings in map_server format, with ground-truth room labels.

Layout: ``wings`` horizontal corridors stacked vertically and joined by a vertical spine
corridor on the left; each wing has a row of rooms above and below its corridor. Every room
has one doorway to its corridor (width drawn in [door_min, door_max]), and with probability
``extra_door_p`` a second doorway to its neighbour in the same row. Furniture boxes are placed
only where a free margin of ``furniture_margin`` remains all around them, so they never cut a
room in two for the robot. Each corridor and the spine are rooms of their own in the labels
(the convention of ../shared/worlds: every free cell belongs to one room, walls and the outside
are 0).

Heights for the 3-D simulator come from :class:`Building.heights` [m] (walls at
``wall_height``, furniture lower); they are written as ``NAME_heights.png`` (16-bit, mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import FREE, OCCUPIED, UNKNOWN, GridMap


@dataclass(frozen=True)
class BuildingOptions:
    rooms: int = 8  # [1] number of rooms (corridors and the spine come on top)
    seed: int = 0
    resolution: float = 0.05  # [m/cell]
    room_width: tuple[float, float] = (3.0, 5.5)  # [m] along the corridor
    room_depth: tuple[float, float] = (3.5, 5.0)  # [m] away from the corridor
    corridor_width: tuple[float, float] = (1.6, 2.2)  # [m]
    door_width: tuple[float, float] = (0.8, 1.2)  # [m]
    wall_thickness: float = 0.10  # [m]
    wall_height: float = 2.5  # [m]
    rooms_per_wing: int = 12  # [1] at most, both sides together
    extra_door_p: float = 0.25  # [1] chance of a door to the next room in the row
    furniture_per_room: tuple[int, int] = (0, 2)  # [1] boxes per room, inclusive range
    furniture_size: tuple[float, float] = (0.4, 1.2)  # [m] side length
    furniture_height: tuple[float, float] = (0.4, 1.1)  # [m]
    furniture_margin: float = 1.0  # [m] free space kept around each box
    outside_margin: float = 0.5  # [m] unknown border around the building


@dataclass(frozen=True, eq=False)
class Building:
    grid: GridMap
    labels: npt.NDArray[np.int32]  # room ids per cell, grid orientation; 0 = wall / outside
    heights: npt.NDArray[np.float32]  # [m] obstacle height per cell; 0 where free
    room_count: int  # labelled rooms, corridors included


@dataclass(frozen=True)
class _Wing:
    top: list[int]  # [cells] widths of the rooms above the corridor
    bot: list[int]  # [cells] widths of the rooms below
    top_depth: int  # [cells]
    bot_depth: int  # [cells]
    corr: int  # [cells] corridor width


def _cells(v: float, res: float) -> int:
    return max(1, int(round(v / res)))


def generate_building(opts: BuildingOptions) -> Building:
    if opts.rooms < 1:
        raise ValueError("a building needs at least one room")
    rng = np.random.default_rng(opts.seed)
    res = opts.resolution
    wt = _cells(opts.wall_thickness, res)
    per_wing = max(2, opts.rooms_per_wing)
    n_wings = math.ceil(opts.rooms / per_wing)
    counts = [per_wing] * (n_wings - 1) + [opts.rooms - per_wing * (n_wings - 1)]

    # Draw every wing's geometry in cells: rows of (width) for top and bottom sides.
    wings: list[_Wing] = []
    for n in counts:
        top_n = (n + 1) // 2
        bot_n = n - top_n
        top = [_cells(rng.uniform(*opts.room_width), res) for _ in range(top_n)]
        bot = [_cells(rng.uniform(*opts.room_width), res) for _ in range(bot_n)]
        wings.append(
            _Wing(
                top=top,
                bot=bot,
                top_depth=_cells(rng.uniform(*opts.room_depth), res),
                bot_depth=_cells(rng.uniform(*opts.room_depth), res),
                corr=_cells(rng.uniform(*opts.corridor_width), res),
            )
        )
    spine_w = _cells(rng.uniform(*opts.corridor_width), res)
    margin = _cells(opts.outside_margin, res)

    def row_len(widths: list[int]) -> int:
        return sum(widths) + wt * (len(widths) + 1)

    wing_len = max(max(row_len(w.top), row_len(w.bot) if w.bot else 0) for w in wings)
    wing_h = [w.bot_depth * (1 if w.bot else 0) + w.corr + w.top_depth + 4 * wt for w in wings]
    width = margin * 2 + wt + spine_w + wing_len
    height = margin * 2 + sum(wing_h) - wt * (n_wings - 1)
    occ = np.zeros((height, width), dtype=bool)  # True = wall
    labels = np.zeros((height, width), dtype=np.int32)
    inside = np.zeros((height, width), dtype=bool)

    x0 = margin
    y0 = margin
    building_w = wt + spine_w + wing_len
    building_h = height - 2 * margin
    inside[y0 : y0 + building_h, x0 : x0 + building_w] = True
    occ[inside] = True  # carve free space out of solid
    next_id = 1
    # Spine corridor: a room of its own.
    spine_id = next_id
    next_id += 1
    sx0, sx1 = x0 + wt, x0 + wt + spine_w
    occ[y0 + wt : y0 + building_h - wt, sx0:sx1] = False
    labels[y0 + wt : y0 + building_h - wt, sx0:sx1] = spine_id
    room_boxes: list[tuple[int, int, int, int, int]] = []  # (id, r0, r1, c0, c1) interiors

    def door(lo: int, hi: int) -> tuple[int, int]:
        dw = _cells(rng.uniform(*opts.door_width), res)
        span = hi - lo
        dw = min(dw, max(span - 2 * wt, 1))
        start = lo + int(rng.integers(0, max(span - dw, 0) + 1))
        return start, start + dw

    yb = y0
    for w, h in zip(wings, wing_h, strict=False):
        cx0 = sx1 + wt  # wing starts right of the spine's wall
        bot_depth = w.bot_depth if w.bot else 0
        # Rows from bottom to top: [wall][bot rooms][wall][corridor][wall][top rooms][wall]
        r_bot0 = yb + wt
        r_corr0 = r_bot0 + (bot_depth + wt if w.bot else 0)
        r_corr1 = r_corr0 + w.corr
        r_top0 = r_corr1 + wt
        r_top1 = r_top0 + w.top_depth
        corr_id = next_id
        next_id += 1
        corr_end = cx0 + wing_len - 2 * wt  # keeps the outer wall at the far end
        occ[r_corr0:r_corr1, cx0 - wt : corr_end] = False
        labels[r_corr0:r_corr1, cx0:corr_end] = corr_id
        # Corridor joins the spine through an opening as wide as a doorway (a doorway in labels).
        d0, d1 = door(r_corr0, r_corr1)
        occ[r_corr0:r_corr1, cx0 - wt : cx0] = True
        occ[d0:d1, cx0 - wt : cx0] = False
        labels[d0:d1, cx0 - wt : cx0] = corr_id
        for widths, r0, r1, door_row in (
            (w.top, r_top0, r_top1, (r_corr1, r_top0)),
            (w.bot, r_bot0, r_bot0 + bot_depth, (r_bot0 + bot_depth, r_corr0)),
        ):
            c = cx0
            prev = None
            for rw in widths:
                rid = next_id
                next_id += 1
                c1 = c + rw
                occ[r0:r1, c:c1] = False
                labels[r0:r1, c:c1] = rid
                a, b = door(c, c1)
                occ[door_row[0] : door_row[1], a:b] = False
                labels[door_row[0] : door_row[1], a:b] = rid
                if prev is not None and rng.random() < opts.extra_door_p:
                    a2, b2 = door(r0, r1)
                    occ[a2:b2, c - wt : c] = False
                    labels[a2:b2, c - wt : c] = rid
                room_boxes.append((rid, r0, r1, c, c1))
                prev = rid
                c = c1 + wt
            # The last room of a short row closes with a wall; fill to the wing's end as solid.
        yb += h - wt

    heights = np.where(occ & inside, np.float32(opts.wall_height), np.float32(0.0)).astype(np.float32)
    # Furniture.
    fm = _cells(opts.furniture_margin, res)
    lo_n, hi_n = opts.furniture_per_room
    for _rid, r0, r1, c0, c1 in room_boxes:
        for _ in range(int(rng.integers(lo_n, hi_n + 1))):
            for _attempt in range(20):
                bh = _cells(rng.uniform(*opts.furniture_size), res)
                bw = _cells(rng.uniform(*opts.furniture_size), res)
                if r1 - r0 < bh + 2 * fm or c1 - c0 < bw + 2 * fm:
                    break
                br = int(rng.integers(r0 + fm, r1 - fm - bh + 1))
                bc = int(rng.integers(c0 + fm, c1 - fm - bw + 1))
                window = occ[br - fm : br + bh + fm, bc - fm : bc + bw + fm]
                if window.any():
                    continue
                occ[br : br + bh, bc : bc + bw] = True
                labels[br : br + bh, bc : bc + bw] = 0
                heights[br : br + bh, bc : bc + bw] = rng.uniform(*opts.furniture_height)
                break

    data = np.full((height, width), UNKNOWN, dtype=np.int8)
    data[inside & ~occ] = FREE
    data[inside & occ] = OCCUPIED
    labels[data != FREE] = 0
    grid = GridMap(data, res, 0.0, 0.0)
    return Building(grid=grid, labels=labels, heights=heights, room_count=next_id - 1)
