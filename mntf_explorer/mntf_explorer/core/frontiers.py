"""Frontiers, their clustering, and the views they offer (paper Sec. IV.C).

A frontier cell is a free cell with an unknown 4-neighbour, where that unknown space is at least
``min_unknown_width`` across (``open_unknown``: thinner unknown space, the inside of a thick wall
or the unhit cells of a dotted thin one, is never seen into, so without this rule a long wall
would be a frontier that no visit removes). The room segmenter uses the same rule to confirm
rooms. Frontier cells are clustered with
DBSCAN (scikit-learn; ``eps`` and ``min_samples`` are the explorer's parameters); points DBSCAN
calls noise are ignored. Each cluster's *view* is the cell nearest the cluster's mean where the
robot fits and that it can reach on the current map (a frontier hugs walls and unknown space;
the view must be plannable), searched within ``view_search`` of the mean. A cluster whose mean
has no such cell near (a long thin wedge of rays seen through a doorway: its mean lies metres
beyond the door, where the robot does not fit) gets the reachable cell nearest to any of its
cells instead, again within ``view_search``: the doorway, from which the rest can be seen. Clusters smaller than ``min_cluster_cells``
(down to ``small_cluster_cells``, with DBSCAN's noise regrouped) are returned too: the explorer
visits a cluster under ``min_cluster_cells`` only when no larger one is left, before it calls
the map done (session.py, the one place that rule lives).
When no cluster has a view that near (``approach``), each gets the reachable cell nearest its
mean, however far: in a large room a sparse scan (1 deg azimuth steps are 17 cm apart at 10 m)
leaves unknown stripes between the rays, so the reachable area ends metres short of the real
frontier; driving towards it fills the stripes, where otherwise every frontier would look
unreachable and exploration would end at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree
from sklearn.cluster import DBSCAN

from mntf_common.core.grid import GridMap, open_unknown
from mntf_planner.core.clearance import ClearanceMap

_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


@dataclass(frozen=True)
class FrontierOptions:
    eps: float = 0.3  # [m] DBSCAN neighbourhood radius
    min_samples: int = 6  # [1] DBSCAN core-point neighbours (smaller groups are noise)
    min_cluster_cells: int = 15  # [1] clusters with fewer cells are ignored (0.75 m; a sensor hole is not worth a trip)
    view_search: float = 1.5  # [m] a view is searched this far from the cluster mean (else from its nearest cell)
    min_unknown_width: float = 0.4  # [m] unknown space thinner than this makes no frontier (wall insides, wall holes)
    approach: bool = True  # no view within view_search anywhere: use the nearest reachable cell, however far
    # Clusters down to this size, DBSCAN's noise regrouped with 2 samples included, are offered
    # as well and visited when no larger one is left: a doorway seen at a slant leaves a short,
    # sparse frontier, and ignoring it ended exploration with a room behind it unseen (0: never).
    small_cluster_cells: int = 5  # [1]


@dataclass(frozen=True)
class FrontierCluster:
    centre: tuple[float, float]  # [m] mean of the cluster's cells, frame map
    view: tuple[float, float] | None  # [m] where the robot would go to look (None: no safe cell near)
    cells: int
    # [m] (cells, 2) the cluster's frontier cell centres, frame map: how a view given up is
    # recognised when its frontier comes back with another shape (explorer.py)
    points: npt.NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 2)), repr=False, compare=False)


def reachable_mask(
    cmap: ClearanceMap, robot: tuple[float, float], connect_radius: float | None = None
) -> npt.NDArray[np.bool_]:
    """Safe cells 8-connected to the robot's cell: views are only placed where the robot can
    drive on the current map (a frontier seen through an unmapped doorway gets its view on
    this side of it). Connection goes through cells where a disc of ``connect_radius`` [m]
    fits (default: the map's own radius): a doorway a few noisy jamb cells have narrowed below
    the safe radius must not wall the robot in (a 0.8 m door leaves a 0.35 m disc almost no
    slack)."""
    g = cmap.grid
    passable = cmap.safe if connect_radius is None else cmap.fits(connect_radius)
    r, c = (int(v) for v in g.world_to_cell(*robot))
    if not (g.in_bounds(r, c) and passable[r, c]):
        return np.asarray(cmap.safe, dtype=bool)
    # OpenCV's labelling: the same 8-connected components as scipy's label, several times faster.
    _, lab = cv2.connectedComponents(passable.astype(np.uint8), connectivity=8)
    return np.asarray((lab == lab[r, c]) & cmap.safe, dtype=bool)


def escape_point(
    cmap: ClearanceMap, robot: tuple[float, float], radius: float, body_radius: float, reach: float
) -> tuple[float, float] | None:
    """[m] the nearest cell centre within ``reach`` [m] where a disc of ``radius`` fits and the
    straight way to it from ``robot`` is safe for a disc of ``body_radius``, or None. A robot that has come closer to an obstacle than the planning margin (a pillar mapped
    a cell off) plans from there, with the margin, instead of planning with none: a path at
    the bare radius leaves no room for the map's or the follower's errors."""
    g = cmap.grid
    r, c = (int(v) for v in g.world_to_cell(*robot))
    k = int(np.ceil(reach / g.resolution))
    r0, r1 = max(r - k, 0), min(r + k + 1, g.rows)
    c0, c1 = max(c - k, 0), min(c + k + 1, g.cols)
    if r0 >= r1 or c0 >= c1:
        return None
    rr, cc = np.nonzero(cmap.fits(radius)[r0:r1, c0:c1])
    if not len(rr):
        return None
    xs, ys = g.cell_to_world(rr + r0, cc + c0)
    pts = np.column_stack([xs, ys]).astype(np.float64)
    d = np.hypot(pts[:, 0] - robot[0], pts[:, 1] - robot[1])
    keep = d <= reach
    pts, d = pts[keep], d[keep]
    body = cmap.fits(body_radius)
    t = np.linspace(0.0, 1.0, int(np.ceil(reach / (0.25 * g.resolution))) + 2)
    a = np.array(robot, dtype=np.float64)
    for i in np.argsort(d):  # nearest first
        line = a + (pts[i] - a) * t[:, None]
        lr, lc = g.world_to_cell(line[:, 0], line[:, 1])
        if bool(g.in_bounds(lr, lc).all()) and bool(body[lr, lc].all()):
            return float(pts[i, 0]), float(pts[i, 1])
    return None


def _safe_cells(
    grid: GridMap, safe: npt.NDArray[np.bool_], pts: npt.NDArray[np.float64], reach: float
) -> npt.NDArray[np.float64]:
    """[m] (N, 2) centres of the ``safe`` cells in the box around ``pts`` widened by ``reach``
    [m] (every cell within ``reach`` of a point is in it), in the whole grid's row-major order,
    so that the first of equally near cells is the one a search of the whole map finds."""
    k = int(np.ceil(reach / grid.resolution)) + 1
    r, c = grid.world_to_cell(pts[:, 0], pts[:, 1])
    r0, r1 = max(int(np.min(r)) - k, 0), min(int(np.max(r)) + k + 1, grid.rows)
    c0, c1 = max(int(np.min(c)) - k, 0), min(int(np.max(c)) + k + 1, grid.cols)
    if r0 >= r1 or c0 >= c1:
        return np.zeros((0, 2))
    rc = np.argwhere(safe[r0:r1, c0:c1])
    return np.column_stack(grid.cell_to_world(rc[:, 0] + r0, rc[:, 1] + c0)).astype(np.float64).reshape(-1, 2)


def frontier_mask(grid: GridMap, min_unknown_width: float = 0.0) -> npt.NDArray[np.bool_]:
    """Free cells 4-adjacent to unknown space at least ``min_unknown_width`` [m] across."""
    # OpenCV's dilation: the same cells as scipy's binary_dilation, several times faster on a
    # whole map (cells beyond the border are not unknown for either).
    near_unknown = cv2.dilate(open_unknown(grid, min_unknown_width).astype(np.uint8), _CROSS.astype(np.uint8)) > 0
    return np.asarray((grid.data == 0) & near_unknown, dtype=bool)


def cluster_frontiers(
    grid: GridMap, safe: npt.NDArray[np.bool_], opts: FrontierOptions
) -> tuple[list[FrontierCluster], int]:
    """Clusters (noise dropped) and the number of frontier cells. ``safe``: cells where the
    robot fits (a ClearanceMap's mask of the same grid)."""
    mask = frontier_mask(grid, opts.min_unknown_width)
    rc = np.argwhere(mask)
    if len(rc) == 0:
        return [], 0
    xy = np.column_stack(grid.cell_to_world(rc[:, 0], rc[:, 1]))
    labels = DBSCAN(eps=opts.eps, min_samples=opts.min_samples).fit_predict(xy)
    found = [xy[labels == k] for k in sorted(set(labels.tolist()) - {-1})]
    groups = [pts for pts in found if len(pts) >= opts.min_cluster_cells]
    if 0 < opts.small_cluster_cells < opts.min_cluster_cells:
        groups += [pts for pts in found if opts.small_cluster_cells <= len(pts) < opts.min_cluster_cells]
        noise = xy[labels == -1]
        if len(noise) >= opts.small_cluster_cells:
            again = DBSCAN(eps=opts.eps, min_samples=2).fit_predict(noise)
            groups += [
                pts
                for k in sorted(set(again.tolist()) - {-1})
                if len(pts := noise[again == k]) >= opts.small_cluster_cells
            ]
    centres = [pts.mean(axis=0) for pts in groups]
    views: list[tuple[float, float] | None] = []
    for pts, centre in zip(groups, centres, strict=True):
        view = None
        # Only the safe cells near the cluster can hold its view: a box around it, not the
        # whole map once per cluster (dozens of clusters on a million safe cells).
        near = _safe_cells(grid, safe, centre[None, :], opts.view_search)
        d = np.hypot(*(near - centre).T)
        if len(near) and d.min() <= opts.view_search:
            i = int(np.argmin(d))
            view = (float(near[i, 0]), float(near[i, 1]))
        else:
            near = _safe_cells(grid, safe, pts, opts.view_search)
            if len(near):
                dist, idx = cKDTree(near).query(pts, distance_upper_bound=opts.view_search)
                j = int(np.argmin(dist))
                if np.isfinite(dist[j]):
                    view = (float(near[idx[j], 0]), float(near[idx[j], 1]))
        views.append(view)
    if opts.approach and groups and all(v is None for v in views) and safe.any():
        safe_rc = np.argwhere(safe)
        safe_xy = np.column_stack(grid.cell_to_world(safe_rc[:, 0], safe_rc[:, 1]))
        for n, centre in enumerate(centres):
            i = int(np.argmin(np.hypot(*(safe_xy - centre).T)))
            views[n] = (float(safe_xy[i, 0]), float(safe_xy[i, 1]))
    out = [
        FrontierCluster((float(centre[0]), float(centre[1])), view, len(pts), pts)
        for pts, centre, view in zip(groups, centres, views, strict=True)
    ]
    return out, len(rc)
