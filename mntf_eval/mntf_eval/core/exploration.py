"""Exploration metrics (paper Table I): where a run starts, the area it can reach, and how much
of that the final map covers; and how much of it a robot could map at all: the part its body
can enter (:func:`robot_centres`, widened by :func:`within`) and the part a planar scan sees
from where its sensor can be (:func:`visible_from`), an estimate of a world's coverage ceiling."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from mntf_common.core.grid import GridMap
from mntf_planner.core.clearance import ClearanceMap
from mntf_sim.core.simulation import auto_start


def start_pose(grid: GridMap, heights: npt.NDArray[np.float32]) -> tuple[float, float]:
    """[m] the simulator's own start rule (the free cell farthest from any obstacle)."""
    x, y, _ = auto_start(grid, heights, 0.0)
    return x, y


def reachable_free(grid: GridMap, start: tuple[float, float]) -> npt.NDArray[np.bool_]:
    """Ground-truth free cells 8-connected to the start cell."""
    free = grid.data == 0
    lab, _ = ndimage.label(free, structure=np.ones((3, 3), bool))
    r, c = (int(v) for v in grid.world_to_cell(*start))
    return np.asarray(lab == lab[r, c]) if lab[r, c] else free


def coverage(truth: GridMap, reach: npt.NDArray[np.bool_], mapped: GridMap) -> float:
    """[1] share of the reachable free cells that the final map calls free (world coordinates)."""
    rr, cc = np.nonzero(reach)
    x, y = truth.cell_to_world(rr, cc)
    mr, mc = mapped.world_to_cell(x, y)
    inside = mapped.in_bounds(mr, mc)
    ok = np.zeros(len(rr), bool)
    ok[inside] = mapped.data[mr[inside], mc[inside]] == 0
    return float(ok.mean()) if len(ok) else 0.0


def robot_centres(grid: GridMap, start: tuple[float, float], radius: float) -> npt.NDArray[np.bool_]:
    """Cells where the centre of a disc of ``radius`` [m] can be: those where it fits by the
    planner's rule (``ClearanceMap``: unknown counts as obstacle) 8-connected to ``start``'s.
    Empty when the start itself does not fit."""
    cmap = ClearanceMap(grid, radius)
    r, c = (int(v) for v in grid.world_to_cell(*start))
    if not (grid.in_bounds(r, c) and cmap.safe[r, c]):
        return np.zeros(grid.data.shape, dtype=bool)
    lab, _ = ndimage.label(cmap.safe, structure=np.ones((3, 3), bool))
    return np.asarray(lab == lab[r, c])


def within(grid: GridMap, mask: npt.NDArray[np.bool_], distance: float) -> npt.NDArray[np.bool_]:
    """Cells whose centre lies within ``distance`` [m] of a cell of ``mask``."""
    if not mask.any():
        return np.zeros(mask.shape, dtype=bool)
    return np.asarray(ndimage.distance_transform_edt(~mask) * grid.resolution <= distance)


def visible_from(
    grid: GridMap,
    viewpoints: npt.NDArray[np.float64],
    max_range: float,
    azimuth_step: float,
) -> npt.NDArray[np.bool_]:
    """Free cells a planar scan sees from any of ``viewpoints`` [m] (N, 2): rays every
    ``azimuth_step`` [rad], sampled every half cell up to ``max_range`` [m] or the first cell
    that is not free (a ray slipping between two diagonal obstacle cells goes on, as a beam
    between two wall pixels does). The mapper clears the cells an in-band beam crosses up to
    its nearest in-band return (occupancy.py), so for walls higher than the sensor this is the
    free space a sweep from there can map. Viewpoints outside free space see nothing."""
    free = np.asarray(grid.data == 0, dtype=bool)
    rows, cols = free.shape
    seen = np.zeros(free.shape, dtype=bool)
    ang = np.arange(0.0, 2.0 * np.pi, azimuth_step)
    steps = np.arange(0.0, max_range / grid.resolution, 0.5)
    dr = np.sin(ang)[:, None] * steps[None, :]
    dc = np.cos(ang)[:, None] * steps[None, :]
    if len(viewpoints) == 0:
        return seen
    vr, vc = grid.world_to_cell(viewpoints[:, 0], viewpoints[:, 1])
    for r0, c0 in zip(np.atleast_1d(vr), np.atleast_1d(vc), strict=True):
        if not grid.in_bounds(int(r0), int(c0)) or not free[r0, c0]:
            continue
        rr = np.rint(r0 + dr).astype(np.int64)
        cc = np.rint(c0 + dc).astype(np.int64)
        inside = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
        rr, cc = np.where(inside, rr, 0), np.where(inside, cc, 0)
        blocked = ~inside | ~free[rr, cc]
        first = np.where(blocked.any(axis=1), blocked.argmax(axis=1), len(steps))
        ray = np.arange(len(steps))[None, :] < first[:, None]
        seen[rr[ray], cc[ray]] = True
    return seen


def lattice(grid: GridMap, mask: npt.NDArray[np.bool_], spacing: float) -> npt.NDArray[np.float64]:
    """[m] (N, 2) centres of the cells of ``mask`` on a lattice of ``spacing`` [m]."""
    k = max(1, int(round(spacing / grid.resolution)))
    rr, cc = np.nonzero(mask)
    keep = (rr % k == 0) & (cc % k == 0)
    x, y = grid.cell_to_world(rr[keep], cc[keep])
    return np.column_stack([x, y]).astype(np.float64)
