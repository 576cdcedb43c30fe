"""A subnetwork's training domain: ground-truth speed and normals, normalisation, sampling.

Ground truth (paper Sec. IV.B.1): the configuration space of the disc robot is the free space
eroded by its radius; obstacle cells are occupied *or unknown*. For a point ``q`` the nearest
obstacle point ``qbar`` comes from the exact EDT of the whole map (so walls outside the room
count), its clearance is ``|q - qbar| - res/2 - robot_radius`` [m], the speed is
``S* = clip(clearance, d_min, d_max) / d_max`` and the normal ``N* = (qbar - q) / |qbar - q|``
points to the obstacle. Coordinates are normalised as in the paper's Eq. 2 but with one scale
for both axes (the larger extent of the bounding box), so that the Eikonal equation stays
isotropic: ``q* = (q - centre) / extent``, inside [-0.5, 0.5]^2.

Sampling: ``near_fraction`` of the pairs start near obstacles (clearance below ``d_max``) with
goals at a normally distributed offset (std ``sigma``) in a uniform direction, snapped to the
nearest valid sample with a KD-tree (the paper's adaptive sampling); ``span_fraction`` join
random points or entry points across the whole domain so long queries are learned too; the
rest start anywhere with a near-style goal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.spatial import cKDTree

from mntf_common.core.grid import GridMap, beyond_window
from mntf_fields.core.config import SamplingConfig, SpeedConfig
from mntf_fields.errors import EmptyDomain


def pairs_within(
    piece: npt.NDArray[np.integer], rng: np.random.Generator, n: int, first: npt.NDArray[np.int64] | None = None
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Indices of ``n`` random pairs of points that share a ``piece`` label (non-negative, one
    per point): the first uniform (or ``first``), the second uniform among its piece's points."""
    i = rng.integers(len(piece), size=n) if first is None else np.asarray(first, dtype=np.int64)
    order = np.argsort(piece, kind="stable")
    counts = np.bincount(piece)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    c = piece[i]
    j = order[starts[c] + (rng.random(n) * counts[c]).astype(np.int64)]
    return i, j


