"""Hierarchical mNTFields planning: a graph search over doorways, neural rollouts in rooms.

Paper Sec. IV.D. A query (start, goal) is answered in five steps:

1. find the rooms of start and goal (room labels; a point on no label takes the nearest
   labelled cell within ``snap_distance``);
2. connect the start to every entry point of its room, and every entry point of the goal's
   room to the goal, with travel times predicted by that room's network (one batched call);
   rollouts and predictions use each entry point's *anchor*, the nearest point of the room
   with some clearance to spare, joined to the entry point by a stub (the doorway is the
   edge of the network's domain, where its gradient is least reliable, and an entry point
   moved off a narrow doorway may lie outside the room altogether): a straight one where it
   is safe, else the shortest grid path (FMM) of at most ``anchor_path_reach``;
3. shortest route over the navigation graph: entry-to-entry costs are precomputed all-pairs
   (Dijkstra, scipy), so a query only adds its two connections, ``min_ij cs_i + D_ij + cg_j``;
   an entry point joins only the rooms the robot can step into from it (``entry_reach``);
4. the path: the first and last segments are rolled out along the arrival-time gradients of
   their networks, batched together (:class:`~mntf_fields.core.cache.FieldBank`), the two
   halves of a rollout joining as soon as a straight free segment connects them; segments
   between two entry points of one room do not depend on the query and were rolled out, checked
   and smoothed once when the roadmap was built;
5. every segment is checked against the occupancy map with the robot radius; a rollout that
   grazes an obstacle is first nudged off it along the distance-transform gradient (its shape
   kept) and checked again; a segment that still fails is re-planned by FMM restricted to its
   room (``fallback``), and its index is reported.

A room whose subnetwork has no trained network yet is crossed on the grid (FMM in the room).
The roadmap is immutable once built; the planner swaps a new one in with one assignment.

Entry-to-entry segments are kept across builds in a :class:`SegmentStore`, under a digest of
everything each depends on (the room's domain and safe cells, the network and its cache, the
stubs, the options): a live map's rebuild rolls out only rooms that changed, and a bundle that
carries its store is served without evaluating a single network at load (the networks' tables
are then built on a query's first visit to their room, :class:`~mntf_fields.core.cache.TablePool`).
A stored segment is checked against the current map before it is used, like every segment.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import numpy.typing as npt
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mntf_common.core.grid import GridMap, anchor_offset, obstacle_distance
from mntf_fields.core.cache import AnyCache, FieldBank
from mntf_fields.core.config import RolloutConfig
from mntf_planner.core.clearance import (
    ClearanceMap,
    path_is_safe,
    paths_safe,
    polyline_length,
    push_out,
    segments_safe,
)
from mntf_planner.core.fmm import (
    GeodesicField,
    Window,
    descent,
    extract_path,
    geodesic_field,
    path_on_field,
    plan_fmm,
    shortcut,
)
from mntf_planner.errors import NoRouteInGraph, NoValidPath

Point = npt.NDArray[np.float64]  # [m] (2,)

_SQUARE = np.ones((3, 3), dtype=bool)


# Room ids per cell: int32 (bundles, tests) or the uint16 of a RoomLabels message, kept as the
# message carries it (a map-sized int32 copy is 45 MB at 11,000 m^2).
RoomIds = npt.NDArray[np.int32] | npt.NDArray[np.uint16]


@dataclass(frozen=True)
class DoorNode:
    id: int
    x: float  # [m] frame map
    y: float  # [m]
    rooms: tuple[int, ...]


@dataclass(frozen=True, eq=False)
class RoomLayout:
    """The high level as the planner needs it (from RoomLabels + NavGraph + RoomArray, or a bundle)."""

    labels: RoomIds  # (rows, cols) room id per cell of the planning grid, 0 = none
    doors: tuple[DoorNode, ...]
    room_subnet: dict[int, int]  # room id -> subnetwork id (-1: unassigned)


@dataclass(frozen=True, eq=False)
class SubnetField:
    id: int
    rooms: tuple[int, ...]
    cache: AnyCache
    # Digest of the weights and the cache's geometry and options: segments rolled out with
    # this network are kept under it (b"": never kept).
    key: bytes = b""


@dataclass(frozen=True)
class RoadmapOptions:
    # Twice the trainer's evaluation step: rollouts run in rooms whose paths are checked and
    # smoothed afterwards, and a query's cost is its steps (halving it costs about a third more
    # time per query for paths well under 1 % shorter).
    rollout_step: float = 0.20  # [m] rollout step for planning queries
    meet_distance: float = 0.30  # [m] the two halves meet within this
    max_steps: int = 400  # [1] per half
    snap_distance: float = 1.0  # [m] a point on no room label takes the nearest room within this
    room_margin: int = 3  # [cells] FMM fallback domain: the room dilated by this (doorways lie on the edge)
    smooth: bool = True  # shortcut segments where clearance allows
    max_route_tries: int = 8  # [1] (exit, entry) pairs tried, cheapest first
    push_out: bool = True  # nudge grazing rollouts off obstacles before falling back
    visibility_meet: bool = True  # the halves meet as soon as they see each other (a free straight segment)
    visibility_every: int = 4  # [1] rollout steps between visibility checks
    door_snap: float = 0.5  # [m] an entry point where the robot does not fit moves to the nearest safe cell within this
    # Rollouts enter a room at an anchor: the point of the room nearest to the entry point with
    # this much clearance beyond the robot radius, joined to the entry point by a straight stub.
    # An entry point lies in the doorway, at the edge of the network's training domain, where
    # the learnt gradient is least reliable: rollouts from the entry points themselves often
    # never meet.
    anchor_clearance: float = 0.25  # [m]
    anchor_reach: float = 1.5  # [m] farthest an anchor joined by a straight stub may lie from its entry point
    # Where a wall corner blocks the straight stub (an entry point snapped into the corridor
    # beside a narrow doorway), the anchor is the nearest one by grid path, up to this long.
    # Without it the rollout would start outside the network's domain and fall back to FMM.
    anchor_path_reach: float = 2.5  # [m] 0: straight stubs only
    # An entry point that already has the clearance would be its own anchor, on the domain's
    # edge, where rollouts in large halls stall; a little inside the room they do not.
    anchor_depth: float = 0.3  # [m] least distance of an anchor from the room's edge
    # A room is entered at an entry point only where a cell of the room that the robot fits on
    # is connected to it through such cells inside the square of this half-side around it
    # (connectivity in a window, not a path length). Segmentation can leave a room a strip
    # along a wall too thin for the robot, touching the next room over its whole length: the
    # "doorway" there leads nowhere, and a rollout from it runs into the wall.
    entry_reach: float = 1.0  # [m] 0: every entry point enters both of its rooms

    def rollout_config(self) -> RolloutConfig:
        return RolloutConfig(step=self.rollout_step, max_steps=self.max_steps, meet_distance=self.meet_distance)


@dataclass(frozen=True, eq=False)
class Segment:
    points: npt.NDArray[np.float64]  # [m] (N, 2)
    room: int
    neural: bool  # False: planned on the grid (no network, or the rollout failed the check)
    fallback: bool  # a neural rollout failed the check and FMM replaced it
    cost: float = 0.0  # [m at unit speed] predicted time (neural) or length (grid), for edges
    # [m at unit speed] the network's predicted arrival time along the segment (its rollout's
    # time plus the stubs' lengths); NaN for a grid segment.
    time: float = math.nan

    @property
    def travel_cost(self) -> float:
        """[m at unit speed] the network's prediction where there is one, else the length."""
        return self.time if self.neural and math.isfinite(self.time) else polyline_length(self.points)


