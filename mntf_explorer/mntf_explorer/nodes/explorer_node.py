"""explorer: frontier exploration with backtracking, driving the B1 (paper Sec. IV.C).

Wiring only: the decisions are :class:`mntf_explorer.core.session.ExplorationSession`'s (views
ranked by the planner's travel time, backtracking, the margin ladder, stuck recovery, finish
patience), the collision monitor is :mod:`mntf_explorer.core.monitor`'s. This node converts
``map`` and ``odom`` into the session's events, runs each decision in a worker thread, sending
the session's plan requests to the planner's ``plan_path`` service (PlanClient) and its
answers back, and applies the commands: the pure-pursuit follower (core.follower) on
``cmd_vel`` at ``control_rate``, stops, log lines. ``exploration_status`` and
``exploration_markers`` at 1 Hz. Services ``pause`` and ``resume`` (std_srvs/Trigger); a
pause while a plan is in flight voids that decision. Times are the node clock's (sim time
under ``use_sim_time``).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, replace

from geometry_msgs.msg import Point, PoseStamped, Twist
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from mntf_client import PlanClient
from mntf_common.conversions import grid_from_msg, map_digest, yaw_from_quaternion
from mntf_common.core.health import Health, Level, RateMeter, stream_health, summary
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import GridError, TransformError
from mntf_common.params import declare_config, param, watch_config
from mntf_common.qos import LATCHED, RELIABLE, SENSOR
from mntf_common.spinning import run_node
from mntf_common.tf import TfListener
from mntf_explorer.conversions import answer_from_msg, exploration_markers
from mntf_explorer.core.explorer import ExplorerOptions
from mntf_explorer.core.follower import FollowerOptions, PathFollower
from mntf_explorer.core.frontiers import FrontierOptions
from mntf_explorer.core.monitor import MonitorOptions, monitored_command
from mntf_explorer.core.session import (
    ACTIVE,
    Command,
    Decision,
    ExplorationSession,
    Follow,
    Log,
    Phase,
    PlanAnswer,
    PlanRequest,
    SessionOptions,
    Stop,
)
from mntf_msgs.msg import ExplorationStatus, RoomArray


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
    stall_time: float = param(
        900.0,
        "Less than stall_gain of free area newly mapped in this long of exploring ends exploration (0: never) [s]",
        lo=0.0,
        hi=86400.0,
    )
    stall_gain: float = param(10.0, "Free area the map must gain within stall_time [m^2]", lo=0.0, hi=1.0e6)
    stuck_time: float = param(6.0, "Following without 5 cm of progress this long means stuck [s]", lo=0.5, hi=600.0)
    frame_id: str = param("map", "Frame of the map and of the plans")
    dbscan_eps: float = param(0.3, "DBSCAN neighbourhood radius of frontier cells [m]", lo=0.01, hi=10.0)
    dbscan_min_samples: int = param(6, "DBSCAN core-point neighbours [1]", lo=1, hi=1000)
    min_cluster_cells: int = param(
        15,
        "Frontier clusters with fewer cells are visited only when no larger one is left (15: 0.75 m; explore_lite's "
        "min_frontier_size is 0.5 m) [1]",
        lo=1,
        hi=100000,
    )
    small_cluster_cells: int = param(
        5,
        "Smallest frontier cluster visited before exploration ends (DBSCAN noise regrouped; a doorway seen at a "
        "slant leaves a short frontier; 0: none below min_cluster_cells) [1]",
        lo=0,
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
    max_visits: int = param(2, "Visits after which a view whose frontier stays is given up [1]", lo=1, hi=100)
    arrival_dwell: float = param(
        2.0, "At a view, time for the map to show it before its frontier counts as staying [s]", lo=0.0, hi=60.0
    )
    retry_period: float = param(10.0, "A view that failed is not tried again for this long [s]", lo=0.0, hi=3600.0)
    given_up_overlap: float = param(
        0.5,
        "Share of a new view's frontier cells within match_distance of a given-up view's that gives it up too [1]",
        lo=0.0,
        hi=1.0,
    )
    candidates: int = param(6, "Nearest views the planner is asked about per decision [1]", lo=1, hi=100)
    lookahead: float = param(FollowerOptions.lookahead, "Pure-pursuit lookahead [m]", lo=0.05, hi=5.0, dynamic=True)
    corner_lookahead: float = param(
        MonitorOptions.corner_lookahead,
        "Lookahead where the commanded arc passes within the monitor's margin [m]",
        lo=0.02,
        hi=5.0,
        dynamic=True,
    )
    tight_speed: float = param(
        MonitorOptions.tight_speed,
        "Forward speed at most where the commanded arc passes within the monitor's margin [m/s]",
        lo=0.02,
        hi=3.0,
        dynamic=True,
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
    rank_views: str = param(
        "time", "Next view: time (least predicted travel time, the paper's) or length (shortest path)"
    )
    neural_only: bool = param(
        True,
        "Ask views of the networks alone: a rollout that does not arrive makes the view unreachable (backtracking)",
    )


NODE_CONFIG = ExplorerNodeConfig
RANKINGS = ("time", "length")


def session_options(c: ExplorerNodeConfig) -> SessionOptions:
    base = SessionOptions()
    return SessionOptions(
        robot_radius=c.robot_radius,
        plan_margin=c.plan_margin,
        monitor_margin=c.monitor_margin,
        escape_reach=c.escape_reach,
        finish_patience=c.finish_patience,
        stall_time=c.stall_time,
        stall_gain=c.stall_gain,
        stuck_time=c.stuck_time,
        arrival_dwell=c.arrival_dwell,
        frontier=FrontierOptions(
            c.dbscan_eps,
            c.dbscan_min_samples,
            c.min_cluster_cells,
            c.view_search,
            c.min_unknown_width,
            c.approach_views,
            c.small_cluster_cells,
        ),
        views=ExplorerOptions(
            match_distance=c.match_distance,
            max_path_points=c.max_path_points,
            max_attempts=c.max_attempts,
            max_visits=c.max_visits,
            reached_tolerance=c.goal_tolerance + 0.1,
            candidates=c.candidates,
            retry_period=c.retry_period,
            given_up_overlap=c.given_up_overlap,
        ),
        follow=FollowerOptions(
            lookahead=c.lookahead,
            max_vx=c.max_vx,
            max_wz=c.max_wz,
            goal_tolerance=c.goal_tolerance,
            turn_in_place=c.turn_in_place,
        ),
        recover=replace(base.recover, max_wz=c.max_wz),
        neural_only=c.neural_only,
        rank_views=c.rank_views if c.rank_views in RANKINGS else "time",
    )


def monitor_options(c: ExplorerNodeConfig) -> MonitorOptions:
    return MonitorOptions(
        robot_radius=c.robot_radius,
        margin=c.monitor_margin,
        horizon=c.monitor_horizon,
        path_corridor=c.path_corridor,
        corner_lookahead=c.corner_lookahead,
        tight_speed=c.tight_speed,
    )


class ExplorerNode(Node):
    def __init__(self) -> None:
        super().__init__("explorer")
        self.config = c = declare_config(self, ExplorerNodeConfig)
        if c.rank_views not in RANKINGS:
            self.get_logger().error(f"rank_views '{c.rank_views}' is not one of {', '.join(RANKINGS)}: using time")
        self._lock = threading.Lock()  # guards the session and the follower
        self.session = ExplorationSession(session_options(c), autostart=c.autostart)
        self._monitor = monitor_options(c)
        self._follower: PathFollower | None = None
        self._logged: dict[str, float] = {}  # [s monotonic] last line per Log key
        watch_config(self, ExplorerNodeConfig, lambda: self.config, self._reconfigure)
        self._map_digest = ""
        self._rooms = (0, 0)
        self._t0 = self.get_clock().now()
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
        self.odom_rate, self.map_rate = RateMeter(), RateMeter()
        self.tf = TfListener(self)
        self._last_status: ExplorationStatus | None = None
        Diagnostics(self, self._health)
        self._map_msg: OccupancyGrid | None = None  # the latest map, not yet taken
        self._map_lock = threading.Lock()  # guards only the hand-over of _map_msg
        self._map_event = threading.Event()
        self._map_worker = threading.Thread(target=self._maps, name="explorer_maps", daemon=True)
        self._map_worker.start()
        self._worker = threading.Thread(target=self._run, name="explorer", daemon=True)
        self._worker.start()
        self.get_logger().info("explorer ready, waiting for map, odom and the plan_path service")

    def _reconfigure(self, c: ExplorerNodeConfig) -> None:
        """Speeds and margins for the next path followed (the monitor's margin from the next map)."""
        with self._lock:
            self.session.reconfigure(session_options(c))
            self._monitor = monitor_options(c)
            self.config = c

    def _now(self) -> float:
        return float(self.get_clock().now().nanoseconds) * 1e-9

    # -- inputs ------------------------------------------------------------------------------
    def _on_map(self, msg: OccupancyGrid) -> None:
        # Only handed on: the clearance map of a large map takes longer than a control period,
        # and on this (single-threaded) executor it would hold back the control timer, so that
        # the simulator or the B1 stops the body for want of commands.
        self.map_rate.tick()
        with self._map_lock:
            self._map_msg = msg
        self._map_event.set()

    def _maps(self) -> None:
        """The map thread: the latest map's clearance built outside the lock, then swapped in."""
        while not self._stop.is_set():
            if not self._map_event.wait(0.2):
                continue
            self._map_event.clear()
            with self._map_lock:  # a map that comes now is kept for the next turn, never lost
                msg, self._map_msg = self._map_msg, None
            if msg is None:
                continue
            try:
                self._take_map(msg)
            except Exception as exc:  # noqa: BLE001 - a bad map must not end the map thread
                self.get_logger().error(f"map skipped: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)

    def _take_map(self, msg: OccupancyGrid) -> None:
        digest = map_digest(msg)
        if digest == self._map_digest:
            return  # the same map again: its clearance map is the one we have
        self._map_digest = digest
        try:
            grid = grid_from_msg(msg)
        except GridError as exc:
            self.get_logger().error(f"map skipped: {exc}", throttle_duration_sec=5.0)
            return
        cmap = self.session.clearance(grid)
        with self._lock:
            self.session.on_map(grid, cmap)

    def _on_odom(self, msg: Odometry) -> None:
        self.odom_rate.tick()
        p = msg.pose.pose
        x, y, yaw = p.position.x, p.position.y, yaw_from_quaternion(p.orientation)
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            self.get_logger().warn("odometry with non-finite values skipped", throttle_duration_sec=5.0)
            return
        x, y, yaw = self._in_map(msg, x, y, yaw)
        with self._lock:
            self.session.on_pose(x, y, yaw)

    def _in_map(self, msg: Odometry, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """The odometry pose in the map frame: through tf's ``map -> odom`` (the mapper's
        identity, or a localization node's), at the message's stamp, else the latest; with
        none on tf the odometry frame is taken as the map, with a throttled warning."""
        odom_frame = msg.header.frame_id.lstrip("/")
        if not odom_frame or odom_frame == self.config.frame_id:
            return x, y, yaw
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        try:
            try:
                m = self.tf.buffer.lookup(self.config.frame_id, odom_frame, stamp)
            except TransformError:
                m = self.tf.buffer.lookup(self.config.frame_id, odom_frame)
        except TransformError as exc:
            self.get_logger().warn(
                f"no {self.config.frame_id} -> {odom_frame} on tf ({exc}): odometry taken as the map frame",
                throttle_duration_sec=10.0,
            )
            return x, y, yaw
        mx, my = m.apply(x, y)
        return mx, my, yaw + m.yaw

    def _on_rooms(self, msg: RoomArray) -> None:
        self._rooms = (len(msg.rooms), sum(1 for r in msg.rooms if r.confirmed))

    def _on_pause(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        with self._lock:
            resp.success, resp.message, cmds = self.session.pause()
            self._apply(cmds)
        return resp

    def _on_resume(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        with self._lock:
            resp.success, resp.message = self.session.resume()
        return resp

    # -- commands ----------------------------------------------------------------------------
    def _apply(self, cmds: list[Command]) -> None:
        """Carry out the session's commands (called with the lock held)."""
        for cmd in cmds:
            if isinstance(cmd, Follow):
                self._follower = PathFollower(cmd.path, cmd.options)
            elif isinstance(cmd, Stop):
                self._follower = None
                self._cmd_pub.publish(Twist())
            elif isinstance(cmd, Log):
                now = time.monotonic()
                if now - self._logged.get(cmd.key, -math.inf) >= 2.0:
                    self._logged[cmd.key] = now
                    # One call site per severity: rclpy refuses a call site whose severity changes.
                    if cmd.level == "warn":
                        self.get_logger().warn(cmd.text)
                    else:
                        self.get_logger().info(cmd.text)

    def _control(self) -> None:
        with self._lock:
            f, pose, cmap, opts = self._follower, self.session.pose, self.session.cmap, self._monitor
        if f is None or pose is None:
            return
        vx, wz, done = monitored_command(f, pose, cmap, opts)
        t = Twist()
        t.linear.x, t.angular.z = vx, wz
        self._cmd_pub.publish(t)
        if done:
            with self._lock:
                if self._follower is f:
                    self._follower = None
                    self.session.on_arrived()
            self._cmd_pub.publish(Twist())

    # -- decisions ---------------------------------------------------------------------------
    def _step(self, decision: Decision, answer: PlanAnswer | None) -> PlanRequest | None:
        """Advance the decision by one answer; at its end apply its commands, under the same
        lock as a pause, so that nothing it returns runs after the pause."""
        with self._lock:
            try:
                return decision.send(answer)
            except StopIteration as end:
                self._apply(end.value)
                return None

    def _call(self, req: PlanRequest) -> PlanAnswer | None:
        msg = PlanClient.request(
            req.start, req.goal, self.config.frame_id, robot_radius=req.radius, neural_only=req.neural_only
        )
        try:
            # The node's executor spins on its own thread: the call only waits.
            resp = self._plan.call(msg, self.config.plan_timeout, spinning=True, cancelled=self._stop.is_set)
        except TimeoutError:
            return None
        return answer_from_msg(resp)

    def _run(self) -> None:
        while not self._stop.wait(self.config.decide_period):
            try:
                if not self._plan.ready():
                    continue
                # Clustering the frontiers is the slow part of a decision: outside the lock,
                # which the control timer takes ten times a second.
                with self._lock:
                    s = self.session
                    grid, cmap, pose = (s.grid, s.cmap, s.pose) if s.active else (None, None, None)
                prepared = None
                if grid is not None and cmap is not None and pose is not None:
                    prepared = s.frontiers(grid, cmap, pose)
                with self._lock:
                    decision = self.session.decide(self._now(), prepared)
                req = self._step(decision, None)
                while req is not None and not self._stop.is_set():
                    req = self._step(decision, self._call(req))
            except Exception as exc:  # noqa: BLE001 - never let a bad input kill exploration
                why = f"decision failed: {type(exc).__name__}: {exc}"
                with self._lock:
                    self._apply([self.session.stop(why)])
                self.get_logger().error(why, throttle_duration_sec=5.0)

    # -- status ------------------------------------------------------------------------------
    def _publish_status(self) -> None:
        msg = ExplorationStatus()
        now = self.get_clock().now()
        msg.header.stamp = now.to_msg()
        msg.header.frame_id = self.config.frame_id
        with self._lock:
            s = self.session
            msg.state = int(s.phase)
            goal, explored, dist = s.goal, s.explored, s.distance
            following = self._follower is not None
            msg.frontier_cell_count = int(s.frontier_cells)
            msg.frontier_centres = [Point(x=float(x), y=float(y)) for x, y in s.centres]
            msg.backtracking = bool(s.backtracking)
            msg.message = s.message
            msg.view_choices = s.view_choices
            msg.view_choices_time_not_length = s.view_choices_time_not_length
            msg.neural_only_plans = s.neural_only_plans
            msg.neural_failures = s.neural_failures
            msg.backtracks = s.backtracks
            msg.views_given_up = s.given_up
            msg.views_to_grid = s.to_grid
        msg.has_goal = bool(goal is not None and following)
        if goal is not None:
            ps = PoseStamped()
            ps.header = msg.header
            ps.pose.position.x, ps.pose.position.y = float(goal[0]), float(goal[1])
            ps.pose.orientation.w = 1.0
            msg.current_goal = ps
        ref = self.config.reference_free_area
        msg.coverage = float(min(explored / ref, 1.0)) if ref > 0 else -1.0
        msg.explored_area = float(explored)
        msg.distance_travelled = float(dist)
        msg.rooms_found, msg.rooms_confirmed = self._rooms
        msg.elapsed = float((now - self._t0).nanoseconds * 1e-9)
        self._status_pub.publish(msg)
        self._marker_pub.publish(exploration_markers(msg))
        self._last_status = msg

    def _health(self) -> list[Health]:
        """Thresholds (docs/diagnostics.md): ERROR when exploration failed or odometry stopped
        for 1 s while exploring; WARN while map or odometry never came."""
        st = self._last_status
        phase = Phase(st.state) if st is not None else Phase.IDLE
        active = phase in ACTIVE
        parts = []
        if phase == Phase.FAILED:
            parts.append((Level.ERROR, f"exploration failed: {st.message if st is not None else ''}"))
        odom_level, odom_msg = stream_health("odom", self.odom_rate, 0.0, 1.0)
        if odom_level == Level.WARN or (active and odom_level == Level.ERROR):
            parts.append((odom_level, odom_msg))
        if self.map_rate.age() is None:
            parts.append((Level.WARN, "waiting for map"))
        level, message = summary(parts)
        values: dict[str, object] = {"phase": phase.name.lower()}
        if st is not None:
            values.update(
                coverage=st.coverage,
                explored_area_m2=st.explored_area,
                distance_m=st.distance_travelled,
                rooms_found=st.rooms_found,
                rooms_confirmed=st.rooms_confirmed,
                neural_only_plans=st.neural_only_plans,
                neural_failures=st.neural_failures,
                backtracks=st.backtracks,
                views_given_up=st.views_given_up,
            )
        values["odometry_per_s"] = self.odom_rate.rate()
        return [Health.of("exploration", level, message, values)]

    def destroy_node(self) -> None:
        self._stop.set()
        self._worker.join(timeout=5.0)
        self._map_worker.join(timeout=5.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    # One thread: the decisions run in their own thread, and rclpy's MultiThreadedExecutor
    # cost this node a third of a core in its own dispatch loop (rclpy#1452).
    run_node(ExplorerNode, args, on_exit=lambda node: node._cmd_pub.publish(Twist()))


if __name__ == "__main__":
    main()
