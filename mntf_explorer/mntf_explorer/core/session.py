"""One exploration run's decisions (paper Sec. IV.C), event-driven and without ROS.

:class:`ExplorationSession` holds what the explorer knows (map, pose, views, the path being
driven) and decides what to do next; the node only converts messages, calls the planner and
drives the follower. Events in:

- :meth:`~ExplorationSession.on_map` (with the map's :meth:`~ExplorationSession.clearance`,
  which a node builds outside its lock), :meth:`~ExplorationSession.on_pose`;
- :meth:`~ExplorationSession.pause` / :meth:`~ExplorationSession.resume` (service calls);
- :meth:`~ExplorationSession.on_arrived` (the follower reached the end of its path);
- :meth:`~ExplorationSession.decide` with the node clock's time (sim time under
  ``use_sim_time``): a generator that *yields* :class:`PlanRequest` and is *sent* each
  request's :class:`PlanAnswer` (None: no answer in time), and returns the commands
  (:class:`Follow`, :class:`Stop`, :class:`Log`). A pause or resume while a request is in
  flight voids the rest of that decision: no path is followed after a pause until a resume.
  Its frontiers may come clustered beforehand (:meth:`~ExplorationSession.frontiers`, outside
  the node's lock): the decision is then taken on their map, and uses them while the robot is
  among the same reachable cells.

The rules: the next view is the candidate with the least travel time the planner reports (the
networks' predicted arrival time along the route, Sec. IV.C; ``view_choices_time_not_length``
counts the choices where the shortest path would have picked another view); a view the planner refuses, or reaches with more than ``max_path_points``
poses (the step budget), is unreachable, and the robot backtracks to where that view was first
observed and tries again (:class:`~mntf_explorer.core.explorer.ViewMemory`); answers that say
nothing about the view (no map yet, timeout, the start is the problem) are transient. Plans
ask ``plan_margin`` beyond the body radius, then the monitor's margin, then the bare radius
(the margin ladder), moving a start or goal that is too close to a wall for that margin to the
nearest point where it fits (:func:`~mntf_explorer.core.frontiers.escape_point`, the one
escape rule, also used to recover out of the monitor's margin). A path followed without
``stuck_distance`` of progress for ``stuck_time`` is dropped and the robot backs out the way
it came. Exploration finishes when no reachable view has been offered for
``finish_patience``, or when the map stopped growing: less than ``stall_gain`` of free area
newly mapped in ``stall_time`` of exploring (explore_lite ends only when no frontier is left;
in a building whose last frontiers lie behind gaps narrower than the body, views keep coming
back that no visit clears, and the robot would drive among them until its battery is flat).
"""

from __future__ import annotations

import math
from collections.abc import Generator
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_explorer.core.explorer import Decision as ViewDecision
from mntf_explorer.core.explorer import ExplorerOptions, View, ViewMemory
from mntf_explorer.core.follower import FollowerOptions
from mntf_explorer.core.frontiers import (
    FrontierCluster,
    FrontierOptions,
    cluster_frontiers,
    escape_point,
    reachable_mask,
)
from mntf_planner.core.clearance import ClearanceMap, centre_if_tight, path_is_safe
from mntf_planner.core.codes import PlanErrorCode as Code

XY = tuple[float, float]
Polyline = npt.NDArray[np.float64]  # (n, 2) [m]

# Answers that say nothing about the view: the planner has no map yet, ran out of time, or the
# robot's own pose is off the map / too close to an obstacle. The view is a safe cell of the
# explorer's map when asked for: a planner that finds it unknown, outside or in an obstacle
# holds another version of the map (older, or newer: a wall just seen near the frontier); the
# view is recomputed from the newest map at the next decision.
TRANSIENT = frozenset(
    {
        Code.UNKNOWN,
        Code.INVALID_PLANNER,
        Code.TIMEOUT,
        Code.START_OUTSIDE_MAP,
        Code.START_OCCUPIED,
        Code.START_UNKNOWN,
        Code.EMPTY_GRAPH,
        Code.GOAL_UNKNOWN,
        Code.GOAL_OUTSIDE_MAP,
        Code.GOAL_OCCUPIED,
    }
)
# Answers after which the next, smaller radius of the margin ladder is tried.
MARGIN_RETRY = frozenset({Code.START_OCCUPIED, Code.GOAL_OCCUPIED, Code.NO_VALID_PATH, Code.NO_ROUTE_IN_GRAPH})