@dataclass(frozen=True, eq=False)
class HierarchicalPlan:
    points: npt.NDArray[np.float64]
    segments: tuple[Segment, ...]
    room_sequence: tuple[int, ...]
    cost: float  # [m at unit speed] graph cost of the route

    @property
    def fallback_segments(self) -> tuple[int, ...]:
        return tuple(i for i, s in enumerate(self.segments) if s.fallback)

    @property
    def grid_timed_segments(self) -> tuple[int, ...]:
        """Segments whose share of :attr:`travel_cost` is their length (no network's time)."""
        return tuple(i for i, s in enumerate(self.segments) if not (s.neural and math.isfinite(s.time)))

    @property
    def travel_cost(self) -> float:
        """[m at unit speed] the route's predicted arrival time: the networks' predictions of
        the neural segments plus the length of the grid segments."""
        return float(sum(s.travel_cost for s in self.segments))

    @property
    def planner(self) -> str:
        neural = any(s.neural for s in self.segments)
        grid = any(not s.neural for s in self.segments)
        return "mntf+fmm" if neural and grid else ("mntf" if neural else "fmm")


@dataclass(frozen=True, eq=False)
class Roadmap:
    grid: GridMap
    cmap: ClearanceMap  # at the default robot radius: precomputed segments were checked with it
    layout: RoomLayout
    options: RoadmapOptions
    bank: FieldBank | None
    bank_index: dict[int, int]  # subnetwork id -> index in the bank
    room_doors: dict[int, tuple[int, ...]]  # room -> indices into layout.doors
    door_index: dict[int, int]  # door id -> index
    dist: npt.NDArray[np.float64]  # (D, D) all-pairs entry-to-entry cost
    pred: npt.NDArray[np.int32]  # (D, D) Dijkstra predecessors
    edge: dict[tuple[int, int], Segment] = field(default_factory=dict)  # (i, j) door indices, i < j
    # Fallback domains by room, built on first use. Filled from planning threads; a race only
    # computes the same read-only mask twice.
    domains: dict[int, Window] = field(default_factory=dict)
    boxes: RoomBoxes | None = None  # of ``layout.labels``
    anchors: dict[tuple[int, int], npt.NDArray[np.float64]] = field(default_factory=dict)  # (door, room) -> [m]
    # (door, room) -> [m] (N, 2) polyline from the entry point to its anchor, for every anchor.
    stubs: dict[tuple[int, int], npt.NDArray[np.float64]] = field(default_factory=dict)

    @property
    def subnetworks(self) -> int:
        return len(self.bank_index)

    def room_at(self, x: float, y: float) -> int:
        """The room of the cell at (x, y) [m], else of the nearest labelled cell within
        ``snap_distance`` (searched around the point: a whole-map nearest-label transform
        would hold three map-sized arrays for the few points that need it), else 0."""
        labels = self.layout.labels
        r, c = (int(v) for v in self.grid.world_to_cell(x, y))
        rid = int(labels[r, c])
        if rid:
            return rid
        lim = self.options.snap_distance / self.grid.resolution  # [cells]
        reach = int(math.floor(lim + 1e-9))
        r0, c0 = max(r - reach, 0), max(c - reach, 0)
        win = labels[r0 : r + reach + 1, c0 : c + reach + 1]
        rr, cc = np.nonzero(win)
        if not len(rr):
            return 0
        d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
        k = int(np.argmin(d2))
        if d2[k] > lim * lim + 1e-9:
            return 0
        return int(win[rr[k], cc[k]])

    def inner(self, door: int, room: int) -> npt.NDArray[np.float64]:
        """[m] where rollouts in ``room`` start or end for entry point ``door``."""
        a = self.anchors.get((door, room))
        return a if a is not None else _door_xy(self, door)

    def stub(self, door: int, room: int) -> npt.NDArray[np.float64]:
        """[m] (N, 2) from entry point ``door`` to :meth:`inner` (one point: no anchor)."""
        s = self.stubs.get((door, room))
        return s if s is not None else _door_xy(self, door)[None]

    def net_of(self, room: int) -> int:
        """Index in the bank of the room's trained network, or -1."""
        return self.bank_index.get(self.layout.room_subnet.get(room, -1), -1)

    def room_domain(self, room: int) -> Window:
        """FMM fallback domain: the room dilated by ``room_margin`` cells plus a disc around each
        of its entry points (which lie on the room's edge, or off it after snapping), over the
        box holding them."""
        cached = self.domains.get(room)
        if cached is not None:
            return cached
        g = self.grid
        k = self.options.room_margin
        rad = int(math.ceil(self.options.door_snap / g.resolution)) + k
        boxes = self.boxes if self.boxes is not None else RoomBoxes(self.layout.labels)
        rb = boxes.box(room)
        spans = [] if rb is None else [(rb[0] - k, rb[1] + k, rb[2] - k, rb[3] + k)]
        centres = []
        for i in self.room_doors.get(room, ()):
            d = self.layout.doors[i]
            r, c = (int(v) for v in g.world_to_cell(d.x, d.y))
            centres.append((r, c))
            spans.append((r - rad, r + rad + 1, c - rad, c + rad + 1))
        if not spans:
            w = Window(0, 0, np.zeros((0, 0), dtype=bool))
        else:
            r0 = max(min(b[0] for b in spans), 0)
            r1 = min(max(b[1] for b in spans), g.rows)
            c0 = max(min(b[2] for b in spans), 0)
            c1 = min(max(b[3] for b in spans), g.cols)
            m = np.zeros((max(r1 - r0, 0), max(c1 - c0, 0)), dtype=bool)
            if rb is not None and m.size:
                m[:] = self.layout.labels[r0:r1, c0:c1] == room
                if k > 0:
                    # A 3 x 3 square k times is one (2k + 1) square: OpenCV dilates a room's
                    # box several times faster than scipy's iterations, and a live rebuild
                    # finds every room's domain (outside the box counts as not in the room).
                    kernel = np.ones((2 * k + 1, 2 * k + 1), dtype=np.uint8)
                    m = cv2.dilate(m.view(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0).view(bool)
            for r, c in centres:  # each disc on its own box, not the room's
                a0, a1, b0, b1 = max(r - rad, r0), min(r + rad + 1, r1), max(c - rad, c0), min(c + rad + 1, c1)
                if a0 < a1 and b0 < b1:
                    yy, xx = np.ogrid[a0:a1, b0:b1]
                    m[a0 - r0 : a1 - r0, b0 - c0 : b1 - c0] |= (yy - r) ** 2 + (xx - c) ** 2 <= rad * rad
            m.setflags(write=False)
            w = Window(r0, c0, m)
        self.domains[room] = w
        return w


class RoomBoxes:
    """Every room's box of cells on one label array, found in one pass over it (a building of
    700 rooms would otherwise scan its whole map once per room)."""

    def __init__(self, labels: RoomIds) -> None:
        self._boxes: dict[int, tuple[int, int, int, int]] = {}
        top = int(labels.max()) if labels.size else 0
        if top <= 0:
            return
        # Unsigned ids have no negatives to clear: no map-sized copy then.
        pos = labels if labels.dtype.kind == "u" else np.where(labels > 0, labels, 0)
        if top <= 4 * labels.size:
            ids: npt.NDArray[np.int64] = np.arange(1, top + 1)
            objs = ndimage.find_objects(pos)
        else:  # sparse ids: number them densely first
            ids, inverse = np.unique(pos, return_inverse=True)
            objs = ndimage.find_objects(inverse.reshape(labels.shape) + (0 if ids[0] == 0 else 1))
            ids = ids[1:] if ids[0] == 0 else ids
        for rid, sl in zip(ids, objs, strict=False):
            if sl is not None:
                self._boxes[int(rid)] = (sl[0].start, sl[0].stop, sl[1].start, sl[1].stop)

    def box(self, room: int) -> tuple[int, int, int, int] | None:
        """(r0, r1, c0, c1) cells of ``room`` (end exclusive), None when it has none."""
        return self._boxes.get(room)

    def present(self, rooms: tuple[int, ...]) -> tuple[int, ...]:
        return tuple(r for r in rooms if r in self._boxes)

    def union(self, rooms: tuple[int, ...]) -> tuple[int, int, int, int] | None:
        got = [self._boxes[r] for r in rooms if r in self._boxes]
        if not got:
            return None
        return (min(b[0] for b in got), max(b[1] for b in got), min(b[2] for b in got), max(b[3] for b in got))


@dataclass(eq=False)
class SegmentStore:
    """Segments of earlier roadmap builds, each under a 16-byte digest of what it depends on.

    ``grid``: FMM segments (None: no path) by the room's fallback domain and the safe cells in
    it, placed in the map frame, and the two ends [m]. ``pairs``: the outcome of an
    entry-to-entry pair in a room with a network (neural, or the FMM segment that replaced a
    failed rollout, or None), by the same room digest, the network's key, the two stubs and
    the roadmap options. ``stubs``: each (entry point, room) stub by the cells it is found
    from (:func:`_stubs`). A build leaves only what it used (:func:`build_roadmap`)."""

    grid: dict[bytes, npt.NDArray[np.float64] | None] = field(default_factory=dict)
    pairs: dict[bytes, Segment | None] = field(default_factory=dict)
    # Stubs (None: no anchor) by what they depend on: the cells around the entry point.
    stubs: dict[bytes, npt.NDArray[np.float64] | None] = field(default_factory=dict)
    # The points of each kept segment that passed the check on the safe cells of the last
    # build (``checked``: that safe mask and the world-anchored index of its cell (0, 0)) and
    # their boxes [m] (x0, y0, x1, y1): the next build checks again only those near a cell no
    # longer safe, or whose points are not the ones checked.
    valid: dict[bytes, npt.NDArray[np.float64]] = field(default_factory=dict)
    boxes: dict[bytes, tuple[float, float, float, float]] = field(default_factory=dict)
    checked: tuple[npt.NDArray[np.bool_], tuple[int, int]] | None = None

    def __len__(self) -> int:
        return len(self.grid) + len(self.pairs)


def build_roadmap(
    grid: GridMap,
    cmap: ClearanceMap,
    layout: RoomLayout,
    fields: list[SubnetField],
    options: RoadmapOptions,
    store: SegmentStore | None = None,
    boxes: RoomBoxes | None = None,
) -> Roadmap:
    """Precompute entry-to-entry segments in every room and the all-pairs route costs.

    ``boxes``: ``RoomBoxes(layout.labels)`` when the caller holds it already (a pass over a
    map-sized array that a live planner makes once per layout, not once per build).

    ``store``: segments of earlier builds (:class:`SegmentStore`); those whose inputs are
    unchanged and that pass the check on this map are reused, the rest computed and added,
    and the store is left holding only what this build used. While exploring, most rooms wait
    for a network and are crossed on the grid, and most networks did not change since the last
    build: a rebuild for a room found elsewhere then rolls out and marches only that room."""
    if layout.labels.shape != grid.data.shape:
        raise ValueError(f"room labels {layout.labels.shape} do not match the map {grid.data.shape}")
    layout = _snap_doors(grid, cmap, layout, options.door_snap)
    bank = FieldBank([f.cache for f in fields]) if fields else None
    bank_index = {f.id: i for i, f in enumerate(fields)}
    door_index = {d.id: i for i, d in enumerate(layout.doors)}
    room_doors = _entries(grid, cmap, layout, options.entry_reach)
    rm = Roadmap(
        grid=grid,
        cmap=cmap,
        layout=layout,
        options=options,
        boxes=boxes if boxes is not None else RoomBoxes(layout.labels),
        bank=bank,
        bank_index=bank_index,
        room_doors={k: tuple(v) for k, v in room_doors.items()},
        door_index=door_index,
        dist=np.zeros((0, 0)),
        pred=np.zeros((0, 0), dtype=np.int32),
    )
    reuse = _Reuse(rm, cmap, store) if store is not None else None
    stubs = _stubs(grid, cmap, layout, room_doors, options, reuse)
    rm = replace(rm, stubs=stubs, anchors={k: v[-1] for k, v in stubs.items()})
    # Entry-to-entry segments: all neural pairs in one batch, then checks and fallbacks.
    pairs: list[tuple[int, int, int]] = []  # (room, i, j)
    for room, idx in sorted(rm.room_doors.items()):
        for ia in range(len(idx)):
            for ib in range(ia + 1, len(idx)):
                pairs.append((room, idx[ia], idx[ib]))
    net_keys = {i: f.key for i, f in enumerate(fields) if f.key}
    done: dict[int, Segment | None] = {}
    keys: dict[int, bytes] = {}
    if reuse is not None:
        for k, (room, i, j) in enumerate(pairs):
            nk = net_keys.get(rm.net_of(room))
            if nk is None:
                continue  # no network: its grid segment is kept by the grid store
            keys[k] = key = reuse.pair_key(room, nk, rm.stub(i, room), rm.stub(j, room)[::-1])
            found, seg = reuse.pair(key)
            if found and (seg is None or reuse.joins(key, seg.points, rm.stub(i, room)[0], rm.stub(j, room)[0])):
                done[k] = None if seg is None else replace(seg, room=room)
    todo = [k for k in range(len(pairs)) if k not in done]
    wanted = [(room, rm.inner(i, room), rm.inner(j, room)) for room, i, j in (pairs[k] for k in todo)]
    rolled = _rollouts(rm, cmap, wanted)
    for n, k in enumerate(todo):
        room, i, j = pairs[k]
        seg, _ = _segment(rm, cmap, room, rm.stub(i, room), rm.stub(j, room)[::-1], rolled.get(n), reuse)
        done[k] = seg
        if reuse is not None and k in keys:
            reuse.put_pair(keys[k], seg)
    if reuse is not None:
        reuse.finish()
    n_doors = len(layout.doors)
    best: dict[tuple[int, int], tuple[float, Segment]] = {}
    for k, (_room, i, j) in enumerate(pairs):
        seg = done[k]
        if seg is None:
            continue
        if (i, j) not in best or seg.cost < best[(i, j)][0]:
            best[(i, j)] = (seg.cost, seg)
    rows = [k[0] for k in best] + [k[1] for k in best]
    cols = [k[1] for k in best] + [k[0] for k in best]
    vals = [max(v[0], 1e-6) for v in best.values()] * 2
    graph = csr_matrix((vals, (rows, cols)), shape=(n_doors, n_doors))
    if n_doors:
        dist, pred = dijkstra(graph, directed=False, return_predecessors=True)
    else:
        dist, pred = np.zeros((0, 0)), np.zeros((0, 0), dtype=np.int32)
    return replace(
        rm, dist=np.asarray(dist), pred=np.asarray(pred, dtype=np.int32), edge={k: v[1] for k, v in best.items()}
    )


def _entries(grid: GridMap, cmap: ClearanceMap, layout: RoomLayout, reach_m: float) -> dict[int, list[int]]:
    """room -> indices of the entry points it is entered at (see ``RoadmapOptions.entry_reach``).

    An entry point where the robot does not fit keeps both rooms: nothing better is known there."""
    out: dict[int, list[int]] = {}
    reach = int(math.ceil(reach_m / grid.resolution))
    for i, d in enumerate(layout.doors):
        r, c = (int(v) for v in grid.world_to_cell(d.x, d.y))
        near: set[int] | None = None  # rooms of the safe cells connected to the entry point
        if reach > 0 and grid.in_bounds(r, c) and cmap.safe[r, c]:
            r0, r1 = max(r - reach, 0), min(r + reach + 1, grid.rows)
            c0, c1 = max(c - reach, 0), min(c + reach + 1, grid.cols)
            comp, _ = ndimage.label(cmap.safe[r0:r1, c0:c1], structure=_SQUARE)
            near = {int(v) for v in np.unique(layout.labels[r0:r1, c0:c1][comp == comp[r - r0, c - c0]])}
        for room in d.rooms:
            if near is None or room in near:
                out.setdefault(room, []).append(i)
    return out


def _stubs(
    grid: GridMap,
    cmap: ClearanceMap,
    layout: RoomLayout,
    room_doors: dict[int, list[int]],
    options: RoadmapOptions,
    reuse: _Reuse | None = None,
) -> dict[tuple[int, int], npt.NDArray[np.float64]]:
    """Stub of every (entry point, room) that has an anchor (see ``RoadmapOptions.anchor_clearance``):
    straight to the nearest anchor cell when that is safe, else the grid path to the anchor
    cell nearest along safe cells. Everything a stub is found from lies in the box of
    ``anchor_path_reach`` around its entry point (the room's cells, the safe cells, the cells
    clear enough for an anchor), so ``reuse`` keeps stubs by those cells: a new map leaves
    most entry points' surroundings as they were."""
    out: dict[tuple[int, int], npt.NDArray[np.float64]] = {}
    res = grid.resolution
    need = cmap.threshold(cmap.robot_radius + options.anchor_clearance)  # on the centre-to-centre EDT
    reach = int(math.ceil(max(options.anchor_reach, options.anchor_path_reach) / res))
    for room, idx in room_doors.items():
        for i in idx:
            d = layout.doors[i]
            door = np.array([d.x, d.y], dtype=np.float64)
            r, c = (int(v) for v in grid.world_to_cell(d.x, d.y))
            r0, r1 = max(r - reach, 0), min(r + reach + 1, grid.rows)
            c0, c1 = max(c - reach, 0), min(c + reach + 1, grid.cols)
            if r0 >= r1 or c0 >= c1:
                continue
            inside = layout.labels[r0:r1, c0:c1] == room
            clear = cmap.edt[r0:r1, c0:c1] >= need
            key = b""
            if reuse is not None:
                key = reuse.stub_key(door, (r0, c0), inside, clear, cmap.safe[r0:r1, c0:c1])
                found, kept = reuse.stub(key)
                if found:
                    if kept is not None:
                        out[(i, room)] = kept
                    continue
            stub = _stub(grid, cmap, options, door, (r, c), (r0, r1, c0, c1), inside, inside & clear)
            if reuse is not None:
                reuse.put_stub(key, stub)
            if stub is not None:
                out[(i, room)] = stub
    return out


def _stub(
    grid: GridMap,
    cmap: ClearanceMap,
    options: RoadmapOptions,
    door: npt.NDArray[np.float64],
    cell: tuple[int, int],
    box: tuple[int, int, int, int],
    inside: npt.NDArray[np.bool_],
    ok: npt.NDArray[np.bool_],
) -> npt.NDArray[np.float64] | None:
    """One stub of :func:`_stubs` (None: no anchor): ``ok`` marks the box's cells clear enough
    for an anchor in the room (``inside``)."""
    res = grid.resolution
    r, c = cell
    r0, r1, c0, c1 = box
    if options.anchor_depth > 0.0:
        ok = ok & (obstacle_distance(inside) * res >= options.anchor_depth)
    rr, cc = np.nonzero(ok)
    if not len(rr):
        return None
    d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
    k = int(np.argmin(d2))
    x, y = grid.cell_to_world(rr[k] + r0, cc[k] + c0)
    p = np.array([float(x), float(y)])
    if math.hypot(*(p - door)) <= options.anchor_reach and bool(segments_safe(cmap, door[None], p[None])[0]):
        return np.vstack([door, p])
    if options.anchor_path_reach <= 0.0 or not grid.in_bounds(r, c) or not cmap.safe[r, c]:
        return None
    try:
        fld = geodesic_field(cmap, (r, c), Window(r0, c0, np.ones((r1 - r0, c1 - c0), dtype=bool)))
    except NoValidPath:
        return None
    geo = fld.at(rr + r0, cc + c0)
    k = int(np.argmin(geo))
    if not geo[k] <= options.anchor_path_reach:
        return None
    cells = extract_path(cmap, fld, (int(rr[k] + r0), int(cc[k] + c0)))[::-1]
    xs, ys = grid.cell_to_world(cells[:, 0], cells[:, 1])
    pts = np.column_stack([xs, ys]).astype(np.float64)
    pts[0] = door
    if not path_is_safe(cmap, pts):
        return None
    return shortcut(cmap, pts) if options.smooth else pts


def _with_stubs(
    head: npt.NDArray[np.float64], path: npt.NDArray[np.float64], tail: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """``path`` (from ``head``'s last point to ``tail``'s first) with the stubs before and after."""
    parts = [head[:-1], path, tail[1:]]
    if not np.allclose(path[0], head[-1]):
        parts[0] = head
    if not np.allclose(path[-1], tail[0]):
        parts[2] = tail
    return np.vstack(parts)


def _snap_doors(grid: GridMap, cmap: ClearanceMap, layout: RoomLayout, limit: float) -> RoomLayout:
    """Entry points the robot cannot stand on (a contact's centre near a door frame) move to
    the nearest cell where it fits (centre to centre; the first in row-major order of equally
    near ones), if one lies within ``limit``. Searched in a box of ``limit`` around each such
    door: a whole-map distance transform for a few doors took a tenth of a live planner."""
    reach = int(math.floor(limit / grid.resolution + 1e-9))
    doors = list(layout.doors)
    moved = False
    for i, d in enumerate(layout.doors):
        r, c = (int(v) for v in grid.world_to_cell(d.x, d.y))
        if not grid.in_bounds(r, c) or cmap.safe[r, c]:
            continue
        r0, c0 = max(r - reach, 0), max(c - reach, 0)
        rr, cc = np.nonzero(cmap.safe[r0 : r + reach + 1, c0 : c + reach + 1])
        if len(rr) == 0:
            continue
        d2 = (rr + r0 - r) ** 2 + (cc + c0 - c) ** 2
        k = int(np.argmin(d2))  # np.nonzero is row-major: ties go to the first
        if math.sqrt(float(d2[k])) * grid.resolution <= limit:
            x, y = grid.cell_to_world(rr[k] + r0, cc[k] + c0)
            doors[i] = replace(doors[i], x=float(x), y=float(y))
            moved = True
    return replace(layout, doors=tuple(doors)) if moved else layout


_Rolled = tuple[npt.NDArray[np.float64], float, bool]  # path [m], predicted time [m at unit speed], met


def _rollouts(
    rm: Roadmap, cmap: ClearanceMap, wanted: list[tuple[int, npt.NDArray[np.float64], npt.NDArray[np.float64]]]
) -> dict[int, _Rolled]:
    """Roll out every (room, a, b) of ``wanted`` whose room has a network, in one batch:
    index -> (path, predicted time, met)."""
    neural = [k for k, w in enumerate(wanted) if rm.net_of(w[0]) >= 0]
    if not neural or rm.bank is None:
        return {}
    nets = np.array([rm.net_of(wanted[k][0]) for k in neural], dtype=np.int64)
    see = (lambda p, q: segments_safe(cmap, p, q)) if rm.options.visibility_meet else None
    ro = rm.bank.rollout(
        np.array([wanted[k][1] for k in neural]),
        np.array([wanted[k][2] for k in neural]),
        nets,
        rm.options.rollout_config(),
        see,
        rm.options.visibility_every,
    )
    return {k: (ro.paths[n], float(ro.times[n]), bool(ro.met[n])) for n, k in enumerate(neural)}


def _segment(
    rm: Roadmap,
    cmap: ClearanceMap,
    room: int,
    head: npt.NDArray[np.float64],
    tail: npt.NDArray[np.float64],
    rolled: _Rolled | None,
    reuse: _Reuse | None = None,
) -> tuple[Segment | None, float]:
    """A checked segment from ``head[0]`` to ``tail[-1]`` inside ``room`` and its cost [m at
    unit speed]; ``rolled`` is the rollout from ``head[-1]`` to ``tail[0]`` (their anchors).

    The one rule of every segment: a rollout that met, joined to its stubs, that passes the
    check (after nudging it off obstacles) is neural; otherwise FMM inside the room, marked a
    fallback when there was a rollout."""
    a, b = head[0], tail[-1]
    if rolled is not None:
        path, t, met = rolled
        if met:
            path = path.copy()
            path[0], path[-1] = head[-1], tail[0]
            pts = _finish(rm, cmap, _with_stubs(head, path, tail), a, b)
            if pts is not None:
                stubs = polyline_length(head) + polyline_length(tail)
                # As a graph weight the prediction is floored at the path's length (no route
                # is shorter in time than in length at unit speed); as the travel time it is
                # the network's own.
                cost = max(t + stubs, polyline_length(pts))
                return Segment(pts, room, neural=True, fallback=False, cost=cost, time=t + stubs), cost
    pts_g = _grid_segment(rm, cmap, room, a, b) if reuse is None else reuse.segment(room, a, b)
    if pts_g is None:
        return None, math.inf
    cost = polyline_length(pts_g)
    return Segment(pts_g, room, neural=False, fallback=rolled is not None, cost=cost), cost


def _finish(
    rm: Roadmap,
    cmap: ClearanceMap,
    path: npt.NDArray[np.float64],
    a: npt.NDArray[np.float64],
    b: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64] | None:
    """A rolled-out path with its exact ends, nudged off obstacles it grazes (``push_out``)
    and smoothed; None when it still fails the check."""
    pts = path.copy()
    pts[0], pts[-1] = a, b
    if not path_is_safe(cmap, pts):
        if not rm.options.push_out:
            return None
        pts = push_out(cmap, pts)
        if not path_is_safe(cmap, pts):
            return None
    if rm.options.smooth:
        pts = shortcut(cmap, pts)
    return pts


def _grid_segment(
    rm: Roadmap, cmap: ClearanceMap, room: int, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64] | None:
    try:
        return plan_fmm(
            cmap, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])), rm.room_domain(room), rm.options.smooth
        ).points
    except NoValidPath:
        return None


