"""Entry points, the navigation graph and subnetwork assignment (paper Sec. IV.A.2).

Entry points: wherever two rooms touch (4-neighbour cells with different room labels), each
connected stretch of contact is a doorway; its entry point is the contact cell farthest from
any obstacle (the middle of a door opening, where the robot fits best; ties go to the cell
nearest the stretch's centre), shared by both rooms (the shared node is the paper's zero-cost identity
between the two rooms' entry points). Entry ids are stable: a doorway between the same rooms
within ``match_distance`` of a previous one keeps its id.

Edges join every two entry points of one room. Until the room's neural field predicts it,
an edge's travel time is estimated: the geodesic distance through the room's free cells
(scikit-fmm on the room's crop; ``estimate = "grid"``) or the straight-line distance
(``"euclidean"``), divided by the nominal speed, marked as an estimate.

Subnetworks follow the paper's rule exactly: a room joins an existing subnetwork when (1) at
least ``min_overlap`` of the room's bounding box lies inside the subnetwork's bounding box,
(2) the room shares a doorway with a room already in it, and (3) the enlarged bounding box
stays within ``max_size`` on both axes; otherwise it starts a new one. Assignments persist.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from mntf_mapping.core.rooms import Room, Segmentation

_EIGHT = np.ones((3, 3), dtype=bool)


@dataclass(frozen=True)
class GraphOptions:
    match_distance: float = 0.6  # [m] a doorway this close to a previous one keeps its id
    min_door_width: float = 0.2  # [m] shorter contacts are corners, not doorways
    estimate: str = "grid"  # "grid" (FMM through the room) or "euclidean"
    nominal_speed: float = 1.0  # [m/s] converts distances to travel times
    min_overlap: float = 0.5  # [1] share of a room's bounding box inside the subnetwork's box
    max_size: float = 12.0  # [m] largest side of a subnetwork's bounding box


@dataclass(frozen=True)
class Door:
    id: int
    rooms: tuple[int, int]  # (smaller id, larger id)
    x: float  # [m] entry point, frame map
    y: float  # [m]
    width: float  # [m] length of the contact between the rooms


@dataclass(frozen=True)
class Edge:
    a: int  # door id
    b: int  # door id
    room: int
    length: float  # [m]
    travel_time: float  # [s]
    predicted: bool = False


@dataclass(frozen=True)
class BBox:
    xmin: float
    ymin: float
    xmax: float
    ymax: float

    @property
    def area(self) -> float:
        return max(self.xmax - self.xmin, 0.0) * max(self.ymax - self.ymin, 0.0)

    def union(self, o: BBox) -> BBox:
        return BBox(min(self.xmin, o.xmin), min(self.ymin, o.ymin), max(self.xmax, o.xmax), max(self.ymax, o.ymax))

    def intersection_area(self, o: BBox) -> float:
        w = min(self.xmax, o.xmax) - max(self.xmin, o.xmin)
        h = min(self.ymax, o.ymax) - max(self.ymin, o.ymin)
        return max(w, 0.0) * max(h, 0.0)


def room_bbox(seg: Segmentation, room_id: int) -> BBox:
    r0, c0, r1, c1 = seg.rooms[room_id].bounds
    res = seg.grid.resolution
    return BBox(float(c0 * res), float(r0 * res), float(c1 * res), float(r1 * res))


def find_contacts(labels: npt.NDArray[np.int32]) -> dict[tuple[int, int], npt.NDArray[np.int64]]:
    """(room a, room b) -> (N, 2) grid cells on either side of their shared boundary."""
    out: dict[tuple[int, int], list[npt.NDArray[np.int64]]] = {}
    for axis in (0, 1):
        a = labels[:-1, :] if axis == 0 else labels[:, :-1]
        b = labels[1:, :] if axis == 0 else labels[:, 1:]
        m = (a > 0) & (b > 0) & (a != b)
        rr, cc = np.nonzero(m)
        if not len(rr):
            continue
        la, lb = a[rr, cc], b[rr, cc]
        lo, hi = np.minimum(la, lb), np.maximum(la, lb)
        r2, c2 = (rr + 1, cc) if axis == 0 else (rr, cc + 1)
        key = lo.astype(np.int64) * 1_000_003 + hi
        order = np.argsort(key, kind="stable")
        key, rr, cc, r2, c2, lo, hi = key[order], rr[order], cc[order], r2[order], c2[order], lo[order], hi[order]
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        ends = np.r_[starts[1:], len(key)]
        for s, e in zip(starts, ends, strict=True):
            pair = (int(lo[s]), int(hi[s]))
            pts = np.vstack([np.column_stack([rr[s:e], cc[s:e]]), np.column_stack([r2[s:e], c2[s:e]])])
            out.setdefault(pair, []).append(pts)
    return {k: np.unique(np.vstack(v), axis=0) for k, v in out.items()}


class DoorRegistry:
    """Finds doorways and keeps their ids stable across segmentations."""

    def __init__(self, opts: GraphOptions) -> None:
        self.opts = opts
        self._known: list[Door] = []
        self._next = 1
        # (room a, room b) -> (their Room objects, entry points (x, y, width)): two confirmed
        # rooms never change, so neither do the doorways between them (nor their entry points,
        # which the networks trained on them rely on).
        self._between: dict[tuple[int, int], tuple[Room, Room, list[tuple[float, float, float]]]] = {}

    def doors(self, seg: Segmentation) -> list[Door]:
        found: list[Door] = []
        used: set[int] = set()
        between: dict[tuple[int, int], tuple[Room, Room, list[tuple[float, float, float]]]] = {}
        for pair, cells in sorted(find_contacts(seg.labels).items()):
            a, b = seg.rooms[pair[0]], seg.rooms[pair[1]]
            kept = self._between.get(pair)
            same = kept is not None and kept[0] is a and kept[1] is b
            entries = kept[2] if kept is not None and same else self._entries(seg, cells)
            between[pair] = (a, b, entries)
            for x, y, width in entries:
                did = self._match(pair, x, y, used)
                used.add(did)
                found.append(Door(did, pair, x, y, width))
        self._between = between
        self._known = found + [d for d in self._known if d.id not in used and set(d.rooms) <= set(seg.rooms)]
        return found

    def _entries(self, seg: Segmentation, cells: npt.NDArray[np.int64]) -> list[tuple[float, float, float]]:
        """Entry point and width of each doorway along one contact between two rooms."""
        grid = seg.grid
        res = grid.resolution
        r0, c0 = cells.min(axis=0)
        r1, c1 = cells.max(axis=0) + 1
        raster = np.zeros((r1 - r0, c1 - c0), bool)
        raster[cells[:, 0] - r0, cells[:, 1] - c0] = True
        comp, n = ndimage.label(raster, structure=_EIGHT)
        out = []
        for k in range(1, n + 1):
            pts = np.argwhere(comp == k) + (r0, c0)
            span = pts.max(axis=0) - pts.min(axis=0) + 1
            width = float(math.hypot(*span) * res) if min(span) > 2 else float(max(span) * res)
            if width < self.opts.min_door_width:
                continue
            best = _widest_cell(grid.data, pts)
            x, y = (float(v) for v in grid.cell_to_world(best[0], best[1]))
            out.append((x, y, width))
        return out

    def _match(self, pair: tuple[int, int], x: float, y: float, used: set[int]) -> int:
        best, best_d = 0, self.opts.match_distance
        for d in self._known:
            if d.rooms == pair and d.id not in used:
                dist = math.hypot(d.x - x, d.y - y)
                if dist <= best_d:
                    best, best_d = d.id, dist
        if best:
            return best
        self._next += 1
        return self._next - 1


def _widest_cell(data: npt.NDArray[np.int8], pts: npt.NDArray[np.int64], pad: int = 24) -> npt.NDArray[np.int64]:
    """The contact cell with the largest clearance (EDT on a crop around the contact)."""
    r0, c0 = np.maximum(pts.min(axis=0) - pad, 0)
    r1, c1 = np.minimum(pts.max(axis=0) + pad + 1, data.shape)
    free = (data[r0:r1, c0:c1] >= 0) & (data[r0:r1, c0:c1] < 50)
    edt = ndimage.distance_transform_edt(free)
    clear = edt[pts[:, 0] - r0, pts[:, 1] - c0]
    centre = pts.mean(axis=0)
    # Half a cell of clearance is noise on a staircase edge: prefer central cells among the widest.
    score = np.floor(clear * 2.0) - 1e-3 * np.sqrt(((pts - centre) ** 2).sum(axis=1))
    return np.asarray(pts[int(np.argmax(score))])


class RoomDistances:
    """Entry-to-entry distances through each room (``estimate = "grid"``), kept between updates
    for a room whose cells and entry points are unchanged: a confirmed room is the same
    ``Room`` object in every later segmentation, so on a large map nearly every room's FMM
    solves are done once. An unconfirmed room is a new object in every segmentation; the
    unconfirmed rooms far from the robot keep their cells from update to update, and their
    cells are compared (the solves read nothing else of the map)."""

    def __init__(self) -> None:
        self._kept: dict[int, tuple[Room, tuple[tuple[float, float], ...], npt.NDArray[np.float64]]] = {}

    def get(self, seg: Segmentation, rid: int, ds: list[Door]) -> npt.NDArray[np.float64]:
        room = seg.rooms[rid]
        key = tuple((d.x, d.y) for d in ds)
        kept = self._kept.get(rid)
        if kept is not None and kept[1] == key and (kept[0] is room or np.array_equal(kept[0].cells, room.cells)):
            return kept[2]
        dist = _room_distances(seg, rid, ds)
        self._kept[rid] = (room, key, dist)
        return dist

    def forget_missing(self, seg: Segmentation) -> None:
        for rid in [r for r in self._kept if r not in seg.rooms]:
            del self._kept[rid]


def room_edges(
    seg: Segmentation, doors: list[Door], opts: GraphOptions, kept: RoomDistances | None = None
) -> list[Edge]:
    """Edges between every two entry points of each room, with estimated travel times
    (``kept``: distances of unchanged rooms from earlier updates)."""
    by_room: dict[int, list[Door]] = {}
    for d in doors:
        for r in d.rooms:
            by_room.setdefault(r, []).append(d)
    if kept is None:
        kept = RoomDistances()
    kept.forget_missing(seg)
    edges: list[Edge] = []
    for rid, ds in sorted(by_room.items()):
        if len(ds) < 2:
            continue
        dist = kept.get(seg, rid, ds) if opts.estimate == "grid" else None
        for i in range(len(ds)):
            for j in range(i + 1, len(ds)):
                a, b = ds[i], ds[j]
                length = float(dist[i, j]) if dist is not None else math.hypot(a.x - b.x, a.y - b.y)
                if not math.isfinite(length):
                    continue  # no free path inside the room between these two doorways
                edges.append(Edge(a.id, b.id, rid, length, length / opts.nominal_speed))
    return edges


def _room_distances(seg: Segmentation, rid: int, ds: list[Door]) -> npt.NDArray[np.float64]:
    import skfmm

    grid = seg.grid
    res = grid.resolution
    cells = seg.rooms[rid].cells - np.array(seg.offset)
    r0, c0 = np.maximum(cells.min(axis=0) - 2, 0)
    r1, c1 = np.minimum(cells.max(axis=0) + 3, (grid.rows, grid.cols))
    dom = np.zeros((r1 - r0, c1 - c0), bool)
    dom[cells[:, 0] - r0, cells[:, 1] - c0] = True
    # Entry points sit on the room's edge, possibly on the neighbour's side: include them.
    pts = []
    for d in ds:
        r, c = (int(v) for v in grid.world_to_cell(d.x, d.y))
        pts.append((r - r0, c - c0))
        dom[r - r0, c - c0] = True
    # An estimate only: solve on a grid twice as coarse (a coarse cell is in the domain when
    # any of its four cells is), five times cheaper and within a few cm on room scales.
    h, w = (dom.shape[0] + 1) // 2, (dom.shape[1] + 1) // 2
    pad = np.zeros((2 * h, 2 * w), bool)
    pad[: dom.shape[0], : dom.shape[1]] = dom
    coarse = pad.reshape(h, 2, w, 2).any(axis=(1, 3))
    cpts = [(pr // 2, pc // 2) for pr, pc in pts]
    out = np.full((len(ds), len(ds)), np.inf)
    np.fill_diagonal(out, 0.0)
    # The distances are symmetric: the last entry point's row is every other one's column.
    for i, (pr, pc) in enumerate(cpts[:-1]):
        phi = np.ones(coarse.shape)
        phi[pr, pc] = -1.0
        try:
            dist = np.ma.filled(skfmm.distance(np.ma.MaskedArray(phi, mask=~coarse), dx=2 * res), np.inf)
        except ValueError:
            continue
        for j, (qr, qc) in enumerate(cpts):
            out[i, j] = abs(dist[qr, qc]) + res if i != j else 0.0
    return np.asarray(np.minimum(out, out.T), dtype=np.float64)


@dataclass
class Subnetwork:
    id: int
    rooms: list[int] = field(default_factory=list)
    bbox: BBox | None = None


class SubnetworkAssigner:
    """The paper's three conditions; assignments of rooms persist once made."""

    def __init__(self, opts: GraphOptions) -> None:
        self.opts = opts
        self.networks: dict[int, Subnetwork] = {}
        self.room_to_net: dict[int, int] = {}
        self._next = 1

    def assign(self, seg: Segmentation, doors: list[Door]) -> dict[int, int]:
        neighbours: dict[int, set[int]] = {}
        for d in doors:
            a, b = d.rooms
            neighbours.setdefault(a, set()).add(b)
            neighbours.setdefault(b, set()).add(a)
        # Rooms that vanished (merged or split away while unconfirmed) leave their networks.
        for rid in [r for r in self.room_to_net if r not in seg.rooms]:
            net = self.networks[self.room_to_net.pop(rid)]
            net.rooms.remove(rid)
        for net in self.networks.values():
            boxes = [room_bbox(seg, r) for r in net.rooms]
            net.bbox = _union(boxes)
        for rid in sorted(seg.rooms):
            if rid in self.room_to_net:
                continue
            box = room_bbox(seg, rid)
            chosen = None
            # Only a network holding a neighbour of the room can take it (connected): those are
            # looked up through the neighbours instead of testing every network of the building.
            near = {self.room_to_net[n] for n in neighbours.get(rid, ()) if n in self.room_to_net}
            for net in (self.networks[i] for i in sorted(near)):
                if net.bbox is None or not net.rooms:
                    continue
                overlap = net.bbox.intersection_area(box) / max(box.area, 1e-9)
                grown = net.bbox.union(box)
                small = max(grown.xmax - grown.xmin, grown.ymax - grown.ymin) <= self.opts.max_size
                if overlap >= self.opts.min_overlap and small:
                    chosen = net
                    break
            if chosen is None:
                chosen = Subnetwork(self._next)
                self._next += 1
                self.networks[chosen.id] = chosen
            chosen.rooms.append(rid)
            chosen.bbox = box if chosen.bbox is None else chosen.bbox.union(box)
            self.room_to_net[rid] = chosen.id
        return dict(self.room_to_net)


def _union(boxes: list[BBox]) -> BBox | None:
    if not boxes:
        return None
    out = boxes[0]
    for b in boxes[1:]:
        out = out.union(b)
    return out