@dataclass(frozen=True, eq=False)
class Domain:
    """A subnetwork's cells and the ground truth around them, on a crop of the map.

    The crop covers the normalised square (``q*`` in [-0.5, 0.5]^2) and its nearest-obstacle
    indices come from the whole map's transform, so every point the network represents reads
    what the whole map gives it; holding a domain does not hold the map it was built on (a
    trainer keeps hundreds, each from another version of a map of millions of cells).
    """

    grid: GridMap  # the map inside the normalised square (a crop, placed where it is)
    offset: tuple[int, int]  # whole-map (row, col) of ``grid``'s cell (0, 0)
    mask: npt.NDArray[np.bool_]  # (rows, cols) of ``grid``: cells of the domain
    valid: npt.NDArray[np.float64]  # (N, 2) [m] centres of domain cells in C-free
    # (rows, cols) of ``grid``: row and column of the nearest obstacle cell, in ``grid``'s
    # cells (it may lie outside the crop)
    nearest_r: npt.NDArray[np.int32]
    nearest_c: npt.NDArray[np.int32]
    centre: tuple[float, float]  # [m]
    extent: float  # [m] larger side of the bounding box (plus margin)
    entries: npt.NDArray[np.float64]  # (K, 2) [m] entry points
    speed: SpeedConfig
    # (N,) which 4-connected piece of C-free each valid cell lies in: a room narrowed by
    # furniture to less than the robot's width splits, and no path inside the domain joins two
    # pieces (4-connected as the FMM stencil the grid fallback and the benchmarks march on).
    component: npt.NDArray[np.int32]

    @property
    def area(self) -> float:
        """[m^2] of the cells where the robot fits."""
        return float(len(self.valid)) * self.grid.resolution**2

    def same_piece_pairs(
        self, rng: np.random.Generator, n: int, first: npt.NDArray[np.int64] | None = None
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """Indices into ``valid`` of ``n`` random pairs joined by C-free: the first uniform
        (or ``first``), the second uniform within the first one's piece."""
        return pairs_within(self.component, rng, n, first)

    def normalise(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray((np.asarray(q, dtype=np.float64) - np.array(self.centre)) / self.extent, dtype=np.float64)

    def denormalise(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray(np.asarray(q, dtype=np.float64) * self.extent + np.array(self.centre), dtype=np.float64)

    def clearance(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """[m] C-space clearance at points ``q`` (negative: the robot would touch an obstacle;
        -inf outside the crop, where no point of the domain lies)."""
        g = self.grid
        r, c = g.world_to_cell(q[:, 0], q[:, 1])
        inside = g.in_bounds(r, c)
        r = np.clip(r, 0, g.rows - 1)
        c = np.clip(c, 0, g.cols - 1)
        bx, by = g.cell_to_world(self.nearest_r[r, c], self.nearest_c[r, c])
        clear = np.hypot(bx - q[:, 0], by - q[:, 1]) - 0.5 * g.resolution - self.speed.robot_radius
        return np.asarray(np.where(inside, clear, -np.inf))

    def ground_truth(self, q: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(S*, N*) at points ``q`` [m]; N* is a unit vector in the (isotropic) normalised frame.
        Points outside the crop read its nearest border cell's obstacle (training samples all
        lie in the domain's cells)."""
        g = self.grid
        r, c = g.world_to_cell(q[:, 0], q[:, 1])
        r = np.clip(r, 0, g.rows - 1)
        c = np.clip(c, 0, g.cols - 1)
        bx, by = g.cell_to_world(self.nearest_r[r, c], self.nearest_c[r, c])
        vec = np.column_stack([bx - q[:, 0], by - q[:, 1]])
        dist = np.hypot(vec[:, 0], vec[:, 1])
        clearance = dist - 0.5 * g.resolution - self.speed.robot_radius
        s = np.clip(clearance, self.speed.d_min, self.speed.d_max) / self.speed.d_max
        n = vec / np.maximum(dist, 1e-9)[:, None]
        return s, n


@dataclass(frozen=True, eq=False)
class ObstacleTransform:
    """Exact EDT of a map's obstacles (occupied or unknown) with nearest-obstacle indices, over
    the whole map or over a window of it (``offset``, the arrays' shape).

    A whole-map one is computed once per map and read by every domain on it; a window's (see
    :func:`obstacle_transform`) serves one domain when few change, at a fraction of the time and
    memory (24 bytes per cell: 260 MB for the 11 M cells a live map of an 11,000 m^2 building
    reaches at 5 cm, unknown margins included).
    """

    edt: npt.NDArray[np.float64]  # [cells]
    nearest_r: npt.NDArray[np.int64]  # whole-map row of the nearest obstacle cell
    nearest_c: npt.NDArray[np.int64]  # whole-map column
    offset: tuple[int, int] = (0, 0)  # whole-map (row, col) of the arrays' (0, 0)

    def covers(self, r0: int, r1: int, c0: int, c1: int) -> bool:
        """Whether the cells [r0, r1) x [c0, c1) of the map lie inside the arrays."""
        o_r, o_c = self.offset
        h, w = self.edt.shape
        return o_r <= r0 and r1 <= o_r + h and o_c <= c0 and c1 <= o_c + w


def _obstacles(data: npt.NDArray[np.int8]) -> npt.NDArray[np.bool_]:
    return np.asarray((data >= 50) | (data < 0))


def obstacle_transform(
    grid: GridMap, box: tuple[int, int, int, int] | None = None, reach: int | None = None
) -> ObstacleTransform:
    """The whole map's transform (exact everywhere), or one for the cells of ``box`` = (r0, r1,
    c0, c1) [cells] that is exact wherever the nearest obstacle lies within ``reach`` cells
    (None: anywhere) and elsewhere names an obstacle at least ``reach`` cells away (so there is
    none nearer than ``reach``), nearest obstacles outside the box included.

    The window is ``box`` widened by a margin of ``reach`` cells (doubled while the window holds
    no obstacle, or, with no ``reach``, until every cell of the box lies nearer to its nearest
    obstacle in the window than to any cell beyond the window's edges, edges on the map's
    border excepted), so that no obstacle outside can be nearer where it counts. The whole map
    is the last resort.
    """
    h, w = grid.data.shape
    if box is None:
        box = (0, h, 0, w)
    r0, r1, c0, c1 = max(box[0], 0), min(box[1], h), max(box[2], 0), min(box[3], w)
    rows, cols = np.arange(r0, r1), np.arange(c0, c1)
    margin = max(int(reach), 1) if reach is not None else 32
    while True:
        i0, i1, j0, j1 = max(r0 - margin, 0), min(r1 + margin, h), max(c0 - margin, 0), min(c1 + margin, w)
        whole = (i0, i1, j0, j1) == (0, h, 0, w)
        obstacle = _obstacles(grid.data[i0:i1, j0:j1])
        if whole or obstacle.any():
            edt, (ir, ic) = ndimage.distance_transform_edt(~obstacle, return_indices=True)
            inner = np.s_[r0 - i0 : r1 - i0, c0 - j0 : c1 - j0]
            outside = beyond_window(rows, cols, (i0, i1, j0, j1), (h, w))
            if whole or bool(((edt[inner] <= outside) | (outside >= (reach if reach is not None else np.inf))).all()):
                return ObstacleTransform(
                    np.asarray(edt, dtype=np.float64),
                    ir.astype(np.int64) + i0,
                    ic.astype(np.int64) + j0,
                    (i0, j0),
                )
        margin *= 2


def build_domain(
    grid: GridMap,
    mask: npt.NDArray[np.bool_],
    speed: SpeedConfig,
    entries: npt.NDArray[np.float64] | None = None,
    margin: float = 0.2,
    transform: ObstacleTransform | None = None,
    mask_offset: tuple[int, int] = (0, 0),
) -> Domain:
    """The domain of the cells ``mask`` (a room or the union of a subnetwork's rooms).

    ``mask``: the whole map's cells, or a window of the map whose first cell is the map's cell
    ``mask_offset`` (row, column) [cells], so that a caller holding a room's box need not
    build a whole-map mask per domain.
    ``transform``: the map's :func:`obstacle_transform`, whole or covering the domain's crop;
    when not given, one exact on the crop is computed here.
    """
    m_r, m_c = mask_offset
    if m_r < 0 or m_c < 0 or m_r + mask.shape[0] > grid.rows or m_c + mask.shape[1] > grid.cols:
        raise ValueError(f"the mask ({mask.shape} at {mask_offset}) lies outside the map ({grid.rows}, {grid.cols})")
    # The bounding box from row and column reductions: a whole-map nonzero() per domain cost
    # the trainer seconds per map update on 11,000 m^2.
    rows = np.flatnonzero(mask.any(axis=1)) + m_r
    cols = np.flatnonzero(mask.any(axis=0)) + m_c
    if not len(rows):
        raise EmptyDomain(f"no cell of the domain (0 cells) has room for a {speed.robot_radius} m robot")
    x0, y0 = grid.cell_to_world(rows[0], cols[0])
    x1, y1 = grid.cell_to_world(rows[-1], cols[-1])
    extent = float(max(x1 - x0, y1 - y0) + 2 * margin + grid.resolution)
    centre = (float((x0 + x1) / 2), float((y0 + y1) / 2))
    # The normalised square in cells, one cell more on every side, clipped to the map.
    lo_r, lo_c = grid.world_to_cell(centre[0] - extent / 2, centre[1] - extent / 2)
    hi_r, hi_c = grid.world_to_cell(centre[0] + extent / 2, centre[1] + extent / 2)
    r0, c0 = max(int(lo_r) - 1, 0), max(int(lo_c) - 1, 0)
    r1, c1 = min(int(hi_r) + 2, grid.rows), min(int(hi_c) + 2, grid.cols)
    if transform is None:
        # Beyond d_max of clearance the speed is 1 and the normal has no weight (the factor
        # (1 - S*) of L_N, Sec. IV.B), and a rollout only asks whether clearance is >= 0: the
        # nearest obstacle must be exact only within that distance.
        reach = int(np.ceil((speed.d_max + speed.robot_radius) / grid.resolution + 0.5)) + 1
        transform = obstacle_transform(grid, (r0, r1, c0, c1), reach)
    t = transform
    if not t.covers(r0, r1, c0, c1):
        raise ValueError(f"the obstacle transform (at {t.offset}, {t.edt.shape}) does not cover the domain's crop")
    tbox = np.s_[r0 - t.offset[0] : r1 - t.offset[0], c0 - t.offset[1] : c1 - t.offset[1]]
    sub = grid.crop(r0, c0, r1, c1)
    # The mask's cells all lie in the square; the square may reach beyond the mask's window.
    sub_mask = np.zeros((r1 - r0, c1 - c0), dtype=bool)
    a0, a1 = max(r0, m_r), min(r1, m_r + mask.shape[0])
    b0, b1 = max(c0, m_c), min(c1, m_c + mask.shape[1])
    sub_mask[a0 - r0 : a1 - r0, b0 - c0 : b1 - c0] = mask[a0 - m_r : a1 - m_r, b0 - m_c : b1 - m_c]
    clearance = t.edt[tbox] * grid.resolution - 0.5 * grid.resolution - speed.robot_radius
    cfree = sub_mask & (clearance >= 0.0) & (sub.data == 0)
    if not cfree.any():
        raise EmptyDomain(
            f"no cell of the domain ({int(mask.sum())} cells) has room for a {speed.robot_radius} m robot"
        )
    vr, vc = np.nonzero(cfree)
    vx, vy = sub.cell_to_world(vr, vc)
    pieces, _ = ndimage.label(cfree)
    component = pieces[vr, vc].astype(np.int32) - 1
    return Domain(
        grid=sub,
        offset=(r0, c0),
        mask=sub_mask,
        valid=np.column_stack([vx, vy]),
        nearest_r=(t.nearest_r[tbox] - r0).astype(np.int32),
        nearest_c=(t.nearest_c[tbox] - c0).astype(np.int32),
        centre=centre,
        extent=extent,
        entries=np.zeros((0, 2)) if entries is None else np.asarray(entries, dtype=np.float64).reshape(-1, 2),
        speed=speed,
        component=component,
    )


@dataclass(frozen=True, eq=False)
class PairBatch:
    """Training pairs in normalised coordinates with their ground truth."""

    qs: npt.NDArray[np.float32]  # (N, 2)
    qg: npt.NDArray[np.float32]
    ss: npt.NDArray[np.float32]  # (N,) S*(qs)
    sg: npt.NDArray[np.float32]
    ns: npt.NDArray[np.float32]  # (N, 2) N*(qs)
    ng: npt.NDArray[np.float32]


def sample_pairs(dom: Domain, cfg: SamplingConfig, rng: np.random.Generator) -> PairBatch:
    n = cfg.pool_pairs
    res = dom.grid.resolution
    pts = dom.valid
    tree = cKDTree(pts)
    s_all, _ = dom.ground_truth(pts)
    near = np.flatnonzero(s_all < 1.0)
    n_near = int(n * cfg.near_fraction) if len(near) else 0
    n_span = int(n * cfg.span_fraction)
    n_rest = n - n_near - n_span

    def jitter(q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.asarray(q + rng.uniform(-0.5 * res, 0.5 * res, q.shape), dtype=np.float64)

    def offset_goals(starts: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        length = np.abs(rng.normal(0.0, cfg.sigma, len(starts))) * dom.extent
        ang = rng.uniform(0.0, 2.0 * np.pi, len(starts))
        cand = starts + np.column_stack([np.cos(ang), np.sin(ang)]) * length[:, None]
        _, idx = tree.query(cand)
        return np.asarray(pts[idx], dtype=np.float64)

    starts = [pts[near[rng.integers(len(near), size=n_near)]]] if n_near else []
    goals = [offset_goals(starts[0])] if n_near else []
    ia, ib = dom.same_piece_pairs(rng, n_span)  # T between two pieces has no meaning to learn
    a, b = pts[ia], pts[ib]
    if len(dom.entries) and n_span:
        # A third from a doorway to anywhere in the doorway's piece.
        k = n_span // 3
        _, idx = tree.query(dom.entries)
        door = idx[rng.integers(len(idx), size=k)]
        a[:k], b[:k] = pts[door], pts[dom.same_piece_pairs(rng, k, door)[1]]
    starts.append(a)
    goals.append(b)
    r = pts[rng.integers(len(pts), size=n_rest)]
    starts.append(r)
    goals.append(offset_goals(r))
    qs = jitter(np.vstack(starts))
    qg = jitter(np.vstack(goals))
    swap = rng.random(len(qs)) < 0.5  # the metric is symmetric; train both orders
    qs[swap], qg[swap] = qg[swap].copy(), qs[swap].copy()
    ss, ns = dom.ground_truth(qs)
    sg, ng = dom.ground_truth(qg)
    f = np.float32
    return PairBatch(
        dom.normalise(qs).astype(f), dom.normalise(qg).astype(f), ss.astype(f), sg.astype(f), ns.astype(f), ng.astype(f)
    )