def _kept_paths(store: SegmentStore) -> list[tuple[bytes, npt.NDArray[np.float64]]]:
    """(key, points) of every kept segment of ``store`` (grid and pair segments, not the Nones)."""
    kept = [(k, v) for k, v in store.grid.items() if v is not None]
    kept += [(k, v.points) for k, v in store.pairs.items() if v is not None]
    return kept


def _box(pts: npt.NDArray[np.float64]) -> tuple[float, float, float, float]:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def _still_valid(
    store: SegmentStore, cmap: ClearanceMap, kept: list[tuple[bytes, npt.NDArray[np.float64]]]
) -> set[bytes]:
    """The keys of ``kept`` whose points passed the check on the last build's map and need
    no check on this one: no cell within a cell of their box was safe then and is not now.
    Empty when the last map is not known or does not lie inside this one (nothing assumed)."""
    if store.checked is None:
        return set()
    old_safe, (ar, ac) = store.checked
    g = cmap.grid
    nr, nc = anchor_offset(g)
    r, c = ar - nr, ac - nc  # the old map's cell (0, 0) in this one
    h, w = old_safe.shape
    if r < 0 or c < 0 or r + h > g.rows or c + w > g.cols:
        return set()
    valid = [k for k, v in kept if store.valid.get(k) is v and k in store.boxes]
    lost = old_safe & ~cmap.safe[r : r + h, c : c + w]
    rows = np.flatnonzero(lost.any(axis=1))
    if not len(rows) or not valid:
        return set(valid)
    cols = np.flatnonzero(lost.any(axis=0))
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    # Lost cells per box of cells, by an integral image over the lost cells' own box.
    area = np.zeros((r1 - r0 + 1, c1 - c0 + 1), np.int64)
    area[1:, 1:] = lost[r0:r1, c0:c1].cumsum(axis=0).cumsum(axis=1)
    b = np.array([store.boxes[k] for k in valid])
    br0, bc0 = g.world_to_cell(b[:, 0], b[:, 1])
    br1, bc1 = g.world_to_cell(b[:, 2], b[:, 3])
    # In the old map's cells, one cell wider (a point near a cell's edge), clipped to the box.
    q0 = np.clip(np.asarray(br0) - r - 1 - r0, 0, r1 - r0)
    q1 = np.clip(np.asarray(br1) - r + 2 - r0, 0, r1 - r0)
    p0 = np.clip(np.asarray(bc0) - c - 1 - c0, 0, c1 - c0)
    p1 = np.clip(np.asarray(bc1) - c + 2 - c0, 0, c1 - c0)
    hits = area[q1, p1] - area[q0, p1] - area[q1, p0] + area[q0, p0]
    return {k for k, n in zip(valid, hits.tolist(), strict=True) if n == 0}