class Phase(IntEnum):
    """Mirrors mntf_msgs/ExplorationStatus STATE_* (a test checks they never drift)."""

    IDLE = 0
    EXPLORING = 1
    BACKTRACKING = 2
    PAUSED = 3
    FINISHED = 4
    FAILED = 5


ACTIVE = (Phase.EXPLORING, Phase.BACKTRACKING)


def _recovery_follower() -> FollowerOptions:
    # Short recovery moves: slow, precise, turning on the spot first.
    return FollowerOptions(lookahead=0.1, max_vx=0.2, goal_tolerance=0.02, turn_in_place=0.3, slow_radius=0.1)


@dataclass(frozen=True)
class SessionOptions:
    robot_radius: float = ROBOT_RADIUS  # [m] body disc for views and path checks
    plan_margin: float = 0.10  # [m] extra clearance asked of plans first
    monitor_margin: float = 0.05  # [m] clearance beyond the body kept by views, checks and recoveries
    escape_reach: float = 0.3  # [m] a start or goal too close to a wall moves at most this far
    recovery_reach: float = 0.6  # [m] a robot inside the monitor's margin backs out at most this far
    centre_reach: float = 0.15  # [m] a path within the monitor's margin moves at most this far to a passage's middle
    finish_patience: float = 15.0  # [s] no reachable view for this long ends exploration
    stall_time: float = 900.0  # [s] less than ``stall_gain`` newly mapped in this long ends exploration (0: never)
    stall_gain: float = 10.0  # [m^2] free area
    stuck_time: float = 6.0  # [s] following without ``stuck_distance`` of progress this long: stuck
    stuck_distance: float = 0.05  # [m]
    back_out: float = 0.3  # [m] a stuck robot backs out this far along its heading
    view_done_radius: float = 1.5  # [m] a target with no frontier view this near is explored
    arrival_dwell: float = 2.0  # [s] at a view, the map's time to show it before its frontier counts as staying
    # Views are asked neural-only: a network's rollout that does not arrive makes the view
    # unreachable for now (backtracking); backtracking goals and recoveries keep the grid.
    neural_only: bool = True
    # "time": the least predicted travel time wins (Sec. IV.C); "length": the shortest path, the
    # comparison the MT goal is measured against.
    rank_views: str = "time"
    frontier: FrontierOptions = field(default_factory=FrontierOptions)
    views: ExplorerOptions = field(default_factory=ExplorerOptions)
    follow: FollowerOptions = field(default_factory=FollowerOptions)
    recover: FollowerOptions = field(default_factory=_recovery_follower)


@dataclass(frozen=True)
class PlanRequest:
    start: XY  # [m]
    goal: XY  # [m]
    radius: float  # [m] robot radius asked of the plan
    neural_only: bool = False  # no grid fallback for a network's failure (views, Sec. IV.C)


@dataclass(frozen=True)
class PlanAnswer:
    code: int  # PlanErrorCode
    message: str = ""
    path: Polyline | None = None  # [m] the poses, start first
    travel_time: float = math.inf  # [s] the planner's estimate

    @property
    def ok(self) -> bool:
        return self.code == Code.NONE and self.path is not None and len(self.path) > 0


@dataclass(frozen=True)
class Follow:
    """Drive ``path`` with the pure-pursuit follower."""

    path: Polyline
    goal: XY
    options: FollowerOptions


@dataclass(frozen=True)
class Stop:
    """Stop the robot (zero velocity, no path)."""

    reason: str


@dataclass(frozen=True)
class Log:
    level: str  # "info" | "warn"
    text: str
    key: str  # what the message is about: the node throttles per key


Command = Follow | Stop | Log


@dataclass(frozen=True, eq=False)
class Frontiers:
    """Frontier clusters of one map as seen from the robot's reachable cells."""

    grid: GridMap
    cmap: ClearanceMap
    reach: npt.NDArray[np.bool_]  # the cells reachable from where the robot was
    clusters: tuple[list[FrontierCluster], int]  # cluster_frontiers' answer on ``reach``
    component: bool  # ``reach`` is the robot's component (False: all safe cells, it was off them)

    def covers(self, robot: XY) -> bool:
        """From ``robot`` the reachable cells are the same: its cell is one of them (the
        component of passable cells it lies in, cut to the safe cells, is this one)."""
        r, c = (int(v) for v in self.grid.world_to_cell(*robot))
        return bool(self.component and self.grid.in_bounds(r, c) and self.reach[r, c])


