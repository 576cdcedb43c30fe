"""The planning front end shared by the service node, the CLI and the benchmark.

``Planner`` validates a request (finite coordinates, inside the map, not unknown, not within
the robot radius of an obstacle) and plans it: hierarchically with the mNTFields roadmap
(:mod:`mntf_planner.core.hierarchical`, paper Sec. IV.D) once one is set, else on the whole
grid with FMM (``fmm.plan_fmm_windowed``: the whole grid's shortest path, solved in a box
around start and goal when that provably suffices, else from the start, a field that serves
the next goals from that start too). The grid FMM is also the last resort when the graph
route fails its check (reported as planner "fmm", every segment fallen back). A map or roadmap
update replaces the immutable planning state in one reference assignment, so a request in
flight always sees one consistent map and model set.

While exploring, the map changes every second and a roadmap takes seconds to build, so the
planning state holds two maps: the latest one (``set_map``), on which every request is
validated and every answer checked, and the possibly older one the roadmap was built on
(``set_roadmap(..., keep_map=True)``). A request whose endpoints the roadmap's map does not
cover yet (unexplored there, or outside it) is planned on the latest map with FMM, as a room
without a network is: no network was asked, so it is no neural failure either.

Map-sized work (a clearance map, a whole-map solve, and what the caller runs under
:meth:`Planner.map_work`, such as converting a room layout) runs one at a time: on a large
map each holds tens to hundreds of megabytes while it runs, and a request's whole-map solve
beside a rebuild's conversions would hold both. A request waits for such a step (a fraction
of a second), never for a whole roadmap build.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_planner.core.clearance import ClearanceMap, path_is_safe, polyline_length
from mntf_planner.core.fmm import StartFields, plan_fmm_windowed
from mntf_planner.core.hierarchical import (
    Roadmap,
    RoadmapOptions,
    RoomBoxes,
    RoomLayout,
    SegmentStore,
    SubnetField,
    build_roadmap,
    plan_hierarchical,
)
from mntf_planner.errors import (
    EmptyGraph,
    GoalOccupied,
    GoalOutsideMap,
    GoalUnknown,
    InvalidRequest,
    NoMap,
    NoNeuralPath,
    NoRouteInGraph,
    NoValidPath,
    PlanningError,
    PlanTimeout,
    StartOccupied,
    StartOutsideMap,
    StartUnknown,
)


@dataclass(frozen=True)
class PlannerOptions:
    robot_radius: float = ROBOT_RADIUS  # [m] disc bounding the B1's footprint
    nominal_speed: float = 1.0  # [m/s] converts path length to predicted travel time
    timeout: float = 5.0  # [s] per request
    smooth: bool = True  # shortcut grid paths where clearance allows
    roadmap: RoadmapOptions = field(default_factory=RoadmapOptions)
    grid_fallback: bool = True  # plan on the whole grid when the graph route fails
    require_graph: bool = False  # refuse (EMPTY_GRAPH) instead of planning on the grid without rooms
    # [cells] grid answers whose start reaches a box of more cells are planned on 2 x 2 blocks
    # first (``fmm.CoarseField``: a quarter of the solver's memory, near the shortest path);
    # 0: always on the grid's own cells, every answer the grid's shortest path
    grid_coarse_cells: int = 2_000_000


@dataclass(frozen=True, eq=False)
class PlanOutcome:
    points: npt.NDArray[np.float64]  # [m] (N, 2) frame map, start first
    length: float  # [m]
    # [s] predicted arrival time at nominal speed: the networks' predictions along the neural
    # segments, the length of the grid segments (``grid_timed_segments``)
    travel_time: float
    planner: str  # "fmm" | "mntf" | "mntf+fmm"
    segment_count: int = 1
    fallback_segments: tuple[int, ...] = ()
    room_sequence: tuple[int, ...] = ()
    planning_time: float = 0.0  # [s]
    grid_timed_segments: tuple[int, ...] = ()  # segments timed by their length, not by a network
    segment_rooms: tuple[int, ...] = ()  # the room each segment crosses (empty: one grid path)


@dataclass(frozen=True, eq=False)
class _State:
    grid: GridMap  # the latest map: requests are validated and answers checked on it
    cmaps: dict[float, ClearanceMap] = field(default_factory=dict)
    roadmap: Roadmap | None = None  # built on ``roadmap.grid``, the latest map or an older one
    rm_cmaps: dict[float, ClearanceMap] = field(default_factory=dict)  # on ``roadmap.grid``

    @property
    def current(self) -> bool:
        """The roadmap was built on the latest map."""
        return self.roadmap is not None and self.roadmap.grid is self.grid


def _check_endpoint(cmap: ClearanceMap, xy: tuple[float, float], is_start: bool) -> None:
    which = "start" if is_start else "goal"
    x, y = xy
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InvalidRequest(f"{which} has a non-finite coordinate ({x}, {y})")
    grid = cmap.grid
    r, c = (int(v) for v in grid.world_to_cell(x, y))
    if not grid.in_bounds(r, c):
        cls = StartOutsideMap if is_start else GoalOutsideMap
        raise cls(
            f"{which} ({x:.2f}, {y:.2f}) m lies outside the map "
            f"[{grid.origin_x:.2f}, {grid.origin_x + grid.width_m:.2f}] x "
            f"[{grid.origin_y:.2f}, {grid.origin_y + grid.height_m:.2f}] m"
        )
    value = int(grid.data[r, c])
    if value < 0:
        cls_u = StartUnknown if is_start else GoalUnknown
        raise cls_u(f"{which} ({x:.2f}, {y:.2f}) m is in unexplored space")
    if not cmap.safe[r, c]:
        cls_o = StartOccupied if is_start else GoalOccupied
        what = (
            "inside an obstacle"
            if value >= cmap.occupied_threshold
            else (
                f"within the robot radius {cmap.robot_radius:.2f} m of an obstacle "
                f"(clearance {max(cmap.edt[r, c] - 0.5 * grid.resolution, 0.0):.2f} m)"
            )
        )
        raise cls_o(f"{which} ({x:.2f}, {y:.2f}) m is {what}")


class Planner:
    """Thread-safe planner over the latest map; read-only while a request runs."""

    def __init__(self, options: PlannerOptions, segments: SegmentStore | None = None) -> None:
        """``segments``: segments of an earlier build to start from (a bundle's)."""
        self._options = options
        self._state: _State | None = None
        self._lock = threading.Lock()  # guards cache fills only, never a whole request
        # Segments kept across roadmap builds; one build at a time writes it.
        self._segments = segments if segments is not None else SegmentStore()
        # The last clearance map built: the next map's EDT is updated from it where cells
        # changed (a live map changes by a sweep at a time).
        self._last_cmap: ClearanceMap | None = None
        # One map-sized computation at a time (module docstring); re-entrant, so that a step
        # holding it may build a clearance map.
        self._map_work = threading.RLock()
        # The whole grid's field from the last start planned on the grid: an explorer asks
        # about several views from where the robot stands, one whole-map solve serves them.
        self._start_fields = StartFields(self._map_work)

    @property
    def segments(self) -> SegmentStore:
        """What the last roadmap build used (read it between builds, as a bundle does)."""
        return self._segments

    @property
    def options(self) -> PlannerOptions:
        return self._options

    def set_options(self, options: PlannerOptions) -> None:
        """New options for the next requests (requests in flight keep theirs). A new robot
        radius gets its own clearance map on first use; the roadmap stays, and every segment
        of an answer is checked at the request's radius as always."""
        if options.roadmap != self._options.roadmap or options.require_graph != self._options.require_graph:
            raise ValueError("roadmap options and require_graph cannot change on a running planner")
        self._options = options

    def map_work(self) -> threading.RLock:
        """The lock of map-sized work: a block run under it (``with planner.map_work():``)
        never runs beside a clearance map build or a grid solve of this planner, nor beside
        another such block."""
        return self._map_work

    @property
    def whole_map_solves(self) -> tuple[int, int]:
        """Whole-map FMM solves made for grid answers, and answers served by a field solved
        before (the same start on the same map)."""
        return self._start_fields.solves, self._start_fields.hits

    @property
    def box_solves(self) -> int:
        """Boxes around start and goal solved for grid answers (a whole-map solve avoided when
        one proves its path)."""
        return self._start_fields.box_solves

    @property
    def coarse_solves(self) -> tuple[int, int]:
        """Whole-map solves on the coarse grid for grid answers, and the goals their fields did
        not serve (planned on the grid's own cells then)."""
        return self._start_fields.coarse_solves, self._start_fields.coarse_misses

    @property
    def whole_map_refusals(self) -> int:
        """Grid requests refused with no solve: the start's safe cells do not reach the goal."""
        return self._start_fields.refusals

    @property
    def grid(self) -> GridMap | None:
        s = self._state
        return None if s is None else s.grid

    @property
    def roadmap(self) -> Roadmap | None:
        s = self._state
        return None if s is None else s.roadmap

    @property
    def roadmap_current(self) -> bool:
        """The roadmap (if any) was built on the latest map."""
        s = self._state
        return s is not None and s.current

    def set_map(self, grid: GridMap) -> None:
        """The latest map. A roadmap already set stays and serves the requests its own map
        covers; the others are planned on ``grid`` until a roadmap is set for it."""
        s = self._state
        if s is None or s.roadmap is None:
            self._state = _State(grid)
        else:
            self._state = _State(grid, {}, s.roadmap, s.rm_cmaps)
        self._start_fields.clear()

    def set_roadmap(
        self,
        grid: GridMap,
        layout: RoomLayout,
        fields: list[SubnetField],
        keep_map: bool = False,
        segments: SegmentStore | None = None,
        boxes: RoomBoxes | None = None,
    ) -> Roadmap:
        """Build the roadmap for ``grid`` (slow: rolls out entry-to-entry segments), then swap
        it in. ``keep_map``: the latest map given to :meth:`set_map` stays the one requests are
        checked on (``grid`` may be older: a live map that changed during the build); else
        ``grid`` becomes the latest map too (a bundle). ``segments``: start from these kept
        segments (a bundle's) instead of the last build's. ``boxes``: the layout's
        :class:`RoomBoxes`, when the caller holds it."""
        if segments is not None:
            self._segments = segments
        key = round(self._options.robot_radius, 4)
        latest = self._state
        # The latest map's clearance when ``grid`` is that map (built for its requests already).
        if latest is not None and latest.grid is grid:
            cmap = self._cmap(latest.cmaps, grid, None)
        else:
            with self._map_work:
                cmap = ClearanceMap.updated(self._last_cmap, grid, self._options.robot_radius)
        rm = build_roadmap(grid, cmap, layout, fields, self._options.roadmap, self._segments, boxes)
        s = self._state  # read again: a map may have come during the build
        if keep_map and s is not None and s.grid is not grid:
            self._state = _State(s.grid, s.cmaps, rm, {key: cmap})
        else:
            self._state = _State(grid, {key: cmap}, rm, {key: cmap})
        return rm

    def clearance(self, robot_radius: float | None = None) -> ClearanceMap:
        """The latest map's clearance for ``robot_radius`` [m] (default: the options')."""
        state = self._state
        if state is None:
            raise NoMap("no map received yet")
        return self._cmap(state.cmaps, state.grid, robot_radius)

    def _cmap(self, cache: dict[float, ClearanceMap], grid: GridMap, robot_radius: float | None) -> ClearanceMap:
        radius = self._options.robot_radius if not robot_radius else float(robot_radius)
        key = round(radius, 4)
        cmap = cache.get(key)
        if cmap is None:
            with self._map_work:
                cmap = cache.get(key)  # built while this request waited
                if cmap is not None:
                    return cmap
                known = next((c for c in list(cache.values()) if c.grid is grid), None)
                cmap = (
                    known.with_radius(radius)
                    if known is not None
                    else ClearanceMap.updated(self._last_cmap, grid, radius)
                )
                self._last_cmap = cmap
                with self._lock:
                    if len(cache) > 4:
                        cache.clear()
                    cache[key] = cmap
        return cmap

    def plan(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        robot_radius: float = 0.0,
        timeout: float = 0.0,
        neural_only: bool = False,
    ) -> PlanOutcome:
        """Plan ``start`` -> ``goal`` [m]. ``neural_only``: a segment whose network's rollout
        failed is not replaced by FMM: :class:`NoNeuralPath` instead (the explorer's
        backtracking rule, Sec. IV.C). What no network was asked about is planned on the grid
        either way: rooms without a network yet, and a route the graph does not have."""
        t0 = time.perf_counter()
        if not math.isfinite(robot_radius) or robot_radius < 0.0:
            raise InvalidRequest(f"robot_radius must be a finite non-negative number, got {robot_radius}")
        if not math.isfinite(timeout) or timeout < 0.0:
            raise InvalidRequest(f"timeout must be a finite non-negative number, got {timeout}")
        state = self._state
        if state is None:
            raise NoMap("no map received yet")
        cmap = self._cmap(state.cmaps, state.grid, robot_radius or None)
        _check_endpoint(cmap, start, True)
        _check_endpoint(cmap, goal, False)
        limit = timeout or self._options.timeout
        rm = state.roadmap
        if rm is None and self._options.require_graph:
            raise EmptyGraph("the navigation graph has no rooms yet (no roadmap loaded)")
        outcome: PlanOutcome | None = None
        graph_error: NoRouteInGraph | NoValidPath | None = None
        if rm is not None:
            if not rm.layout.room_subnet:
                raise EmptyGraph("the navigation graph has no rooms")
            rm_cmap = cmap if state.current else self._cmap(state.rm_cmaps, rm.grid, robot_radius or None)
            try:
                if rm_cmap is not cmap:
                    try:
                        _check_endpoint(rm_cmap, start, True)
                        _check_endpoint(rm_cmap, goal, False)
                    except PlanningError as exc:
                        raise NoRouteInGraph(f"the roadmap's map is older and does not cover it yet: {exc}") from None
                hp = plan_hierarchical(rm, rm_cmap, start, goal)
            except (NoRouteInGraph, NoValidPath) as exc:
                graph_error = exc
            else:
                failed = [i for i, sg in enumerate(hp.segments) if sg.fallback]
                if neural_only and failed:
                    sg = hp.segments[failed[0]]
                    raise NoNeuralPath(
                        f"segment {failed[0]} (room {sg.room}): the network's rollout did not arrive "
                        f"within the step budget or failed the clearance check"
                        + (f", and {len(failed) - 1} more" if len(failed) > 1 else "")
                    )
                if path_is_safe(cmap, hp.points):
                    outcome = PlanOutcome(
                        points=hp.points,
                        length=polyline_length(hp.points),
                        travel_time=hp.travel_cost / self._options.nominal_speed,
                        planner=hp.planner,
                        segment_count=len(hp.segments),
                        fallback_segments=hp.fallback_segments,
                        room_sequence=hp.room_sequence,
                        grid_timed_segments=hp.grid_timed_segments,
                        segment_rooms=tuple(sg.room for sg in hp.segments),
                    )
                else:
                    graph_error = NoValidPath("the concatenated route failed the clearance check")
        if outcome is None:
            if graph_error is not None and not self._options.grid_fallback:
                raise graph_error
            try:
                gp = plan_fmm_windowed(
                    cmap,
                    start,
                    goal,
                    smooth=self._options.smooth,
                    fields=self._start_fields,
                    coarse_cells=self._options.grid_coarse_cells,
                )
            except NoValidPath:
                if graph_error is not None:
                    raise graph_error from None
                raise
            outcome = PlanOutcome(
                points=gp.points,
                length=gp.length,
                travel_time=gp.length / self._options.nominal_speed,
                planner="fmm",
                fallback_segments=(0,) if rm is not None else (),
                grid_timed_segments=(0,),
            )
        elapsed = time.perf_counter() - t0
        if elapsed > limit:
            raise PlanTimeout(f"planning took {elapsed:.2f} s, over the {limit:.2f} s limit")
        if not path_is_safe(cmap, outcome.points):
            raise NoValidPath("the path failed the clearance check")
        return replace(outcome, planning_time=elapsed)
