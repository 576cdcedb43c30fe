"""Start-goal pairs for planning benchmarks (paper Sec. V: random free pairs) and the
validity rule every planner's answer is judged by."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from mntf_eval.errors import EvalError
from mntf_planner.core.clearance import ClearanceMap, path_is_safe


def sample_pairs(cmap: ClearanceMap, n: int, seed: int, min_distance: float) -> npt.NDArray[np.float64]:
    """(n, 2, 2) [m] start and goal cell centres in the largest 8-connected safe region, at
    least ``min_distance`` [m] apart (fewer when the region has no such pairs to spare)."""
    lab, k = ndimage.label(cmap.safe, structure=np.ones((3, 3), bool))
    if k == 0:
        raise EvalError("no cell of this map has room for the robot")
    sizes = np.bincount(lab.ravel())[1:]
    cells = np.argwhere(lab == int(np.argmax(sizes)) + 1)
    g = cmap.grid
    xy = np.column_stack(g.cell_to_world(cells[:, 0], cells[:, 1]))
    rng = np.random.default_rng(seed)
    out: list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]] = []
    tries = 0
    while len(out) < n and tries < 100 * n:
        tries += 1
        i, j = rng.integers(len(xy), size=2)
        if np.hypot(*(xy[i] - xy[j])) >= min_distance:
            out.append((xy[i], xy[j]))
    return np.array(out, dtype=np.float64).reshape(-1, 2, 2)


def valid_answer(
    cmap: ClearanceMap,
    path: npt.NDArray[np.float64] | None,
    start: npt.NDArray[np.float64],
    goal: npt.NDArray[np.float64],
    tolerance: float = 0.01,  # [m] how far the path's ends may lie from start and goal
) -> bool:
    """A path counts when it starts at ``start``, ends at ``goal`` and passes the checker."""
    if path is None or len(path) < 2:
        return False
    tol = 1e-6 + tolerance
    if np.hypot(*(path[0] - start)) > tol or np.hypot(*(path[-1] - goal)) > tol:
        return False
    return bool(path_is_safe(cmap, path))
