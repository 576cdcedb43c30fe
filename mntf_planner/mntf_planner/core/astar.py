"""Grid A*, the benchmark's classical baseline (paper Table II).

8-connected over the robot's safe cells (:class:`ClearanceMap`), true diagonal costs
(sqrt 2 cells), no corner cutting (a diagonal move needs both orthogonal neighbours safe),
octile-distance heuristic (admissible and consistent on this graph), so the result is a
shortest 8-connected path. The path is returned unsmoothed: A*'s own answer.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import numpy.typing as npt

from mntf_planner.core.clearance import ClearanceMap
from mntf_planner.errors import NoValidPath

_SQRT2 = math.sqrt(2.0)


def plan_astar(cmap: ClearanceMap, start: tuple[float, float], goal: tuple[float, float]) -> npt.NDArray[np.float64]:
    """[m] (N, 2) polyline start -> goal through safe cell centres; raises NoValidPath."""
    grid = cmap.grid
    rows, cols = grid.rows, grid.cols
    sr, sc = (int(v) for v in grid.world_to_cell(start[0], start[1]))
    gr, gc = (int(v) for v in grid.world_to_cell(goal[0], goal[1]))
    safe = cmap.safe
    if not (safe[sr, sc] and safe[gr, gc]):
        raise NoValidPath("start or goal cell is not safe")
    flat_safe = safe.ravel()
    n = rows * cols
    g_cost = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=bool)
    s, t = sr * cols + sc, gr * cols + gc
    g_cost[s] = 0.0
    moves = [
        (-1, 0, 1.0),
        (1, 0, 1.0),
        (0, -1, 1.0),
        (0, 1, 1.0),
        (-1, -1, _SQRT2),
        (-1, 1, _SQRT2),
        (1, -1, _SQRT2),
        (1, 1, _SQRT2),
    ]

    def h(r: int, c: int) -> float:
        dr, dc = abs(r - gr), abs(c - gc)
        return (dr + dc) + (_SQRT2 - 2.0) * min(dr, dc)

    heap: list[tuple[float, float, int]] = [(h(sr, sc), 0.0, s)]
    while heap:
        _, gv, u = heapq.heappop(heap)
        if closed[u]:
            continue
        closed[u] = True
        if u == t:
            break
        r, c = divmod(u, cols)
        for dr, dc, w in moves:
            nr, nc = r + dr, c + dc
            if nr < 0 or nr >= rows or nc < 0 or nc >= cols:
                continue
            v = nr * cols + nc
            if closed[v] or not flat_safe[v]:
                continue
            if dr and dc and not (flat_safe[r * cols + nc] and flat_safe[nr * cols + c]):
                continue
            ng = gv + w
            if ng < g_cost[v]:
                g_cost[v] = ng
                parent[v] = u
                heapq.heappush(heap, (ng + h(nr, nc), ng, v))
    if not closed[t]:
        raise NoValidPath("A*: no safe 8-connected route between start and goal")
    cells = [t]
    while cells[-1] != s:
        cells.append(int(parent[cells[-1]]))
    idx = np.array(cells[::-1], dtype=np.int64)
    xs, ys = grid.cell_to_world(idx // cols, idx % cols)
    pts = np.column_stack([xs, ys]).astype(np.float64)
    pts[0], pts[-1] = start, goal
    return pts
