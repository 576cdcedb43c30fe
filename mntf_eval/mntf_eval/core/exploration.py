"""Exploration metrics (paper Table I): where a run starts, the area it can reach, and how much
of that the final map covers."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from mntf_common.core.grid import GridMap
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