def _ends_at(pts: npt.NDArray[np.float64], a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> bool:
    """The polyline runs from a to b [m] (within a micrometre)."""
    if len(pts) < 1:
        return False
    h, t = pts[0], pts[-1]
    return bool(
        abs(h[0] - a[0]) <= 1e-6 and abs(h[1] - a[1]) <= 1e-6 and abs(t[0] - b[0]) <= 1e-6 and abs(t[1] - b[1]) <= 1e-6
    )


_FIELD_CELLS = 10_000_000  # cells of the fields one build keeps for a room (16 bytes each with their descents)


class _Reuse:
    """One build's view of the :class:`SegmentStore` kept across builds (``build_roadmap``)."""

    def __init__(self, rm: Roadmap, cmap: ClearanceMap, store: SegmentStore) -> None:
        self._rm, self._cmap, self._store = rm, cmap, store
        self._rooms: dict[int, bytes] = {}
        self._used_grid: set[bytes] = set()
        self._used_pairs: set[bytes] = set()
        self._used_stubs: set[bytes] = set()
        # Kept segments on safe cells of this map (key -> the points checked): those the last
        # build left checked and that no lost safe cell comes near, the rest checked in one
        # pass (one call per segment took a third of a live rebuild on a large building).
        kept = _kept_paths(store)
        still = _still_valid(store, cmap, kept)
        todo = [(k, v) for k, v in kept if k not in still]
        safe = paths_safe(cmap, [v for _, v in todo])
        passed = {k for (k, _), ok in zip(todo, safe.tolist(), strict=True) if ok}
        self._safe = {k: v for k, v in kept if k in still or k in passed}
        self._field_room = 0
        # goal cell -> its field and descent (None: unreachable)
        self._fields: dict[tuple[int, ...], tuple[GeodesicField, npt.NDArray[np.int64]] | None] = {}
        self._options = hashlib.blake2b(repr(rm.options).encode(), digest_size=16).digest()

    def _room_key(self, room: int) -> bytes:
        """The room's fallback domain and its safe cells, placed in the map frame."""
        key = self._rooms.get(room)
        if key is None:
            w = self._rm.room_domain(room).clipped(self._cmap.safe.shape)
            allowed = w.mask & self._cmap.safe[w.box]
            g = self._rm.grid
            rows, cols = np.flatnonzero(allowed.any(axis=1)), np.flatnonzero(allowed.any(axis=0))
            h = hashlib.blake2b(digest_size=16)
            h.update(np.array([g.resolution, self._cmap.robot_radius], np.float64).tobytes())
            if len(rows):
                box = allowed[int(rows[0]) : int(rows[-1]) + 1, int(cols[0]) : int(cols[-1]) + 1]
                r0, c0 = w.r0 + int(rows[0]), w.c0 + int(cols[0])
                # Rounded: a grown map's origin moves by whole cells, give or take the last bit.
                x0, y0 = g.cell_to_world(r0, c0)
                h.update(np.round(np.array([x0, y0, *box.shape], np.float64), 6).tobytes())
                h.update(np.packbits(box).tobytes())
            key = self._rooms[room] = h.digest()
        return key

    @staticmethod
    def _digest(*parts: bytes) -> bytes:
        h = hashlib.blake2b(digest_size=16)
        for p in parts:
            h.update(len(p).to_bytes(8, "little"))
            h.update(p)
        return h.digest()

    def pair_key(self, room: int, net: bytes, head: npt.NDArray[np.float64], tail: npt.NDArray[np.float64]) -> bytes:
        return self._digest(
            b"pair", self._room_key(room), net, self._options, np.round(head, 6).tobytes(), np.round(tail, 6).tobytes()
        )

    def pair(self, key: bytes) -> tuple[bool, Segment | None]:
        """(found, segment) for a pair key."""
        self._used_pairs.add(key)
        if key in self._store.pairs:
            return True, self._store.pairs[key]
        return False, None

    def put_pair(self, key: bytes, seg: Segment | None) -> None:
        self._used_pairs.add(key)
        self._store.pairs[key] = seg

    def joins(
        self, key: bytes, pts: npt.NDArray[np.float64], a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
    ) -> bool:
        """The kept segment under ``key`` may stand in for a -> b [m]: it runs from a to b and
        passes the check on this map (a store can come from a file)."""
        return self._safe.get(key) is pts and _ends_at(pts, a, b)

    def stub_key(
        self,
        door: npt.NDArray[np.float64],
        corner: tuple[int, int],
        inside: npt.NDArray[np.bool_],
        clear: npt.NDArray[np.bool_],
        safe: npt.NDArray[np.bool_],
    ) -> bytes:
        """What a stub is found from (:func:`_stubs`): the entry point [m], the box's corner
        placed in the map frame, and the room's, the clear and the safe cells in the box."""
        g = self._rm.grid
        x0, y0 = g.cell_to_world(*corner)
        head = np.round(np.array([g.resolution, self._cmap.robot_radius, x0, y0, *inside.shape, *door]), 6)
        return self._digest(
            b"stub",
            self._options,
            head.tobytes(),
            np.packbits(inside).tobytes(),
            np.packbits(clear).tobytes(),
            np.packbits(safe).tobytes(),
        )

    def stub(self, key: bytes) -> tuple[bool, npt.NDArray[np.float64] | None]:
        """(found, stub) for a stub key."""
        self._used_stubs.add(key)
        if key in self._store.stubs:
            return True, self._store.stubs[key]
        return False, None

    def put_stub(self, key: bytes, stub: npt.NDArray[np.float64] | None) -> None:
        self._used_stubs.add(key)
        self._store.stubs[key] = stub

    def segment(
        self, room: int, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64] | None:
        key = self._digest(b"grid", self._room_key(room), np.round(a, 6).tobytes(), np.round(b, 6).tobytes())
        self._used_grid.add(key)
        if key in self._store.grid:
            pts = self._store.grid[key]
            # Smoothing may cut across cells outside the domain: checked again on this map.
            if pts is None or self.joins(key, pts, a, b):
                return pts
        pts = self._grid_segment(room, a, b)
        self._store.grid[key] = pts
        return pts

    def _grid_segment(
        self, room: int, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
    ) -> npt.NDArray[np.float64] | None:
        """``_grid_segment`` with the room's fields kept by goal cell: a build asks for every
        pair of a room's entries in turn, so a room of n entries needs n - 1 fields, not
        n (n - 1) / 2 (a corridor of 30 doorways: 29 instead of 435). Kept for one room at a
        time and at most ``_FIELD_CELLS`` cells, so a large room cannot hold many maps' worth."""
        if room != self._field_room:
            self._fields.clear()
            self._field_room = room
        goal = tuple(int(v) for v in self._cmap.grid.world_to_cell(float(b[0]), float(b[1])))
        if goal in self._fields:
            kept = self._fields[goal]
        else:
            try:
                fld = geodesic_field(self._cmap, (goal[0], goal[1]), self._rm.room_domain(room))
                kept = (fld, descent(fld))
            except NoValidPath:
                kept = None
            if sum(f[0].distance.size for f in self._fields.values() if f is not None) > _FIELD_CELLS:
                self._fields.clear()
            self._fields[goal] = kept
        if kept is None:
            return None
        try:
            return path_on_field(
                self._cmap,
                kept[0],
                (float(a[0]), float(a[1])),
                (float(b[0]), float(b[1])),
                self._rm.options.smooth,
                kept[1],
            ).points
        except NoValidPath:
            return None

    def finish(self) -> None:
        """Keep only what this build used."""
        for gk in [k for k in self._store.grid if k not in self._used_grid]:
            del self._store.grid[gk]
        for pk in [k for k in self._store.pairs if k not in self._used_pairs]:
            del self._store.pairs[pk]
        for sk in [k for k in self._store.stubs if k not in self._used_stubs]:
            del self._store.stubs[sk]
        # What this build computed is checked once here, so that the next build knows every
        # kept segment's standing on this map.
        st = self._store
        kept = _kept_paths(st)
        new = [(k, v) for k, v in kept if self._safe.get(k) is not v]
        ok = paths_safe(self._cmap, [v for _, v in new])
        passed = {k for (k, _), good in zip(new, ok.tolist(), strict=True) if good}
        last, boxes = st.valid, st.boxes
        st.valid = {k: v for k, v in kept if self._safe.get(k) is v or k in passed}
        # A box stays with the points it was taken of.
        st.boxes = {k: boxes[k] if last.get(k) is v and k in boxes else _box(v) for k, v in st.valid.items()}
        st.checked = (self._cmap.safe, anchor_offset(self._cmap.grid))


def plan_hierarchical(
    rm: Roadmap, cmap: ClearanceMap, start: tuple[float, float], goal: tuple[float, float]
) -> HierarchicalPlan:
    """Plan start -> goal [m] (endpoints already validated). ``cmap`` may have another radius
    than the roadmap's; precomputed segments are then checked again with it."""
    rs, rg = rm.room_at(*start), rm.room_at(*goal)
    if not rs or not rg:
        which = "start" if not rs else "goal"
        raise NoRouteInGraph(f"the {which} lies in no room of the navigation graph")
    s = np.array(start, dtype=np.float64)
    g = np.array(goal, dtype=np.float64)
    if rs == rg:
        seg = _query_segments(rm, cmap, [(rs, s[None], g[None])])[0]
        if seg is not None:
            return HierarchicalPlan(seg.points, (seg,), (rs,), polyline_length(seg.points))
        # The room alone does not connect them (e.g. a narrow passage): try the graph route.
    ds = rm.room_doors.get(rs, ())
    dg = rm.room_doors.get(rg, ())
    if not ds or not dg:
        raise NoRouteInGraph(f"room {rs if not ds else rg} has no entry point in the navigation graph")
    cs = _connection_costs(rm, rs, s, ds)
    cg = _connection_costs(rm, rg, g, dg)
    total = cs[:, None] + rm.dist[np.ix_(ds, dg)] + cg[None, :]
    if not np.isfinite(total).any():
        raise NoRouteInGraph(f"rooms {rs} and {rg} are not connected in the navigation graph")
    # Cheapest (exit, entry) pair first; a pair whose first or last segment has no safe path
    # inside its room (the room is split for this robot, say) gives way to the next one.
    firsts: dict[int, Segment | None] = {}
    lasts: dict[int, Segment | None] = {}
    order = np.argsort(total, axis=None)
    for flat in order[: rm.options.max_route_tries]:
        cost = float(total.flat[flat])
        if not math.isfinite(cost):
            break
        i, j = ds[int(flat) // len(dg)], dg[int(flat) % len(dg)]
        if firsts.get(i, True) is None or lasts.get(j, True) is None:
            continue
        want = []
        if i not in firsts:
            want.append((rs, s[None], rm.stub(i, rs)[::-1]))
        if j not in lasts:
            want.append((rg, rm.stub(j, rg), g[None]))
        if want:
            got = _query_segments(rm, cmap, want)
            k = 0
            if i not in firsts:
                firsts[i] = got[k]
                k += 1
            if j not in lasts:
                lasts[j] = got[k]
        first, last = firsts[i], lasts[j]
        if first is None or last is None:
            continue
        middle = _middle(rm, cmap, i, j)
        if middle is None:
            continue
        segments = (first, *middle, last)
        points = np.vstack([segments[0].points] + [sg.points[1:] for sg in segments[1:]])
        rooms = [rs] + [sg.room for sg in middle] + [rg]
        seq = tuple(r for k, r in enumerate(rooms) if k == 0 or r != rooms[k - 1])
        return HierarchicalPlan(points, segments, seq, cost)
    raise NoValidPath(f"no safe path from room {rs} to room {rg} through their entry points")


def _door_xy(rm: Roadmap, i: int) -> npt.NDArray[np.float64]:
    d = rm.layout.doors[i]
    return np.array([d.x, d.y], dtype=np.float64)


def _middle(rm: Roadmap, cmap: ClearanceMap, i: int, j: int) -> list[Segment] | None:
    """The precomputed entry-to-entry segments of the route i -> j, checked on ``cmap``."""
    chain = [j]
    while chain[-1] != i:
        p = int(rm.pred[i, chain[-1]])
        if p < 0:
            return None
        chain.append(p)
    chain.reverse()
    out: list[Segment] = []
    for u, v in zip(chain[:-1], chain[1:], strict=True):
        seg = rm.edge[(min(u, v), max(u, v))]
        pts = seg.points if u < v else seg.points[::-1]
        if not path_is_safe(cmap, pts):
            # Another robot radius than the roadmap's, or the map changed under the segment.
            regrid = _grid_segment(rm, cmap, seg.room, _door_xy(rm, u), _door_xy(rm, v))
            if regrid is None:
                return None
            out.append(Segment(regrid, seg.room, neural=False, fallback=seg.neural, cost=polyline_length(regrid)))
        else:
            out.append(replace(seg, points=pts))
    return out


def _connection_costs(
    rm: Roadmap, room: int, p: npt.NDArray[np.float64], idx: tuple[int, ...]
) -> npt.NDArray[np.float64]:
    """[m at unit speed] from ``p`` to each entry point ``idx`` of its room: the network's
    prediction to the anchor plus the stub, or the straight-line distance where the room has
    no network yet."""
    doors = np.array([_door_xy(rm, i) for i in idx]).reshape(-1, 2)
    k = rm.net_of(room)
    if k < 0 or rm.bank is None:
        return np.asarray(np.hypot(*(doors - p).T), dtype=np.float64).reshape(-1)
    inner = np.array([rm.inner(i, room) for i in idx]).reshape(-1, 2)
    stubs = np.array([polyline_length(rm.stub(i, room)) for i in idx], dtype=np.float64)
    nets = np.full(len(idx), k, dtype=np.int64)
    t = rm.bank.predict_time(np.repeat(p[None], len(idx), axis=0), inner, nets)
    return np.asarray(t + stubs, dtype=np.float64).reshape(-1)


def _query_segments(
    rm: Roadmap, cmap: ClearanceMap, wanted: list[tuple[int, npt.NDArray[np.float64], npt.NDArray[np.float64]]]
) -> list[Segment | None]:
    """Roll out the query's own segments together; check each; FMM in the room where one fails.

    ``wanted``: (room, head, tail); the segment runs from ``head[0]`` to ``tail[-1]``, the
    rollout from ``head[-1]`` to ``tail[0]``: an entry point's stub to its anchor, or the
    query's own point alone."""
    rolled = _rollouts(rm, cmap, [(room, head[-1], tail[0]) for room, head, tail in wanted])
    return [_segment(rm, cmap, room, head, tail, rolled.get(k))[0] for k, (room, head, tail) in enumerate(wanted)]


def align_labels(labels: RoomIds, origin: tuple[float, float], resolution: float, grid: GridMap) -> RoomIds:
    """Room labels of another grid geometry (a map that has grown since) on ``grid``'s cells,
    in their own dtype.

    Both grids must share the resolution; the labels are shifted by the whole-cell offset of
    the origins and cropped or padded with 0. Labels placed as the grid already are returned
    as they are, not copied (a map-sized int32 array: 45 MB at 11,000 m^2).
    """
    if abs(resolution - grid.resolution) > 1e-6 * grid.resolution:
        raise ValueError(f"room labels at {resolution} m/cell cannot be aligned to a {grid.resolution} m/cell map")
    dr = int(round((origin[1] - grid.origin_y) / grid.resolution))
    dc = int(round((origin[0] - grid.origin_x) / grid.resolution))
    if dr == 0 and dc == 0 and labels.shape == grid.data.shape:
        return labels
    out = np.zeros(grid.data.shape, dtype=labels.dtype)
    h, w = labels.shape
    r0, c0 = max(dr, 0), max(dc, 0)
    r1, c1 = min(dr + h, grid.rows), min(dc + w, grid.cols)
    if r1 > r0 and c1 > c0:
        out[r0:r1, c0:c1] = labels[r0 - dr : r1 - dr, c0 - dc : c1 - dc]
    return out


def rooms_bbox(
    grid: GridMap, labels: RoomIds, rooms: tuple[int, ...], boxes: RoomBoxes | None = None
) -> tuple[float, float, float, float]:
    """[m] (xmin, ymin, xmax, ymax) of the cells of ``rooms``, plus one cell (``boxes``: of
    ``labels``, when the caller has them)."""
    b = (boxes if boxes is not None else RoomBoxes(labels)).union(rooms)
    if b is None:
        raise ValueError(f"rooms {rooms} have no cell on the map")
    r_min, r_max, c_min, c_max = b[0], b[1] - 1, b[2], b[3] - 1
    res = grid.resolution
    return (
        grid.origin_x + (c_min - 1) * res,
        grid.origin_y + (r_min - 1) * res,
        grid.origin_x + (c_max + 2) * res,
        grid.origin_y + (r_max + 2) * res,
    )


def roadmap_edges(rm: Roadmap, nominal_speed: float) -> list[dict[str, float | int | bool]]:
    """The roadmap's entry-to-entry edges as plain records (door ids, room, length [m],
    travel time [s] at ``nominal_speed``, whether a network predicted it)."""
    out: list[dict[str, float | int | bool]] = []
    for (i, j), seg in sorted(rm.edge.items()):
        out.append(
            {
                "a": rm.layout.doors[i].id,
                "b": rm.layout.doors[j].id,
                "room": seg.room,
                "length": round(polyline_length(seg.points), 4),
                "travel_time": round(seg.cost / nominal_speed, 4),
                "predicted": seg.neural,
            }
        )
    return out