Decision = Generator[PlanRequest, PlanAnswer | None, list[Command]]


def _dist(a: XY, b: XY) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


class ExplorationSession:
    def __init__(self, opts: SessionOptions, autostart: bool = True) -> None:
        self.opts = opts
        self.memory = ViewMemory(opts.views)
        self.phase = Phase.EXPLORING if autostart else Phase.PAUSED
        self.grid: GridMap | None = None
        self.cmap: ClearanceMap | None = None
        self.pose: tuple[float, float, float] | None = None
        self.distance = 0.0  # [m] odometry path length
        self.explored = 0.0  # [m^2] free area of the latest map
        self.path: Polyline | None = None  # the path being (or last) driven
        self.goal: XY | None = None
        self.following = False
        self.target: View | None = None
        self.backtracking = False
        self.message = ""
        self.frontier_cells = 0
        self.centres: list[XY] = []
        # Choices among two or more reachable views, and of those the ones where the least
        # predicted travel time picked another view than the shortest path would have.
        self.view_choices = 0
        self.view_choices_time_not_length = 0
        self.neural_only_plans = 0  # neural-only answers with a path
        self.neural_failures = 0  # views refused because a network's rollout did not arrive
        self.backtracks = 0
        self.given_up = 0  # views abandoned after max_attempts
        self.to_grid = 0  # views the networks gave up after max_attempts: planned with the grid since
        self._epoch = 0  # bumped by pause and resume: a decision in flight is void
        self._moved_at: tuple[float, float, float] | None = None  # (x, y, time) of the last progress
        self._idle_since: float | None = None  # [s] since when no view is live
        self._prepared: Frontiers | None = None  # the caller's frontiers for this decision
        self._arrived_at: float | None = None  # [s] when the robot reached its target view
        # (time [s], free area [m^2]) when the map last grew by ``stall_gain``; None: not yet
        # exploring since the last start, pause or resume.
        self._grown: tuple[float, float] | None = None

    # -- events ------------------------------------------------------------------------------
    def reconfigure(self, opts: SessionOptions) -> None:
        """New options for the next decision (the monitor's margin from the next map)."""
        self.opts = opts

    def clearance(self, grid: GridMap) -> ClearanceMap:
        """The clearance map :meth:`on_map` keeps for ``grid`` (views, re-planning checks and
        recoveries all keep the monitor's margin). It reads only the options and the last
        map's clearance, which only :meth:`on_map` replaces: a caller that also calls that
        may build it outside its lock, since it is the slow part of taking a map. The EDT is
        updated from the last map's where cells changed (``ClearanceMap.updated``)."""
        return ClearanceMap.updated(self.cmap, grid, self.opts.robot_radius + self.opts.monitor_margin)

    def on_map(self, grid: GridMap, cmap: ClearanceMap | None = None) -> None:
        """The latest map; ``cmap``: :meth:`clearance` of it, built already (rebuilt when it
        is for another grid or the margin changed since)."""
        want = self.opts.robot_radius + self.opts.monitor_margin
        if cmap is None or cmap.grid is not grid or abs(cmap.robot_radius - want) > 1e-12:
            cmap = self.clearance(grid)
        self.grid, self.cmap = grid, cmap
        self.explored = float((grid.data == 0).sum()) * grid.resolution**2

    @property
    def active(self) -> bool:
        """Exploring or backtracking: a decision may plan and drive."""
        return self.phase in ACTIVE

    def frontiers(self, grid: GridMap, cmap: ClearanceMap, pose: tuple[float, float, float]) -> Frontiers:
        """The frontiers of ``grid`` (with ``cmap``, its :meth:`clearance`) from ``pose``, for
        :meth:`decide`'s ``prepared``. It reads only the options: a caller may take the map and
        pose under its lock and cluster outside it (the slow part of a decision)."""
        robot = (pose[0], pose[1])
        reach, clusters = self._cluster(grid, cmap, robot)
        # The robot's own cell fits its disc (the rule of ``cmap.fits``, read for one cell).
        component = bool(cmap.clearance_at(np.array([robot]))[0] >= self.opts.robot_radius - 1e-9)
        return Frontiers(grid, cmap, reach, clusters, component)

    def _cluster(
        self, grid: GridMap, cmap: ClearanceMap, robot: XY
    ) -> tuple[npt.NDArray[np.bool_], tuple[list[FrontierCluster], int]]:
        """The cells reachable from ``robot`` and the frontier clusters among them. Reachable
        cells, not cmap.safe: with the latter an approach view (frontiers.py) looked explored
        at once and was chosen again every decision."""
        reach = reachable_mask(cmap, robot, self.opts.robot_radius)
        return reach, cluster_frontiers(grid, reach, self.opts.frontier)

    def on_pose(self, x: float, y: float, yaw: float) -> None:
        if self.pose is not None:
            step = math.hypot(x - self.pose[0], y - self.pose[1])
            if step < 1.0:  # a jump is a reset, not travel
                self.distance += step
        self.pose = (x, y, yaw)

    def on_arrived(self) -> None:
        self.following = False

    def pause(self) -> tuple[bool, str, list[Command]]:
        """(accepted, message, commands)."""
        if self.phase in (Phase.FINISHED, Phase.FAILED):
            return False, "exploration already ended", []
        self.phase = Phase.PAUSED
        self._epoch += 1
        self.following = False
        return True, "paused", [Stop("paused")]

    def resume(self) -> tuple[bool, str]:
        if self.phase != Phase.PAUSED:
            return False, "not paused"
        self.phase = Phase.EXPLORING
        self._epoch += 1
        self.target, self.backtracking = None, False
        self._grown = None  # paused time is no time without growth
        return True, "resumed"

    # -- commands ----------------------------------------------------------------------------
    def _follow(self, path: Polyline, goal: XY, options: FollowerOptions, cmap: ClearanceMap | None = None) -> Follow:
        """Follow ``path``; a planned one (``cmap`` given) along the middle of the passages it
        grazes (:meth:`_centred`). The step budget counted the planner's poses before this."""
        if cmap is not None:
            path = self._centred(cmap, path)
        self.path, self.goal, self.following = path, goal, True
        self._arrived_at = None
        return Follow(path, goal, options)

    def stop(self, why: str) -> Stop:
        """Drop the path (the node stops the robot)."""
        self.path, self.following, self.message = None, False, why
        return Stop(why)

    def _set_phase(self, phase: Phase) -> None:
        if self.phase != Phase.PAUSED:
            self.phase = phase

    # -- planning ----------------------------------------------------------------------------
    def _moved(self, cmap: ClearanceMap, p: XY, radius: float) -> XY | None:
        """Closer to an obstacle than ``radius`` allows (a robot that cut a corner, a view chosen
        on an older map hugging a wall): the nearest point within ``escape_reach`` where it fits,
        rather than a plan with a smaller radius, which past a wall end leaves no room for the
        map's or the follower's errors."""
        o = self.opts
        if radius <= o.robot_radius or float(cmap.clearance_at(np.array([p]))[0]) >= radius:
            return None
        return escape_point(cmap, p, radius, o.robot_radius, o.escape_reach)

    def _plan_to(
        self, cmap: ClearanceMap, start: XY, goal: XY, neural_only: bool = False
    ) -> Generator[PlanRequest, PlanAnswer | None, PlanAnswer | None]:
        """The margin ladder: ``plan_margin``, then the monitor's margin (a path hugging a
        corner at the bare radius makes the monitor stop), then the bare radius, for a doorway
        that noisy jamb cells narrowed below the margin (the monitor lets the body pass within
        ``path_corridor`` of its path)."""
        o = self.opts
        epoch = self._epoch
        ans: PlanAnswer | None = None
        for radius in (o.robot_radius + o.plan_margin, o.robot_radius + o.monitor_margin, o.robot_radius):
            escape = self._moved(cmap, start, radius)
            ans = yield PlanRequest(escape or start, self._moved(cmap, goal, radius) or goal, radius, neural_only)
            if self._epoch != epoch:
                return None
            if ans is not None and escape is not None and ans.ok and ans.path is not None:
                ans = replace(ans, path=np.vstack([np.array([start], dtype=np.float64), ans.path]))
            if ans is None or ans.code not in MARGIN_RETRY or o.plan_margin <= 0:
                if neural_only and ans is not None:
                    self.neural_only_plans += ans.ok
                    self.neural_failures += ans.code == Code.NO_NEURAL_PATH
                return ans
        return ans

    def _centred(self, cmap: ClearanceMap, path: Polyline) -> Polyline:
        """A path that comes within the monitor's margin of an obstacle (an answer of the
        ladder's lower rungs, or a map that changed since the plan) moved towards the middle
        of the passages it grazes (:func:`~mntf_planner.core.clearance.centre_if_tight`): at
        the bare radius the planned path leaves no room for a jamb mapped one cell off, and
        may clip the corner of a cell where the body does not fit."""
        o = self.opts
        return centre_if_tight(cmap, path, o.robot_radius + o.monitor_margin, o.centre_reach)

    def _frontiers(self, grid: GridMap, cmap: ClearanceMap, robot: XY) -> tuple[list[FrontierCluster], int]:
        ready = self._prepared
        if ready is not None and ready.grid is grid and ready.cmap is cmap and ready.covers(robot):
            return ready.clusters
        return self._cluster(grid, cmap, robot)[1]

    def recovery_point(self, cmap: ClearanceMap, robot: XY) -> XY | None:
        """Where a robot inside the monitor's margin backs out to: the escape rule for a disc of
        the margin plus 5 cm (inside the safe region, not on its edge), along a way that never
        comes closer to an obstacle than the robot already is."""
        o = self.opts
        need = o.robot_radius + o.monitor_margin
        here = float(cmap.clearance_at(np.array([robot]))[0])
        if here < 0.5 * cmap.grid.resolution:
            return None  # outside the map or inside an obstacle: nothing safe to do
        body = min(o.robot_radius, here)
        return escape_point(cmap, robot, need + 0.05, body, o.recovery_reach)

    # -- the decision ------------------------------------------------------------------------
    def decide(self, now: float, prepared: Frontiers | None = None) -> Decision:
        """One decision at time ``now`` [s, node clock]; see the module docstring.
        ``prepared``: :meth:`frontiers` computed a moment before; the decision is then taken
        on the map they were clustered on (a newer one may have come meanwhile: maps come
        faster than a clustering of a large one takes), and uses them while the robot is still
        among the same reachable cells."""
        self._prepared = prepared
        grid, cmap, pose = self.grid, self.cmap, self.pose
        if prepared is not None:
            grid, cmap = prepared.grid, prepared.cmap
        if not self.active or grid is None or cmap is None or pose is None:
            return []
        o = self.opts
        stalled = self._stalled(now)
        if stalled is not None:
            return self._finish(stalled)
        epoch = self._epoch
        robot = (pose[0], pose[1])
        target = self.target
        front: tuple[list[FrontierCluster], int] | None = None
        out: list[Command] = []
        if self.following and self.path is not None:
            if self._moved_at is None or _dist(robot, self._moved_at[:2]) > o.stuck_distance:
                self._moved_at = (robot[0], robot[1], now)
            elif now - self._moved_at[2] > o.stuck_time:
                return self._unstick(cmap, pose)
            # Re-plan when the map changed under the rest of the path.
            path = self.path
            if not path_is_safe(cmap, path[_progress(path, robot) :]):
                goal = self.goal
                neural = target is not None and not self.backtracking and self._neural(target)
                ans = (yield from self._plan_to(cmap, robot, goal, neural)) if goal is not None else None
                if self._epoch != epoch:
                    return []
                if goal is None or ans is None or not ans.ok or ans.path is None:
                    out.append(self.stop(f"re-planning failed: {ans.message if ans else 'planner timeout'}"))
                    self.target = None
                else:
                    out.append(self._follow(ans.path, goal, o.follow, cmap))
            # A view whose frontier is gone is done early. The next view is chosen while the
            # robot drives on: stopping first would cost a standstill per view while the
            # planner answers.
            if target is None or self.backtracking:
                return out
            front = self._frontiers(grid, cmap, robot)
            if any(c.view is not None and _dist(c.view, target.xy) <= o.view_done_radius for c in front[0]):
                return out
            self.message = "view explored"
            self.target = target = None
        if target is not None and self.backtracking:
            # Reached the point the view was observed from: try the view again.
            self.backtracking = False
            self._set_phase(Phase.EXPLORING)
            ans = yield from self._plan_to(cmap, robot, target.xy, self._neural(target))
            if self._epoch != epoch:
                return []
            if ans is not None and ans.ok and ans.path is not None and self.memory.reachable(len(ans.path)):
                return [*out, self._follow(ans.path, target.xy, o.follow, cmap)]
            if ans is not None and ans.code not in TRANSIENT:
                self._failure(target, ans, robot, now)
            self.target = None
            return out
        if target is not None:
            # Arrived at the view (the follower finished). The map shows what the sensor sees
            # from there a moment later: wait ``arrival_dwell`` before its frontier counts as
            # one that stays (a visit), rather than drive there again.
            if self._arrived_at is None:
                self._arrived_at = now
            if now - self._arrived_at < o.arrival_dwell:
                front = self._frontiers(grid, cmap, robot)
                if any(c.view is not None and _dist(c.view, target.xy) <= o.view_done_radius for c in front[0]):
                    self.message = f"at view {target.id}: waiting for the map"
                    return out
                self.message = "view explored"
            elif self.memory.visited(target, now):
                self.given_up += 1
                out.append(Log("info", f"view {target.id} given up: visited {target.attempts} times", "visited"))
            self.target = target = None
            self._arrived_at = None
        need = o.robot_radius + o.monitor_margin
        if float(cmap.clearance_at(np.array([robot]))[0]) < need:
            # Inside the safety margin (a corner cut while following): no plan can start here.
            # Recover like Nav2's back-up behaviour: straight to the nearest point that fits.
            escape = self.recovery_point(cmap, robot)
            if escape is not None:
                self.message = f"recovering: moving {_dist(escape, robot):.2f} m out of the safety margin"
                return [*out, self._follow(np.array([robot, escape]), escape, o.recover)]
        if front is None:  # not already clustered above, from the same pose and map
            front = self._frontiers(grid, cmap, robot)
        clusters, n_cells = front
        self.frontier_cells = n_cells
        self.centres = [c.centre for c in clusters]
        offered = [c for c in clusters if c.view is not None]
        again = self.memory.given_up_again
        live = self.memory.update(
            [(c.view, c.cells) for c in offered if c.view is not None], robot, [c.points for c in offered]
        )
        if self.memory.given_up_again > again:
            n = self.memory.given_up_again - again
            out.append(
                Log("info", f"{n} new view(s) given up: the frontier of a view given up before", "given_up_again")
            )
        if not live:
            # A doorway half-mapped at this moment can cut the views off for a few sweeps,
            # which must not end the exploration.
            if self._idle_since is None:
                self._idle_since = now
            if now - self._idle_since < o.finish_patience:
                self.message = "no reachable view: waiting for the map"
                return out
            return [
                *out,
                *self._finish(
                    "no frontier left" if n_cells == 0 or not clusters else "remaining frontiers unreachable"
                ),
            ]
        self._idle_since = None
        # Short frontiers only once no larger one is left (frontiers.py: a slanted doorway).
        big = [v for v in live if v.cells >= o.frontier.min_cluster_cells]
        live = big or live
        best: tuple[PlanAnswer, float, View] | None = None
        shortest: tuple[float, View] | None = None
        reachable = 0
        failed: list[tuple[View, PlanAnswer]] = []
        for v in self.memory.candidates(live, robot, now):
            ans = yield from self._plan_to(cmap, robot, v.xy, self._neural(v))
            if self._epoch != epoch:
                return []
            if ans is None or ans.code in TRANSIENT:
                # Not the view's fault: the planner is not ready, its map is older than ours,
                # or the robot's own pose is the problem.
                self.message = f"waiting for the planner: {'planner timeout' if ans is None else ans.message}"
                out.append(Log("warn", self.message, "planner"))
                continue
            n = len(ans.path) if ans.path is not None else 0
            if not ans.ok or not self.memory.reachable(n):
                why = ans.message or f"{n} poses, over the budget"
                out.append(Log("info", f"view {v.id} unreachable: {why}", "unreachable"))
                failed.append((v, ans))
                continue
            reachable += 1
            length = _length(ans.path) if ans.path is not None else math.inf
            key = length if o.rank_views == "length" else ans.travel_time
            if best is None or key < best[1]:
                best = (ans, key, v)
            if shortest is None or length < shortest[0]:
                shortest = (length, v)
        if best is not None and best[0].path is not None:
            ans, _, v = best
            for f, refusal in failed:
                # Not asked again at once, and a network that keeps refusing gives the view to
                # the grid: otherwise a refused view is asked every decision while others
                # are reachable, and never explored (explorer.py).
                self.to_grid += self.memory.refused(f, refusal.code == Code.NO_NEURAL_PATH, now)
            if reachable >= 2 and shortest is not None:
                self.view_choices += 1
                self.view_choices_time_not_length += shortest[1] is not v
            self.target = v
            self.message = f"view {v.id} at ({v.xy[0]:.1f}, {v.xy[1]:.1f}) m"
            return [*out, self._follow(best[0].path, v.xy, o.follow, cmap)]
        if not failed:
            return out  # nothing ready to try (views waiting, or the planner was not ready)
        # Every candidate is unreachable from here: backtrack for the nearest one.
        decision = [self._failure(v, ans, robot, now) for v, ans in failed][0]
        if decision.kind == "backtrack" and decision.goal is not None:
            ans = yield from self._plan_to(cmap, robot, decision.goal)
            if self._epoch != epoch:
                return []
            if ans is not None and ans.ok and ans.path is not None:
                self.target, self.backtracking = decision.view, True
                self.backtracks += 1
                self._set_phase(Phase.BACKTRACKING)
                self.message = f"backtracking to where view {decision.view.id} was observed"
                return [*out, self._follow(ans.path, decision.goal, o.follow, cmap)]
        tries = max(decision.view.attempts, decision.view.neural_attempts)
        self.message = f"view {decision.view.id}: {decision.kind} after {tries} failed tries"
        return out

    def _finish(self, why: str) -> list[Command]:
        """End the exploration: stop the robot, say why."""
        stop = self.stop(why)
        self._set_phase(Phase.FINISHED)
        return [stop, Log("info", f"exploration finished: {why}", "finished")]

    def _stalled(self, now: float) -> str | None:
        """Why exploration ends at ``now`` because the map stopped growing, or None. The mark
        moves each time the free area grew by ``stall_gain`` since it; a clock that went back
        (a replayed bag started again) moves it too."""
        o = self.opts
        if o.stall_time <= 0.0:
            return None
        mark = self._grown
        if mark is None or now < mark[0] or self.explored >= mark[1] + o.stall_gain:
            self._grown = (now, self.explored)
            return None
        if now - mark[0] < o.stall_time:
            return None
        return (
            f"the map stopped growing: {max(self.explored - mark[1], 0.0):.1f} m² newly mapped in "
            f"{now - mark[0]:.0f} s (stall_gain {o.stall_gain:g} m² in stall_time {o.stall_time:g} s)"
        )

    def _neural(self, view: View) -> bool:
        """Whether ``view`` is asked of the networks alone."""
        return self.opts.neural_only and not view.grid

    def _failure(self, view: View, ans: PlanAnswer, robot: XY, now: float) -> ViewDecision:
        """Record a plan to ``view`` that failed: a network's rollout (backtrack, and after
        ``max_attempts`` the grid), or the view itself (backtrack, and after ``max_attempts``
        give it up)."""
        if ans.code == Code.NO_NEURAL_PATH:
            d = self.memory.neural_failed(view, robot, now)
            self.to_grid += d.kind == "grid"
        else:
            d = self.memory.failed(view, robot, now)
            self.given_up += d.kind == "abandon"
        return d

    def _unstick(self, cmap: ClearanceMap, pose: tuple[float, float, float]) -> list[Command]:
        """No progress (the body refuses a move, or the follower dithers): drop the path and
        back out the way it came (the last stretch driven is free); the next decision re-plans."""
        o = self.opts
        robot = (pose[0], pose[1])
        out: list[Command] = [self.stop("stuck: no progress, backing out and re-planning")]
        out.append(Log("warn", self.message, "stuck"))
        self._moved_at = None
        self.target, self.backtracking = None, False
        back = (robot[0] - o.back_out * math.cos(pose[2]), robot[1] - o.back_out * math.sin(pose[2]))
        if cmap.points_safe(np.array([back]))[0] or not cmap.points_safe(np.array([robot]))[0]:
            out.append(self._follow(np.array([robot, back]), back, o.recover))
        return out


def _length(path: Polyline) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0


def _progress(path: Polyline, robot: XY) -> int:
    return int(np.argmin(np.hypot(path[:, 0] - robot[0], path[:, 1] - robot[1])))
