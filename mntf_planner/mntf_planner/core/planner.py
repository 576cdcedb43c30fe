"""The planning front end shared by the service node, the CLI and the benchmark.

``Planner`` validates a request (finite coordinates, inside the map, not unknown, not within
the robot radius of an obstacle) and plans it. With no trained neural fields loaded it plans
on the grid with FMM (``fmm.plan_fmm``), which is also the fallback the hierarchical mNTFields
planner uses for a segment that fails the check (paper Sec. IV.D; issue "planner"). A map
update replaces the immutable planning state in one reference assignment, so a request in
flight always sees one consistent map.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_planner.core.clearance import ClearanceMap, path_is_safe, polyline_length
from mntf_planner.core.fmm import plan_fmm
from mntf_planner.errors import (
    GoalOccupied,
    GoalOutsideMap,
    GoalUnknown,
    InvalidRequest,
    NoMap,
    NoValidPath,
    PlanTimeout,
    StartOccupied,
    StartOutsideMap,
    StartUnknown,
)


@dataclass(frozen=True)
class PlannerOptions:
    robot_radius: float = 0.30  # [m] disc bounding the B1's footprint
    nominal_speed: float = 1.0  # [m/s] converts path length to predicted travel time
    timeout: float = 5.0  # [s] per request
    smooth: bool = True  # shortcut grid paths where clearance allows


@dataclass(frozen=True, eq=False)
class PlanOutcome:
    points: npt.NDArray[np.float64]  # [m] (N, 2) frame map, start first
    length: float  # [m]
    travel_time: float  # [s] at nominal speed
    planner: str  # "fmm" | "mntf" | "mntf+fmm"
    segment_count: int = 1
    fallback_segments: tuple[int, ...] = ()
    room_sequence: tuple[int, ...] = ()
    planning_time: float = 0.0  # [s]


@dataclass(frozen=True, eq=False)
class _State:
    grid: GridMap
    cmaps: dict[float, ClearanceMap] = field(default_factory=dict)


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

    def __init__(self, options: PlannerOptions) -> None:
        self._options = options
        self._state: _State | None = None
        self._lock = threading.Lock()  # guards cache fills only, never a whole request

    @property
    def options(self) -> PlannerOptions:
        return self._options

    @property
    def grid(self) -> GridMap | None:
        s = self._state
        return None if s is None else s.grid

    def set_map(self, grid: GridMap) -> None:
        self._state = _State(grid)

    def clearance(self, robot_radius: float | None = None) -> ClearanceMap:
        state = self._state
        if state is None:
            raise NoMap("no map received yet")
        radius = self._options.robot_radius if not robot_radius else float(robot_radius)
        key = round(radius, 4)
        cmap = state.cmaps.get(key)
        if cmap is None:
            cmap = ClearanceMap(state.grid, radius)
            with self._lock:
                if len(state.cmaps) > 4:
                    state.cmaps.clear()
                state.cmaps[key] = cmap
        return cmap

    def plan(
        self,
        start: tuple[float, float],
        goal: tuple[float, float],
        robot_radius: float = 0.0,
        timeout: float = 0.0,
    ) -> PlanOutcome:
        t0 = time.perf_counter()
        if not math.isfinite(robot_radius) or robot_radius < 0.0:
            raise InvalidRequest(f"robot_radius must be a finite non-negative number, got {robot_radius}")
        if not math.isfinite(timeout) or timeout < 0.0:
            raise InvalidRequest(f"timeout must be a finite non-negative number, got {timeout}")
        cmap = self.clearance(robot_radius or None)
        _check_endpoint(cmap, start, True)
        _check_endpoint(cmap, goal, False)
        limit = timeout or self._options.timeout
        gp = plan_fmm(cmap, start, goal, smooth=self._options.smooth)
        elapsed = time.perf_counter() - t0
        if elapsed > limit:
            raise PlanTimeout(f"planning took {elapsed:.2f} s, over the {limit:.2f} s limit")
        if not path_is_safe(cmap, gp.points):
            raise NoValidPath("the path failed the clearance check")
        length = polyline_length(gp.points)
        return PlanOutcome(
            points=gp.points,
            length=length,
            travel_time=length / self._options.nominal_speed,
            planner="fmm",
            planning_time=elapsed,
        )
