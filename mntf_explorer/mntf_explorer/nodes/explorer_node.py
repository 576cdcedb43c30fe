"""explorer: frontier exploration with backtracking, driving the B1 (paper Sec. IV.C).

Wiring only. ``map`` -> frontier clusters (mntf_explorer.core.frontiers) -> views remembered
and ranked (core.explorer.ViewMemory) -> the planner's ``plan_path`` service gives each
candidate's path and travel time -> the least-time view is driven to with the pure-pursuit
follower (core.follower) on ``cmd_vel``. An unreachable view (refused, or over the step budget)
sends the robot back to where the view was observed first (backtracking), then it tries again.
The path is re-planned when the map changes under it; any planning error stops the robot.
Finishes when no frontier cluster is left; ``exploration_status`` is published throughout.
Services ``pause`` and ``resume`` (std_srvs/Trigger).

The decisions run in a worker thread (service calls wait there), the follower on a timer.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace

import numpy as np
from geometry_msgs.msg import Point, PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from mntf_client import PlanClient
from mntf_common.conversions import grid_from_msg, map_digest, path_from_msg, yaw_from_quaternion
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_common.errors import GridError
from mntf_common.params import declare_config, param, watch_config
from mntf_common.qos import LATCHED, RELIABLE, SENSOR
from mntf_common.spinning import run_node
from mntf_explorer.conversions import exploration_markers
from mntf_explorer.core.explorer import ExplorerOptions, View, ViewMemory
from mntf_explorer.core.follower import FollowerOptions, PathFollower
from mntf_explorer.core.frontiers import (
    FrontierCluster,
    FrontierOptions,
    cluster_frontiers,
    escape_point,
    reachable_mask,
)
from mntf_msgs.msg import ExplorationStatus, RoomArray
from mntf_msgs.srv import PlanPath
from mntf_planner.core.clearance import ClearanceMap, path_is_safe

# Planner answers that say nothing about the view: the planner has no map yet, ran out of
# time, or the robot's own pose is off the map / too close to an obstacle.
_TRANSIENT = {
    PlanPath.Response.UNKNOWN,
    PlanPath.Response.INVALID_PLANNER,
    PlanPath.Response.TIMEOUT,
    PlanPath.Response.START_OUTSIDE_MAP,
    PlanPath.Response.START_OCCUPIED,
    PlanPath.Response.START_UNKNOWN,
    PlanPath.Response.EMPTY_GRAPH,
    # The view is a safe cell of the explorer's map when asked for: a planner that finds it
    # unknown, outside or in an obstacle holds another version of the map (older, or newer:
    # a wall just seen near the frontier). The view is recomputed from the newest map at the
    # next decision; counting these as failures abandoned live frontiers on a loaded machine.
    PlanPath.Response.GOAL_UNKNOWN,
    PlanPath.Response.GOAL_OUTSIDE_MAP,
    PlanPath.Response.GOAL_OCCUPIED,
}


_MARGIN_RETRY = {
    PlanPath.Response.START_OCCUPIED,
    PlanPath.Response.GOAL_OCCUPIED,
    PlanPath.Response.NO_VALID_PATH,
    PlanPath.Response.NO_ROUTE_IN_GRAPH,
}


@dataclass(frozen=True)
class ExplorerNodeConfig:
    robot_radius: float = param(ROBOT_RADIUS, "Robot disc radius for views and path checks [m]", lo=0.05, hi=3.0)
    plan_margin: float = param(
        0.10, "Extra clearance asked of plans, dropped where none is found [m]", lo=0.0, hi=1.0, dynamic=True
    )
    monitor_horizon: float = param(
        0.8, "Forward motion is refused if the body would not fit this far ahead [s]", lo=0.0, hi=5.0
    )
    path_corridor: float = param(
        0.10, "Within this of the followed path the monitor needs only the body radius [m]", lo=0.0, hi=1.0
    )
    monitor_margin: float = param(
        0.05, "Clearance beyond the body radius the monitor keeps [m]", lo=0.0, hi=1.0, dynamic=True
    )
    escape_reach: float = param(
        0.3,
        "A start or goal too close to an obstacle for a plan's margin moves to a point this near [m]",
        lo=0.0,
        hi=2.0,
    )
    finish_patience: float = param(15.0, "No reachable frontier for this long ends exploration [s]", lo=0.0, hi=3600.0)
    stuck_time: float = param(6.0, "Following without 5 cm of progress this long means stuck [s]", lo=0.5, hi=600.0)
    frame_id: str = param("map", "Frame of the map and of the plans")
    dbscan_eps: float = param(0.3, "DBSCAN neighbourhood radius of frontier cells [m]", lo=0.01, hi=10.0)
    dbscan_min_samples: int = param(6, "DBSCAN core-point neighbours [1]", lo=1, hi=1000)
    min_cluster_cells: int = param(
        15,
        "Frontier clusters with fewer cells are ignored (15: 0.75 m; explore_lite's min_frontier_size is 0.5 m) [1]",
        lo=1,
        hi=100000,
    )
    view_search: float = param(
        1.5,
        "A view is searched this far from the cluster mean, else from its cell nearest a reachable one [m]",
        lo=0.1,
        hi=20.0,
    )
    approach_views: bool = param(
        True, "No view within view_search anywhere: go to the reachable cell nearest each frontier, however far"
    )
    min_unknown_width: float = param(
        0.4,
        "Unknown space thinner than this makes no frontier (the insides of thick walls, unhit cells of thin ones) [m]",
        lo=0.0,
        hi=5.0,
    )
    match_distance: float = param(1.0, "A view this close to a remembered one is the same [m]", lo=0.05, hi=20.0)
    max_path_points: int = param(3000, "Plans with more poses count as unreachable (step budget) [1]", lo=2, hi=10**7)
    max_attempts: int = param(3, "Failed tries before a view is abandoned [1]", lo=1, hi=100)
    retry_period: float = param(10.0, "A view that failed is not tried again for this long [s]", lo=0.0, hi=3600.0)
    candidates: int = param(6, "Nearest views the planner is asked about per decision [1]", lo=1, hi=100)
    lookahead: float = param(FollowerOptions.lookahead, "Pure-pursuit lookahead [m]", lo=0.05, hi=5.0, dynamic=True)
    corner_lookahead: float = param(
        0.15, "Lookahead where the normal one would cut a corner of the path [m]", lo=0.02, hi=5.0, dynamic=True
    )
    max_vx: float = param(
        FollowerOptions.max_vx, "Forward speed limit sent to the robot [m/s]", lo=0.05, hi=3.0, dynamic=True
    )
    max_wz: float = param(
        FollowerOptions.max_wz, "Yaw rate limit sent to the robot [rad/s]", lo=0.05, hi=5.0, dynamic=True
    )
    goal_tolerance: float = param(
        FollowerOptions.goal_tolerance, "A goal this close is reached [m]", lo=0.02, hi=5.0, dynamic=True
    )
    turn_in_place: float = param(
        FollowerOptions.turn_in_place,
        "Heading error above which the robot only turns [rad]",
        lo=0.05,
        hi=3.2,
        dynamic=True,
    )
    control_rate: float = param(10.0, "cmd_vel rate [Hz]", lo=1.0, hi=100.0)
    decide_period: float = param(0.5, "Time between exploration decisions [s]", lo=0.05, hi=60.0)
    plan_timeout: float = param(5.0, "Wait this long for the planner [s]", lo=0.1, hi=120.0)
    reference_free_area: float = param(
        0.0, "Reachable free area for the coverage figure [m^2]; 0: unknown (coverage = -1)", lo=0.0, hi=1e7
    )
    autostart: bool = param(True, "Start exploring at once (else wait for resume)")


NODE_CONFIG = ExplorerNodeConfig


class ExplorerNode(Node):
    @staticmethod
    def _follower_options(c: ExplorerNodeConfig) -> FollowerOptions:
        return FollowerOptions(
            lookahead=c.lookahead,
            max_vx=c.max_vx,
            max_wz=c.max_wz,
            goal_tolerance=c.goal_tolerance,
            turn_in_place=c.turn_in_place,
        )

    def _reconfigure(self, c: ExplorerNodeConfig) -> None:
        """Speeds and margins for the next path followed (the monitor's margin from the next map)."""
        with self._lock:
            self._follow = self._follower_options(c)
            self._recover = replace(self._recover, max_wz=c.max_wz)
            self.config = c

    def __init__(self) -> None:
        super().__init__("explorer")
        self.config = declare_config(self, ExplorerNodeConfig)
        c = self.config
        self._front = FrontierOptions(
            c.dbscan_eps,
            c.dbscan_min_samples,
            c.min_cluster_cells,
            c.view_search,
            c.min_unknown_width,
            c.approach_views,
        )
        self._memory = ViewMemory(
            ExplorerOptions(
                c.match_distance,
                c.max_path_points,
                c.max_attempts,
                c.goal_tolerance + 0.1,
                c.candidates,
                c.retry_period,
            )
        )
        self._follow = self._follower_options(c)
        watch_config(self, ExplorerNodeConfig, lambda: self.config, self._reconfigure)
        # Short recovery moves: slow, precise, turning on the spot first.
        self._recover = FollowerOptions(
            lookahead=0.1, max_vx=0.2, max_wz=c.max_wz, goal_tolerance=0.02, turn_in_place=0.3, slow_radius=0.1
        )
        self._lock = threading.Lock()
        self._grid = None
        self._cmap: ClearanceMap | None = None
        self._map_version = 0
        self._map_digest = ""
        self._pose: tuple[float, float, float] | None = None
        self._distance = 0.0
        self._rooms = (0, 0)
        self._follower: PathFollower | None = None
        self._path: np.ndarray | None = None
        self._target: View | None = None
        self._backtracking = False
        self._goal: tuple[float, float] | None = None
        self._state = ExplorationStatus.STATE_EXPLORING if c.autostart else ExplorationStatus.STATE_PAUSED
        self._message = ""
        self._frontier_cells = 0
        self._centres: list[tuple[float, float]] = []
        self._explored = 0.0
        self._t0 = self.get_clock().now()
        self._moved_at: tuple[float, float, float] | None = None
        self._idle_since: float | None = None  # [s monotonic] since when no view is live
        self._stop = threading.Event()
        group = ReentrantCallbackGroup()
        self.create_subscription(OccupancyGrid, "map", self._on_map, LATCHED)
        self.create_subscription(Odometry, "odom", self._on_odom, SENSOR)
        self.create_subscription(RoomArray, "rooms", self._on_rooms, LATCHED)
        self._cmd_pub = self.create_publisher(Twist, "cmd_vel", RELIABLE)
        self._status_pub = self.create_publisher(ExplorationStatus, "exploration_status", RELIABLE)
        self._marker_pub = self.create_publisher(MarkerArray, "exploration_markers", RELIABLE)
        self._plan = PlanClient(self, "plan_path", callback_group=group)
        self.create_service(Trigger, "pause", self._on_pause, callback_group=group)
        self.create_service(Trigger, "resume", self._on_resume, callback_group=group)
        self.create_timer(1.0 / c.control_rate, self._control)
        self.create_timer(1.0, self._publish_status)
        self._worker = threading.Thread(target=self._run, name="explorer", daemon=True)
        self._worker.start()
        self.get_logger().info("explorer ready, waiting for map, odom and the plan_path service")

    # -- inputs ------------------------------------------------------------------------------
    def _on_map(self, msg: OccupancyGrid) -> None:
        digest = map_digest(msg)
        if digest == self._map_digest:
            return  # the same map again: its clearance map is the one we have
        self._map_digest = digest
        try:
            grid = grid_from_msg(msg)
        except GridError as exc:
            self.get_logger().error(f"map skipped: {exc}", throttle_duration_sec=5.0)
            return
        # Views, re-planning checks and recoveries all keep the monitor's margin.
        cmap = ClearanceMap(grid, self.config.robot_radius + self.config.monitor_margin)
        with self._lock:
            self._grid, self._cmap = grid, cmap
            self._map_version += 1
            self._explored = float((grid.data == 0).sum()) * grid.resolution**2

    def _on_odom(self, msg: Odometry) -> None:
        p = msg.pose.pose
        x, y, yaw = p.position.x, p.position.y, yaw_from_quaternion(p.orientation)
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            self.get_logger().warn("odometry with non-finite values skipped", throttle_duration_sec=5.0)
            return
        with self._lock:
            if self._pose is not None:
                step = math.hypot(x - self._pose[0], y - self._pose[1])
                if step < 1.0:  # a jump is a reset, not travel
                    self._distance += step
            self._pose = (x, y, yaw)

    def _on_rooms(self, msg: RoomArray) -> None:
        self._rooms = (len(msg.rooms), sum(1 for r in msg.rooms if r.confirmed))

    def _on_pause(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        with self._lock:
            if self._state in (ExplorationStatus.STATE_FINISHED, ExplorationStatus.STATE_FAILED):
                resp.success, resp.message = False, "exploration already ended"
                return resp
            self._state = ExplorationStatus.STATE_PAUSED
            self._follower = None
        self._cmd_pub.publish(Twist())
        resp.success, resp.message = True, "paused"
        return resp

    def _on_resume(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        with self._lock:
            if self._state != ExplorationStatus.STATE_PAUSED:
                resp.success, resp.message = False, "not paused"
                return resp
            self._state = ExplorationStatus.STATE_EXPLORING
            self._target, self._backtracking = None, False
        resp.success, resp.message = True, "resumed"
        return resp

    # -- control -----------------------------------------------------------------------------
    def _control(self) -> None:
        with self._lock:
            f, pose = self._follower, self._pose
        if f is None or pose is None:
            return
        cmd = f.command(*pose)
        vx, wz = float(cmd.vx), float(cmd.wz)
        cmap = self._cmap
        if vx > 0 and cmap is not None and not self._arc_clear(cmap, pose, vx, wz, f.path):
            # The pursuit point cuts a corner of the path (it aims past a turn, across the
            # inside of the bend): follow the path itself, slowly, with a short look-ahead.
            close = f.command(*pose, lookahead=self.config.corner_lookahead)
            vx, wz = 0.5 * float(close.vx), 0.5 * float(close.wz)
            if vx > 0 and not self._arc_clear(cmap, pose, vx, wz, f.path):
                vx = 0.0  # turn on the spot until the way ahead is clear
        t = Twist()
        t.linear.x, t.angular.z = vx, wz
        self._cmd_pub.publish(t)
        if cmd.done:
            with self._lock:
                if self._follower is f:
                    self._follower = None
            self._cmd_pub.publish(Twist())

    def _arc_clear(
        self,
        cmap: ClearanceMap,
        pose: tuple[float, float, float],
        vx: float,
        wz: float,
        path: np.ndarray | None = None,
    ) -> bool:
        """Collision monitor (as Nav2's): the arc the command drives over ``monitor_horizon``
        keeps ``monitor_margin`` more than the body radius from every obstacle of the map, or
        only the body radius where it stays within ``path_corridor`` of the path being
        followed (planned with the margin: a few centimetres of tracking error must not stop
        the robot in a doorway), or at least does not get closer to one than the robot is now."""
        # Samples at most half a cell apart along the arc: coarser ones stepped over the one
        # cell, right ahead, where the body no longer fits (hundreds of refused steps at a
        # door frame on the default world).
        length = abs(vx) * self.config.monitor_horizon
        n = max(6, int(math.ceil(length / (0.5 * cmap.grid.resolution))))
        ts = np.linspace(self.config.monitor_horizon / n, self.config.monitor_horizon, n)
        x, y, yaw = pose
        if abs(wz) < 1e-6:
            px, py = x + vx * ts * math.cos(yaw), y + vx * ts * math.sin(yaw)
        else:
            rad = vx / wz
            px = x + rad * (np.sin(yaw + wz * ts) - math.sin(yaw))
            py = y - rad * (np.cos(yaw + wz * ts) - math.cos(yaw))
        clear = cmap.clearance_at(np.column_stack([px, py]))
        need = self.config.robot_radius + self.config.monitor_margin
        if bool((clear >= need).all()):
            return True
        if path is not None and len(path) and bool((clear >= self.config.robot_radius).all()):
            pts = np.column_stack([px, py])
            near = np.hypot(pts[:, None, 0] - path[None, :, 0], pts[:, None, 1] - path[None, :, 1]).min(axis=1)
            if bool(((clear >= need) | (near <= self.config.path_corridor)).all()):
                return True
        now = float(cmap.clearance_at(np.array([[x, y]]))[0])
        return bool(clear.min() >= now)

    def _stop_robot(self, why: str) -> None:
        with self._lock:
            self._follower, self._path = None, None
        self._cmd_pub.publish(Twist())
        self._message = why

    def _request(self, goal: tuple[float, float]) -> PlanPath.Response | None:
        with self._lock:
            pose = self._pose
        if pose is None:
            return None
        # Plans keep ``plan_margin`` more clearance than the body needs, so that tracking
        # errors of the follower do not touch walls; without it when that finds nothing.
        resp = None
        # The first fallback keeps the collision monitor's margin (a path hugging a corner at
        # the bare radius makes the monitor stop); the bare radius is the last resort, for a
        # doorway that noisy jamb cells narrowed below the margin (the monitor lets the body
        # pass within ``path_corridor`` of its path).
        c = self.config
        with self._lock:
            cmap = self._cmap
        start: tuple[float, float] = (pose[0], pose[1])

        def moved(p: tuple[float, float], radius: float) -> tuple[float, float] | None:
            # Closer to an obstacle than this radius allows (a robot that cut a corner, a view
            # chosen on an older map hugging a wall): the nearest point within escape_reach
            # where it fits, rather than a plan with a smaller radius: a bare-radius path past a
            # wall end leaves no room for the map's or the follower's errors.
            if cmap is None or radius <= c.robot_radius or float(cmap.clearance_at(np.array([p]))[0]) >= radius:
                return None
            return escape_point(cmap, p, radius, c.robot_radius, c.escape_reach)

        for radius in (c.robot_radius + c.plan_margin, c.robot_radius + c.monitor_margin, c.robot_radius):
            escape = moved(start, radius)
            resp = self._call(escape or start, moved(goal, radius) or goal, radius)
            if resp is not None and escape is not None and resp.error_code == PlanPath.Response.NONE:
                first = PoseStamped()
                first.header = resp.path.header
                first.pose.position.x, first.pose.position.y = float(start[0]), float(start[1])
                first.pose.orientation.w = 1.0
                resp.path.poses.insert(0, first)
            if resp is None or resp.error_code not in _MARGIN_RETRY or self.config.plan_margin <= 0:
                return resp
        return resp

    def _call(self, start: tuple[float, float], goal: tuple[float, float], radius: float) -> PlanPath.Response | None:
        req = PlanClient.request(start, goal, self.config.frame_id, robot_radius=radius)
        try:
            # The node's executor spins on its own thread: the call only waits.
            return self._plan.call(req, self.config.plan_timeout, spinning=True, cancelled=self._stop.is_set)
        except TimeoutError:
            return None

    def _drive(self, resp: PlanPath.Response, goal: tuple[float, float]) -> None:
        pts = path_from_msg(resp.path)
        with self._lock:
            self._path, self._goal = pts, goal
            self._follower = PathFollower(pts, self._follow)

    def _run(self) -> None:
        while not self._stop.wait(self.config.decide_period):
            try:
                self._decide()
            except Exception as exc:  # noqa: BLE001 - never let a bad input kill exploration
                self._stop_robot(f"decision failed: {type(exc).__name__}: {exc}")
                self.get_logger().error(self._message, throttle_duration_sec=5.0)

    def _decide(self) -> None:
        with self._lock:
            state, grid, cmap, pose = self._state, self._grid, self._cmap, self._pose
            following, path, target = self._follower is not None, self._path, self._target
        if state != ExplorationStatus.STATE_EXPLORING and state != ExplorationStatus.STATE_BACKTRACKING:
            return
        if grid is None or cmap is None or pose is None or not self._plan.ready():
            return
        robot = (pose[0], pose[1])
        front: tuple[list[FrontierCluster], int] | None = None
        if following and path is not None:
            now = time.monotonic()
            if self._moved_at is None or math.hypot(robot[0] - self._moved_at[0], robot[1] - self._moved_at[1]) > 0.05:
                self._moved_at = (robot[0], robot[1], now)
            elif now - self._moved_at[2] > self.config.stuck_time:
                # No progress (the body refuses a move, or the follower dithers): drop the
                # path; the next decision recovers out of the margin and re-plans.
                self._stop_robot("stuck: no progress, backing out and re-planning")
                self.get_logger().warn(self._message, throttle_duration_sec=5.0)
                self._moved_at = None
                self._target, self._backtracking = None, False
                # Back out the way it came (the last stretch driven is free), then decide again.
                yaw = pose[2]
                back = (robot[0] - 0.3 * math.cos(yaw), robot[1] - 0.3 * math.sin(yaw))
                if cmap.points_safe(np.array([back]))[0] or not cmap.points_safe(np.array([robot]))[0]:
                    with self._lock:
                        self._path, self._goal = np.array([robot, back]), back
                        self._follower = PathFollower(self._path, self._recover)
                return
            # Re-plan when the map changed under the rest of the path.
            if not path_is_safe(cmap, path[self._progress(path, robot) :]):
                goal = self._goal
                resp = self._request(goal) if goal is not None else None
                if resp is None or resp.error_code != 0:
                    self._stop_robot(f"re-planning failed: {resp.error_msg if resp else 'planner timeout'}")
                    self._target = None
                else:
                    self._drive(resp, goal)  # type: ignore[arg-type]
            # A view whose frontier is gone is done early. The next view is chosen while the
            # robot drives on: stopping first would cost a standstill per view while the planner
            # answers.
            if target is None or self._backtracking:
                return
            # The same reachable cells as the choice below: with cmap.safe an approach view
            # (frontiers.py) looked explored at once, and was chosen again every decision.
            front = cluster_frontiers(grid, reachable_mask(cmap, robot, self.config.robot_radius), self._front)
            if any(math.hypot(c.view[0] - target.xy[0], c.view[1] - target.xy[1]) <= 1.5 for c in front[0] if c.view):
                return
            self._message = "view explored"
            self._target = target = None
        if target is not None and self._backtracking:
            # Reached the point the view was observed from: try the view again.
            self._backtracking = False
            self._set_state(ExplorationStatus.STATE_EXPLORING)
            resp = self._request(target.xy)
            if resp is not None and resp.error_code == 0 and self._memory.reachable(len(resp.path.poses)):
                self._drive(resp, target.xy)
                return
            if resp is not None and resp.error_code not in _TRANSIENT:
                self._memory.failed(target, robot, time.monotonic())
            self._target = None
            return
        if target is not None:
            # Arrived at the view (the follower finished) and its frontier is still offered.
            if self._memory.visited(target, time.monotonic()):
                self.get_logger().info(f"view {target.id} given up: visited {target.attempts} times, frontier remains")
            self._target = None
        need = self.config.robot_radius + self.config.monitor_margin
        if float(cmap.clearance_at(np.array([robot]))[0]) < need:
            # Inside the safety margin (a corner cut while following): no plan can start here.
            # Recover like Nav2's back-up behaviour: straight to the nearest cell where the robot fits.
            escape = self._escape_point(cmap, robot, need)
            if escape is not None:
                with self._lock:
                    self._path, self._goal = np.array([robot, escape]), escape
                    self._follower = PathFollower(self._path, self._recover)
                self._message = f"recovering: moving {math.hypot(escape[0] - robot[0], escape[1] - robot[1]):.2f} m out of the safety margin"
                return
        if front is None:  # not already clustered above, from the same pose and map
            front = cluster_frontiers(grid, reachable_mask(cmap, robot, self.config.robot_radius), self._front)
        clusters, n_cells = front
        self._frontier_cells = n_cells
        self._centres = [c.centre for c in clusters]
        live = self._memory.update([(c.view, c.cells) for c in clusters if c.view is not None], robot)
        if not live:
            # Only for ``finish_patience``: a doorway half-mapped at this moment can cut the
            # views off for a few sweeps, which must not end the exploration.
            now = time.monotonic()
            if self._idle_since is None:
                self._idle_since = now
            if now - self._idle_since < self.config.finish_patience:
                self._message = "no reachable view: waiting for the map"
                return
            self._stop_robot("no frontier left" if n_cells == 0 or not clusters else "remaining frontiers unreachable")
            self._set_state(ExplorationStatus.STATE_FINISHED)
            self.get_logger().info(f"exploration finished: {self._message}")
            return
        self._idle_since = None
        best = None
        failed: list[View] = []
        now = time.monotonic()
        for v in self._memory.candidates(live, robot, now):
            resp = self._request(v.xy)
            if resp is None or resp.error_code in _TRANSIENT:
                # The planner is not ready (no map yet, busy), its map is older than ours, or
                # the robot's own pose is the problem: not the view's fault.
                why = "planner timeout" if resp is None else resp.error_msg
                self._message = f"waiting for the planner: {why}"
                self.get_logger().warn(self._message, throttle_duration_sec=5.0)
                continue
            if resp.error_code != 0 or not self._memory.reachable(len(resp.path.poses)):
                self.get_logger().info(
                    f"view {v.id} unreachable: {resp.error_msg or f'{len(resp.path.poses)} poses, over the budget'}",
                    throttle_duration_sec=2.0,
                )
                failed.append(v)
                continue
            if best is None or resp.travel_time < best[0].travel_time:
                best = (resp, v)
        if best is not None:
            self._target = best[1]
            self._drive(best[0], best[1].xy)
            self._message = f"view {best[1].id} at ({best[1].xy[0]:.1f}, {best[1].xy[1]:.1f}) m"
            return
        if not failed:
            return  # nothing ready to try (views waiting, or the planner was not ready)
        # Every candidate is unreachable from here: backtrack for the nearest one.
        decision = self._memory.failed(failed[0], robot, now)
        for v in failed[1:]:
            self._memory.failed(v, robot, now)
        if decision.kind == "backtrack" and decision.goal is not None:
            resp = self._request(decision.goal)
            if resp is not None and resp.error_code == 0:
                self._target, self._backtracking = decision.view, True
                self._set_state(ExplorationStatus.STATE_BACKTRACKING)
                self._drive(resp, decision.goal)
                self._message = f"backtracking to where view {decision.view.id} was observed"
                return
        self._message = f"view {decision.view.id}: {decision.kind} after {decision.view.attempts} failed tries"

    @staticmethod
    def _escape_point(
        cmap: ClearanceMap, robot: tuple[float, float], clearance: float, limit: float = 0.6
    ) -> tuple[float, float] | None:
        g = cmap.grid
        r, c = (int(v) for v in g.world_to_cell(*robot))
        if not g.in_bounds(r, c) or cmap.edt[r, c] < 0.5 * g.resolution:
            return None  # outside the map or inside an obstacle: nothing safe to do
        k = int(math.ceil(limit / g.resolution))
        r0, c0 = max(r - k, 0), max(c - k, 0)
        # A few centimetres inside the safe region, not on its edge.
        need = clearance + 0.5 * g.resolution + 0.05  # on the centre-to-centre EDT
        win = cmap.edt[r0 : r + k + 1, c0 : c + k + 1] >= need
        cells = np.argwhere(win)
        if not len(cells):
            return None
        d = np.hypot(cells[:, 0] + r0 - r, cells[:, 1] + c0 - c)
        i = int(np.argmin(d))
        x, y = g.cell_to_world(cells[i, 0] + r0, cells[i, 1] + c0)
        return float(x), float(y)

    @staticmethod
    def _progress(path: np.ndarray, robot: tuple[float, float]) -> int:
        return int(np.argmin(np.hypot(path[:, 0] - robot[0], path[:, 1] - robot[1])))

    def _set_state(self, state: int) -> None:
        with self._lock:
            if self._state not in (ExplorationStatus.STATE_PAUSED,):
                self._state = state

    def _publish_status(self) -> None:
        msg = ExplorationStatus()
        now = self.get_clock().now()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = self.config.frame_id
        with self._lock:
            msg.state = self._state
            goal, explored, dist = self._goal, self._explored, self._distance
            following = self._follower is not None
        msg.frontier_cell_count = int(self._frontier_cells)
        msg.frontier_centres = [Point(x=float(x), y=float(y)) for x, y in self._centres]
        msg.has_goal = bool(goal is not None and following)
        if goal is not None:
            ps = PoseStamped()
            ps.header = msg.header
            ps.pose.position.x, ps.pose.position.y = float(goal[0]), float(goal[1])
            ps.pose.orientation.w = 1.0
            msg.current_goal = ps
        msg.backtracking = bool(self._backtracking)
        ref = self.config.reference_free_area
        msg.coverage = float(min(explored / ref, 1.0)) if ref > 0 else -1.0
        msg.explored_area = float(explored)
        msg.distance_travelled = float(dist)
        msg.rooms_found, msg.rooms_confirmed = self._rooms
        msg.elapsed = float((now - self._t0).nanoseconds * 1e-9)
        msg.message = self._message
        self._status_pub.publish(msg)
        self._marker_pub.publish(exploration_markers(msg))

    def destroy_node(self) -> None:
        self._stop.set()
        self._worker.join(timeout=5.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    # One thread: the decisions run in their own thread, and rclpy's MultiThreadedExecutor
    # cost this node a third of a core in its own dispatch loop (rclpy#1452).
    run_node(ExplorerNode, args, on_exit=lambda node: node._cmd_pub.publish(Twist()))


if __name__ == "__main__":
    main()
