"""planner: serves mntf_msgs/srv/PlanPath, nav_msgs/srv/GetPlan and Nav2's
nav2_msgs/action/ComputePathToPose (paper Sec. IV.D).

Wiring only. Two sources of rooms and networks:

- a map bundle (parameter ``bundle`` at start, or the ``load_map`` service): the bundle's map,
  rooms, graph and checkpoints; live ``map`` messages are then ignored;
- live (no bundle): ``map``, ``room_labels``, ``rooms``, ``nav_graph`` from the segmenter and
  ``subnetwork_status`` from the trainer, which names each learning or trained subnetwork's
  latest weights by their SHA-256 (the best weights so far, Sec. IV.D). Weights not held yet
  are fetched with the trainer's ``get_weights`` service, their digest checked, and kept in
  ``weights_dir`` under names the planner chooses: no path from a message is ever opened, and
  trainer and planner share nothing but the DDS domain. A background thread fetches and
  rebuilds the roadmap at most every ``rebuild_period`` seconds when an input changed, and
  spends at most ``max_busy`` of wall time rebuilding (mntf_common.core.pacing).

Either way the core's state is swapped in one assignment; requests in flight keep the state
they started with. Request poses in another frame than ``frame_id`` are transformed with tf
(``/tf``, ``/tf_static``), TF_ERROR when no transform exists. ``compute_path_to_pose`` (what
Nav2's behaviour trees and nav2_simple_commander call) plans from the goal's ``start`` or, with
``use_start`` false, from the robot's pose (``frame_id -> robot_base_frame`` on tf, at most
``transform_tolerance`` old); each goal plans on its own thread, so a cancel is answered
while it runs and its result is dropped. A goal with non-finite coordinates is rejected; an
unknown ``planner_id`` aborts with INVALID_PLANNER; the planner's codes above 208 are reported
as the Nav2 code a tree treats the same way (``core.codes.nav2_code``) with the planner's own
code name in ``error_msg``. Callbacks are reentrant on a multi-threaded executor, so many clients are
served at once. ``save_map`` writes the current state as a bundle.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
import time
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import PoseStamped
from nav2_msgs.action import ComputePathToPose
from nav_msgs.msg import OccupancyGrid
from nav_msgs.msg import Path as PathMsg
from nav_msgs.srv import GetPlan
from rclpy.action.server import ActionServer, CancelResponse, GoalResponse, ServerGoalHandle
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.lifecycle import LifecycleState, TransitionCallbackReturn
from rclpy.task import Future

from mntf_common.conversions import grid_digest, grid_from_msg, map_digest, path_to_msg, pose_xy
from mntf_common.core.health import Health, Latencies, Level, RateMeter, summary
from mntf_common.core.heap import HeapTrimmer, map_large_allocations, resident_memory
from mntf_common.core.pacing import Pacer
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import GridError, TransformError
from mntf_common.lifecycle import ManagedNode
from mntf_common.params import declare_config, param, watch_config
from mntf_common.qos import LATCHED, RELIABLE, SERVICE
from mntf_common.spinning import run_node
from mntf_common.tf import TfListener
from mntf_fields.core.cache import TABLE_DTYPES, CacheOptions, LazyCache
from mntf_msgs.msg import NavGraph, RoomArray, RoomLabels, SubnetworkStatusArray
from mntf_msgs.srv import GetWeights, LoadMap, PlanPath, SaveMap
from mntf_planner.conversions import layout_from_msgs
from mntf_planner.core.bundle import BundleContent, load_bundle, save_bundle
from mntf_planner.core.codes import PlanErrorCode, nav2_code
from mntf_planner.core.hierarchical import (
    RoadmapOptions,
    RoomBoxes,
    RoomLayout,
    SegmentStore,
    SubnetField,
    roadmap_edges,
)
from mntf_planner.core.models import FieldLoader, load_fields, table_pool
from mntf_planner.core.planner import Planner, PlannerOptions, PlanOutcome
from mntf_planner.core.weights import WeightStore
from mntf_planner.errors import (
    BundleError,
    BundleNotFound,
    IncompatibleModel,
    PlanningError,
    RefusedPath,
    WeightsRefused,
    WrongFrame,
)

# SubnetworkStatus.STATE_TRAINING and STATE_TRAINED: networks are planned on while they learn
# (their best weights so far, Sec. IV.D); finished ones are those that stopped improving.
_USABLE = (1, 2)


@dataclass(frozen=True)
class PlannerNodeConfig:
    robot_radius: float = param(
        ROBOT_RADIUS, "Robot disc radius used to validate paths [m]", lo=0.0, hi=3.0, dynamic=True
    )
    nominal_speed: float = param(
        1.0, "Speed converting path length to travel time [m/s]", lo=0.01, hi=10.0, dynamic=True
    )
    timeout: float = param(5.0, "Default per-request planning time limit [s]", lo=0.01, hi=600.0, dynamic=True)
    smooth: bool = param(True, "Shortcut paths where the clearance check allows")
    frame_id: str = param("map", "Frame the planner plans in; requests in other frames are refused")
    worker_threads: int = param(
        1, "Threads serving requests (more than 1: concurrently, with rclpy's MultiThreadedExecutor)", lo=1, hi=64
    )
    bundle: str = param("", "Map bundle directory loaded at start (empty: follow the live map, rooms and trainer)")
    mode: str = param("mntf", "mntf: hierarchical neural planning where networks exist; fmm: whole-grid FMM only")
    require_graph: bool = param(False, "Answer EMPTY_GRAPH while no rooms are known instead of planning on the grid")
    grid_coarse_cells: int = param(
        2_000_000,
        "Grid answers whose start reaches a box of more cells are planned on 2 x 2 blocks first "
        "(a quarter of the solver's memory, paths near the shortest) [cells]; 0: always on the grid's own cells",
        lo=0,
        hi=2**31 - 1,
        dynamic=True,
    )
    cache_resolution: float = param(0.10, "Spacing of each network's encoder grid cache [m]", lo=0.02, hi=1.0)
    cache_dtype: str = param("float16", "Precision of the encoder caches: float16 (half the memory) or float32")
    cache_budget: float = param(
        256.0,
        "Encoder cache memory held at once [MB]; the least recently used are dropped and rebuilt "
        "on their next use (0: every cache built at load and kept)",
        lo=0.0,
        hi=65536.0,
    )
    rollout_step: float = param(0.20, "Gradient rollout step of planning queries [m]", lo=0.01, hi=0.5)
    rebuild_period: float = param(2.0, "Least time between roadmap rebuilds from live inputs [s]", lo=0.1, hi=600.0)
    max_busy: float = param(
        0.5,
        "Most share of wall time spent rebuilding the roadmap: after a rebuild of t s the next waits t (1 - s) / s [1]",
        lo=0.05,
        hi=1.0,
    )
    device: str = param("cpu", "Torch device used to evaluate networks into caches (cpu or cuda)")
    weights_dir: str = param(
        "",
        "Directory keeping the subnetwork weights fetched from the trainer's get_weights "
        "(empty: a temporary directory of the planner's own, removed at exit)",
    )
    weights_timeout: float = param(
        10.0, "Longest wait for one get_weights answer before trying again later [s]", lo=0.1, hi=600.0
    )
    save_root: str = param("", "save_map writes bundles only inside this directory (empty: anywhere)")
    robot_base_frame: str = param(
        "base_link", "Robot frame whose tf pose starts a ComputePathToPose goal with use_start false"
    )
    transform_tolerance: float = param(
        1.0, "Oldest robot pose on tf a ComputePathToPose goal may start from [s]", lo=0.01, hi=60.0, dynamic=True
    )
    autostart: bool = param(
        True,
        "Configure and activate at start; false: stay unconfigured until a lifecycle manager "
        "(nav2_lifecycle_manager) drives the transitions",
    )
    planner_ids: tuple[str, ...] = param(
        ("mntf", "GridBased"), "ComputePathToPose planner_id values served (empty planner_id: always)"
    )


NODE_CONFIG = PlannerNodeConfig


def _input_signature(key: str, msg: Any) -> object:
    """What of an input the roadmap is built from (``_rebuild_live``, ``layout_from_msgs``)."""
    if key == "map":
        return map_digest(msg)
    if key == "subnetwork_status":
        return tuple((s.id, s.weights_sha256) for s in msg.subnetworks if s.state in _USABLE and s.weights_sha256)
    if key == "room_labels":
        return grid_digest(msg.info, msg.data, np.uint16)
    if key == "rooms":
        return tuple((r.id, r.subnetwork_id) for r in msg.rooms)
    if key == "nav_graph":
        # Door positions only: the edge weights change with every prediction and the roadmap
        # computes its own from the trained fields.
        return tuple((n.id, n.position.x, n.position.y, tuple(n.room_ids)) for n in msg.nodes)
    return None


def _warm(caches: list[LazyCache], stop: threading.Event) -> None:
    """Fill each cache's pool with its tiles, in order, while it has free pages."""
    for c in caches:
        if stop.is_set():
            return
        c.pool.warm([c], stop)


class PlannerNode(ManagedNode):
    def __init__(self) -> None:
        super().__init__("planner")
        self.config = declare_config(self, PlannerNodeConfig)
        c = self.config
        if c.mode not in ("mntf", "fmm"):
            self.get_logger().error(f"mode '{c.mode}' is not one of mntf, fmm: using mntf")
        if c.cache_dtype not in TABLE_DTYPES:
            self.get_logger().error(
                f"cache_dtype '{c.cache_dtype}' is not one of {', '.join(TABLE_DTYPES)}: using float16"
            )
        self._cache = CacheOptions(
            c.cache_resolution, c.cache_dtype if c.cache_dtype in TABLE_DTYPES else "float16", c.cache_budget
        )
        self._planner = Planner(
            PlannerOptions(
                c.robot_radius,
                c.nominal_speed,
                c.timeout,
                c.smooth,
                roadmap=RoadmapOptions(
                    rollout_step=c.rollout_step, meet_distance=1.5 * c.rollout_step, smooth=c.smooth
                ),
                require_graph=c.require_graph,
                grid_coarse_cells=c.grid_coarse_cells,
            )
        )
        watch_config(self, PlannerNodeConfig, lambda: self.config, self._reconfigure)
        self._lock = threading.Lock()
        self._build_lock = threading.Lock()  # one roadmap build at a time (worker or save_map)
        self._inputs: dict[str, Any] = {}
        self._signatures: dict[str, object] = {}
        # The last room layout, its rooms' boxes and what they were made from (the signatures
        # of the labels, rooms and graph, the map's geometry): rebuilds follow every map, the
        # segmenter's output changes far less often, and each conversion scans the whole map.
        self._layout: tuple[object, RoomLayout, RoomBoxes] | None = None
        self._fresh = threading.Event()
        self._stop = threading.Event()
        self._bundle_mode = False
        self._bundle_path: Path | None = None  # the bundle being served, never saved over
        self._checkpoints: dict[int, Path] = {}  # of the roadmap being served
        self._fields = FieldLoader(self._cache, c.device)
        self._warm_stop = threading.Event()  # ends the table warm-up of the bundle served
        # Roadmap builds, for /diagnostics: duration of the last one, and when the map it was
        # built from arrived (monotonic s) against the latest map.
        self._build_s: float | None = None
        self._builds = 0  # roadmaps built from live inputs
        self._roadmap_map_at: float | None = None
        self._latest_map_at: float | None = None
        self._own_weights_dir = not c.weights_dir
        self._weights = WeightStore(Path(c.weights_dir or tempfile.mkdtemp(prefix="mntf_planner_weights_")).resolve())
        self._map_group = MutuallyExclusiveCallbackGroup()
        # Answers of get_weights arrive on the executor while the roadmap thread waits for them.
        self._weights_client = self.create_client(
            GetWeights, "get_weights", qos_profile=SERVICE, callback_group=MutuallyExclusiveCallbackGroup()
        )
        self._service_group = ReentrantCallbackGroup()
        for topic, mtype in (
            ("map", OccupancyGrid),
            ("room_labels", RoomLabels),
            ("rooms", RoomArray),
            ("nav_graph", NavGraph),
        ):
            self.create_subscription(mtype, topic, partial(self._take, topic), LATCHED, callback_group=self._map_group)
        self.create_subscription(
            SubnetworkStatusArray,
            "subnetwork_status",
            lambda m: self._take("subnetwork_status", m),
            RELIABLE,
            callback_group=self._map_group,
        )
        self._path_pub = self.create_publisher(PathMsg, "plan", RELIABLE)
        self.create_service(
            PlanPath, "plan_path", self._on_plan_path, qos_profile=SERVICE, callback_group=self._service_group
        )
        self.create_service(
            GetPlan, "get_plan", self._on_get_plan, qos_profile=SERVICE, callback_group=self._service_group
        )
        self.create_service(
            SaveMap, "save_map", self._on_save_map, qos_profile=SERVICE, callback_group=self._service_group
        )
        self.create_service(
            LoadMap, "load_map", self._on_load_map, qos_profile=SERVICE, callback_group=self._service_group
        )
        self.tf = TfListener(self)
        self._wake = self.create_guard_condition(lambda: None)  # a goal's plan finished
        self._action = ActionServer(
            self,
            ComputePathToPose,
            "compute_path_to_pose",
            execute_callback=self._execute_compute_path,
            goal_callback=self._on_action_goal,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=self._service_group,
        )
        self._serving = False  # active: plans are answered
        self._stats_lock = threading.Lock()
        self.latencies = Latencies()
        self.outcomes: dict[str, int] = {}  # PlanErrorCode name -> answers
        self.internal_errors = RateMeter(window=60.0)
        Diagnostics(self, self._health)
        self._worker = threading.Thread(target=self._run, name="roadmap", daemon=True)
        self._worker.start()
        if c.autostart:
            # No lifecycle manager (mntf launch, the launch file): up to active now; a failed
            # configure stops the node with the reason (run_node exits with code 2).
            self.autostart()

    # -- lifecycle (managed node: Nav2's lifecycle_manager, or autostart) ---------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        c = self.config
        if c.bundle:
            try:
                rooms, nets = self._load_bundle(c.bundle)
            except BundleError as exc:
                self.configure_error = f"bundle '{c.bundle}' not loaded: {exc}"
                self.get_logger().error(f"configure failed: {self.configure_error}")
                return TransitionCallbackReturn.FAILURE
            self.get_logger().info(f"bundle {c.bundle}: {rooms} rooms, {nets} subnetworks")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._serving = True
        c = self.config
        self.get_logger().info(
            f"planner ready (robot radius {c.robot_radius:.2f} m, mode {c.mode})"
            + ("" if self._bundle_mode or self._planner.grid is not None else ", waiting for a map")
        )
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._serving = False
        self.get_logger().info("planner inactive: plans are refused until it is activated again")
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Release the bundle and the roadmap; the next configure loads them again."""
        self._serving = False
        self._warm_stop.set()
        with self._build_lock:
            self._planner = Planner(self._planner.options)
            self._bundle_mode = False
            self._bundle_path = None
            self._checkpoints = {}
            self._fields.clear()
            self._signatures.clear()
            self._layout = None
        self._fresh.set()  # live inputs kept: the next roadmap is built from them
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._serving = False
        return TransitionCallbackReturn.SUCCESS

    def _not_serving(self) -> str:
        """Why a request is refused while the node is not active ("" when it is)."""
        if self._serving:
            return ""
        return f"the planner is not active (lifecycle state '{self.lifecycle_state}')"

    def _reconfigure(self, c: PlannerNodeConfig) -> None:
        self._planner.set_options(
            replace(
                self._planner.options,
                robot_radius=c.robot_radius,
                timeout=c.timeout,
                nominal_speed=c.nominal_speed,
                grid_coarse_cells=c.grid_coarse_cells,
            )
        )
        self.config = c

    # -- inputs ------------------------------------------------------------------------------
    def _take(self, key: str, msg: object) -> None:
        if self._bundle_mode:
            return
        # Only what the roadmap is built from counts: the same map again, or a status whose
        # losses moved but whose trained networks did not, needs no rebuild.
        sig = _input_signature(key, msg)
        grid = None
        if key == "map":
            try:
                grid = grid_from_msg(msg)
            except GridError as exc:
                self.get_logger().error(f"map skipped: {exc}", throttle_duration_sec=5.0)
                return
        with self._lock:
            if sig is not None and self._signatures.get(key) == sig:
                self._inputs[key] = msg
                return
            self._inputs[key] = msg
            self._signatures[key] = sig
            if grid is not None:
                # Requests are checked on the latest map at once, whatever the roadmap's age;
                # under the lock, so a rebuild reads no map the planner has not been given.
                first = self._planner.grid is None
                self._planner.set_map(grid)
                self._inputs["grid"] = grid  # the rebuild's too: one parse, one clearance map
                self._latest_map_at = self._inputs["map_at"] = time.monotonic()
                if first:
                    self.get_logger().info(f"map received: {grid.cols} x {grid.rows} cells at {grid.resolution} m")
        self._fresh.set()

    def _run(self) -> None:
        pacer = Pacer(self.config.rebuild_period, self.config.max_busy)
        heap = HeapTrimmer()  # a rebuild's map-sized temporaries would stay resident
        while not self._stop.is_set():
            if not self._fresh.wait(0.5):
                continue
            pacer.period, pacer.max_busy = self.config.rebuild_period, self.config.max_busy  # reconfigured
            wait = pacer.wait(time.monotonic())
            if wait > 0 and self._stop.wait(wait):
                return
            self._fresh.clear()
            if self._bundle_mode or self.config.mode == "fmm":
                continue
            t = time.monotonic()
            try:
                self._fetch_weights()
                with self._build_lock:
                    built = self._rebuild_live()
                if built:
                    heap.trim()
                    # Waiting for missing inputs is no rebuild: build as they come.
                    pacer.done(t, time.monotonic())
            except Exception as exc:  # noqa: BLE001 - a bad input must not stop the planner
                self.get_logger().error(f"roadmap not rebuilt: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)

    def _rebuild_live(self) -> bool:
        """Build the roadmap from the latest inputs; False when some are missing or a bundle
        was loaded meanwhile."""
        with self._lock:
            inp = dict(self._inputs)
            sigs = tuple(self._signatures.get(k) for k in ("room_labels", "rooms", "nav_graph"))
        m, labels, rooms, graph = (inp.get(k) for k in ("map", "room_labels", "rooms", "nav_graph"))
        if m is None or labels is None or rooms is None or graph is None:
            return False
        t0 = time.perf_counter()
        grid = inp["grid"] if inp.get("grid") is not None else grid_from_msg(m)
        key = (sigs, grid.data.shape, grid.resolution, grid.origin_x, grid.origin_y)
        last = self._layout
        if last is not None and last[0] == key:
            layout, boxes = last[1], last[2]
        else:
            # The conversions hold map-sized arrays: never beside a request's whole-map solve.
            with self._planner.map_work():
                layout = layout_from_msgs(labels, rooms, graph, grid)
                boxes = RoomBoxes(layout.labels)
            self._layout = (key, layout, boxes)
        status = inp.get("subnetwork_status")
        fields: list[SubnetField] = []
        checkpoints: dict[int, Path] = {}
        received = dict(self._weights.received)
        for s in status.subnetworks if status is not None else []:
            if s.state not in _USABLE or s.id not in received:
                continue
            path = received[s.id].path
            try:
                f = self._fields.field(path, grid, layout.labels, boxes)
            except (IncompatibleModel, OSError, ValueError) as exc:
                # Kept and tried again: "none of its rooms is on the map" passes as the map grows.
                self.get_logger().warn(f"subnetwork {s.id} not used: {exc}", throttle_duration_sec=10.0)
                continue
            if f.id != s.id:
                self._weights.drop(s.id)
                self.get_logger().error(
                    f"subnetwork {s.id} refused: get_weights answered the weights of subnetwork {f.id}",
                    throttle_duration_sec=10.0,
                )
                continue
            fields.append(f)
            checkpoints[f.id] = path
        built, reused = self._fields.built, self._fields.reused
        self._fields.prune()
        if self._bundle_mode:
            return False  # a bundle was loaded meanwhile: it wins
        rm = self._planner.set_roadmap(grid, layout, fields, keep_map=True, boxes=boxes)
        self._checkpoints = checkpoints
        self._build_s, self._builds = time.perf_counter() - t0, self._builds + 1
        self._roadmap_map_at = inp.get("map_at")
        self.get_logger().info(
            f"roadmap: {len(set(layout.room_subnet))} rooms, {len(layout.doors)} entry points, "
            f"{rm.subnetworks} subnetworks (trained or learning); built in {self._build_s:.2f} s "
            f"({built} encoder caches built, {reused} reused)",
            throttle_duration_sec=30.0,
        )
        return True

    def _fetch_weights(self) -> None:
        """Fetch every usable subnetwork's weights whose digest the planner does not hold yet.

        Any participant can publish ``subnetwork_status`` and serve ``get_weights``: an answer
        is kept only when its bytes have the SHA-256 it states and fit in a checkpoint's size
        limit, under a name the planner makes from the (integer) subnetwork id; loading it
        (``_rebuild_live``) then checks its format, config and weights like any checkpoint."""
        with self._lock:
            status = self._inputs.get("subnetwork_status")
        if status is None:
            return
        for s in status.subnetworks:
            if s.state not in _USABLE or not self._weights.wanted(s.id, s.weights_sha256) or self._stop.is_set():
                continue
            answer = self._call_get_weights(s.id)
            if answer is None:
                self._fresh.set()  # try again at the next rebuild
                return
            if not answer.success:
                # UNKNOWN_SUBNETWORK: a status from before a trainer restart; the next names what it has.
                self.get_logger().warn(
                    f"subnetwork {s.id}: get_weights answered {answer.error_code}: {answer.error_msg}",
                    throttle_duration_sec=10.0,
                )
                continue
            try:
                self._weights.accept(
                    s.id, s.weights_sha256, answer.subnetwork_id, answer.sha256, answer.checkpoint.tobytes()
                )
            except WeightsRefused as exc:
                self.get_logger().error(f"refused: {exc}", throttle_duration_sec=10.0)
            except OSError as exc:
                self.get_logger().error(f"subnetwork {s.id}: weights not stored ({exc})", throttle_duration_sec=10.0)

    def _call_get_weights(self, nid: int) -> GetWeights.Response | None:
        """The trainer's answer for one subnetwork, or None (logged) when none came in time."""
        timeout = self.config.weights_timeout
        if not self._weights_client.wait_for_service(timeout_sec=min(timeout, 1.0)):
            self.get_logger().warn("get_weights: no trainer serves it yet", throttle_duration_sec=30.0)
            return None
        done = threading.Event()
        future = self._weights_client.call_async(GetWeights.Request(subnetwork_id=nid))
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout) or future.result() is None:
            self._weights_client.remove_pending_request(future)
            self.get_logger().warn(
                f"get_weights: no answer for subnetwork {nid} in {timeout:.1f} s", throttle_duration_sec=30.0
            )
            return None
        result: GetWeights.Response = future.result()
        return result

    def _load_bundle(self, path: str) -> tuple[int, int]:
        b = load_bundle(path)
        # A pool of its own: the live loader's is emptied below.
        pool = table_pool(self._cache)
        fields = load_fields(b.checkpoints, b.grid, b.labels, self._cache, self.config.device, pool)
        self._bundle_mode = True
        self._planner.set_roadmap(b.grid, b.layout, fields, segments=b.segments or SegmentStore())
        self._warm_stop.set()  # a bundle loaded before: its tables are no longer wanted
        if pool is not None:
            # Tables are built on first use; this fills the pool meanwhile, within its budget.
            self._warm_stop = threading.Event()
            lazy = [f.cache for f in fields if isinstance(f.cache, LazyCache)]
            threading.Thread(target=_warm, args=(lazy, self._warm_stop), daemon=True, name="warm").start()
        self._fields.clear()
        self._checkpoints = dict(b.checkpoints)
        self._bundle_path = Path(path).expanduser().resolve()
        return len(set(b.room_subnet)), len(fields)

    # -- services ----------------------------------------------------------------------------
    def _plan(
        self, start_msg: PoseStamped, goal_msg: PoseStamped, radius: float, timeout: float, neural_only: bool = False
    ) -> PlanOutcome:
        start = self._request_xy(start_msg, "start")
        goal = self._request_xy(goal_msg, "goal")
        return self._planner.plan(start, goal, radius, timeout, neural_only)

    def _request_xy(self, pose: PoseStamped, which: str) -> tuple[float, float]:
        """(x, y) [m] in ``frame_id`` of a request pose; another frame goes through tf (the latest
        transform; an empty frame id is ``frame_id``, as Nav2 takes it)."""
        frame = pose.header.frame_id.lstrip("/") or self.config.frame_id
        x, y = pose_xy(pose.pose)
        if frame == self.config.frame_id:
            return x, y
        try:
            return self.tf.buffer.lookup(self.config.frame_id, frame).apply(x, y)
        except TransformError as exc:
            raise WrongFrame(
                f"{which} is in frame '{frame}', the planner plans in '{self.config.frame_id}': {exc}"
            ) from exc

    def _robot_xy(self) -> tuple[float, float]:
        """The robot's position on tf (``frame_id -> robot_base_frame``), fresh enough."""
        c = self.config
        try:
            pose = self.tf.buffer.lookup(c.frame_id, c.robot_base_frame)
        except TransformError as exc:
            raise WrongFrame(f"no robot pose: {exc}") from exc
        latest = self.tf.buffer.latest_stamp(c.frame_id, c.robot_base_frame)
        age = self.get_clock().now().nanoseconds * 1e-9 - latest if latest is not None else 0.0
        if age > c.transform_tolerance:
            raise WrongFrame(
                f"the robot pose {c.frame_id} -> {c.robot_base_frame} is {age:.2f} s old "
                f"(transform_tolerance {c.transform_tolerance:g} s)"
            )
        return pose.x, pose.y

    # -- ComputePathToPose (Nav2) -------------------------------------------------------------
    def _on_action_goal(self, goal: ComputePathToPose.Goal) -> GoalResponse:
        if why := self._not_serving():
            self.get_logger().warn(f"compute_path_to_pose: goal rejected, {why}", throttle_duration_sec=1.0)
            return GoalResponse.REJECT
        poses = [goal.goal, goal.start] if goal.use_start else [goal.goal]
        values = [v for p in poses for v in (p.pose.position.x, p.pose.position.y, p.pose.orientation.w)]
        if not all(np.isfinite(values)):
            self.get_logger().warn("compute_path_to_pose: goal rejected, non-finite coordinates")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _execute_compute_path(self, goal_handle: ServerGoalHandle) -> ComputePathToPose.Result:
        t0 = time.perf_counter()
        result = ComputePathToPose.Result()
        stamp = self.get_clock().now().to_msg()
        result.path.header.frame_id, result.path.header.stamp = self.config.frame_id, stamp
        code, outcome = await self._compute_path(goal_handle.request)
        elapsed = time.perf_counter() - t0
        result.planning_time = Duration(sec=int(elapsed), nanosec=int((elapsed % 1.0) * 1e9))
        self._count(int(code) if isinstance(code, PlanErrorCode) else int(PlanErrorCode.UNKNOWN), elapsed)
        if goal_handle.is_cancel_requested:
            result.error_msg = "cancelled"
            goal_handle.canceled()
            return result
        if isinstance(outcome, PlanOutcome):
            result.path = path_to_msg(outcome.points, stamp, self.config.frame_id)
            result.error_code = ComputePathToPose.Result.NONE
            goal_handle.succeed()
            return result
        result.error_code = nav2_code(code) if isinstance(code, PlanErrorCode) else int(PlanErrorCode.UNKNOWN)
        result.error_msg = outcome
        self.get_logger().warn(f"compute_path_to_pose aborted: {outcome}", throttle_duration_sec=1.0)
        goal_handle.abort()
        return result

    async def _compute_path(self, goal: ComputePathToPose.Goal) -> tuple[PlanErrorCode | None, PlanOutcome | str]:
        """The plan on its own thread: the executor keeps answering cancels and other requests."""
        c = self.config
        if goal.planner_id and goal.planner_id not in c.planner_ids:
            served = ", ".join(repr(i) for i in c.planner_ids)
            return PlanErrorCode.INVALID_PLANNER, f"INVALID_PLANNER: planner_id '{goal.planner_id}' (served: {served})"
        done: Future = Future()

        def work() -> None:
            try:
                start = self._request_xy(goal.start, "start") if goal.use_start else self._robot_xy()
                done.set_result(self._planner.plan(start, self._request_xy(goal.goal, "goal"), 0.0, 0.0))
            except Exception as exc:  # noqa: BLE001 - reported in the result, never raised
                done.set_exception(exc)
            finally:
                self._wake.trigger()

        threading.Thread(target=work, name="compute_path_to_pose", daemon=True).start()
        try:
            return PlanErrorCode.NONE, await done
        except PlanningError as exc:
            return exc.code, f"{exc.code.name}: {exc}"
        except Exception as exc:  # noqa: BLE001
            return None, f"UNKNOWN: internal error: {type(exc).__name__}: {exc}"

    def _on_plan_path(self, request: PlanPath.Request, response: PlanPath.Response) -> PlanPath.Response:
        t0 = time.perf_counter()
        self._answer_plan_path(request, response)
        self._count(response.error_code, time.perf_counter() - t0)
        return response

    def _count(self, code: int, seconds: float) -> None:
        """One answered request for /diagnostics: latency and outcome."""
        with self._stats_lock:
            self.latencies.add(seconds)
            name = PlanErrorCode(code).name if code in PlanErrorCode._value2member_map_ else str(code)
            self.outcomes[name] = self.outcomes.get(name, 0) + 1
        if code == int(PlanErrorCode.UNKNOWN):
            self.internal_errors.tick()

    def _health(self) -> list[Health]:
        """Thresholds (docs/diagnostics.md): WARN while there is no map to plan on or when the
        p99 latency of the last 200 requests exceeds 80 % of ``timeout``; ERROR after an internal
        error in the last 60 s."""
        with self._stats_lock:
            p50, p99, n = self.latencies.quantile(0.5), self.latencies.quantile(0.99), len(self.latencies)
            outcomes = dict(self.outcomes)
        rm = self._planner.roadmap
        parts = []
        if self._planner.grid is None:
            parts.append((Level.WARN, "no map to plan on yet"))
        if p99 is not None and p99 > 0.8 * self.config.timeout:
            parts.append((Level.WARN, f"p99 latency {p99:.2f} s near the {self.config.timeout:g} s timeout"))
        if self.internal_errors.rate():
            parts.append((Level.ERROR, "internal error in the last 60 s"))
        level, message = summary(parts)
        values: dict[str, object] = {
            "mode": "bundle" if self._bundle_mode else self.config.mode,
            "rooms": len(rm.layout.room_subnet) if rm is not None else 0,
            "subnetworks": len(rm.bank_index) if rm is not None else 0,
            "requests": sum(outcomes.values()),
            "latency_p50_s": "none yet" if p50 is None else p50,
            "latency_p99_s": "none yet" if p99 is None else p99,
            "latency_window": n,
        }
        if not self._bundle_mode and rm is not None:
            # How far the roadmap trails the map: requests its map does not cover go to FMM.
            lag = (
                0.0
                if self._planner.roadmap_current or self._roadmap_map_at is None or self._latest_map_at is None
                else self._latest_map_at - self._roadmap_map_at
            )
            values["roadmap_build_s"] = "none yet" if self._build_s is None else self._build_s
            values["roadmap_builds"] = self._builds
            values["roadmap_map_lag_s"] = lag
        # Memory (issue 21: a planner within 1 GB however long it runs): the encoder tables
        # against their budget, and what the process holds now and held at most.
        values["encoder_tables_mb"] = rm.bank.nbytes / 2**20 if rm is not None and rm.bank is not None else 0.0
        values["encoder_tables_budget_mb"] = self._cache.budget_mb
        values["whole_map_solves"], values["whole_map_solves_shared"] = self._planner.whole_map_solves
        values["whole_map_refusals"] = self._planner.whole_map_refusals
        values["grid_box_solves"] = self._planner.box_solves
        values["grid_coarse_solves"], values["grid_coarse_misses"] = self._planner.coarse_solves
        mem = resident_memory()
        if mem is not None:
            values["resident_mb"] = mem.rss / 2**20
            values["resident_peak_mb"] = mem.peak / 2**20
        values.update({f"answers_{k}": v for k, v in sorted(outcomes.items())})
        return [Health.of("planning", level, message, values)]

    def _answer_plan_path(self, request: PlanPath.Request, response: PlanPath.Response) -> PlanPath.Response:
        stamp = self.get_clock().now().to_msg()
        response.path.header.frame_id = self.config.frame_id
        response.path.header.stamp = stamp
        if why := self._not_serving():
            response.error_code, response.error_msg = int(PlanErrorCode.INVALID_PLANNER), why
            return response
        try:
            out = self._plan(request.start, request.goal, request.robot_radius, request.timeout, request.neural_only)
        except PlanningError as exc:
            response.error_code = int(exc.code)
            response.error_msg = str(exc)
            self.get_logger().warn(f"plan refused ({exc.code.name}): {exc}", throttle_duration_sec=1.0)
            return response
        except Exception as exc:  # noqa: BLE001 - a service must answer, never crash the node
            response.error_code = int(PlanErrorCode.UNKNOWN)
            response.error_msg = f"internal error: {type(exc).__name__}: {exc}"
            self.get_logger().error(response.error_msg, throttle_duration_sec=1.0)
            return response
        response.path = path_to_msg(out.points, stamp, self.config.frame_id)
        response.error_code = int(PlanErrorCode.NONE)
        response.planning_time = float(out.planning_time)
        response.path_length = float(out.length)
        response.travel_time = float(out.travel_time)
        response.room_sequence = [int(r) for r in out.room_sequence]
        response.segment_count = int(out.segment_count)
        response.fallback_segments = [int(i) for i in out.fallback_segments]
        response.grid_timed_segments = [int(i) for i in out.grid_timed_segments]
        response.planner = out.planner
        if self._path_pub.get_subscription_count():  # serialising a path nobody reads costs every request
            self._path_pub.publish(response.path)
        return response

    def _on_get_plan(self, request: GetPlan.Request, response: GetPlan.Response) -> GetPlan.Response:
        t0 = time.perf_counter()
        code = self._answer_get_plan(request, response)
        self._count(code, time.perf_counter() - t0)
        return response

    def _answer_get_plan(self, request: GetPlan.Request, response: GetPlan.Response) -> int:
        """The PlanErrorCode of the answer (GetPlan itself has no error field: an empty path means
        failure, the nav_msgs convention)."""
        stamp = self.get_clock().now().to_msg()
        response.plan.header.frame_id = self.config.frame_id
        response.plan.header.stamp = stamp
        if self._not_serving():
            return int(PlanErrorCode.INVALID_PLANNER)
        try:
            out = self._plan(request.start, request.goal, 0.0, 0.0)
        except PlanningError as exc:
            self.get_logger().warn(f"GetPlan refused ({exc.code.name}): {exc}", throttle_duration_sec=1.0)
            return int(exc.code)
        except Exception as exc:  # noqa: BLE001
            self.get_logger().error(f"GetPlan internal error: {exc}", throttle_duration_sec=1.0)
            return int(PlanErrorCode.UNKNOWN)
        response.plan = path_to_msg(np.asarray(out.points), stamp, self.config.frame_id)
        return int(PlanErrorCode.NONE)

    def _on_load_map(self, request: LoadMap.Request, response: LoadMap.Response) -> LoadMap.Response:
        path = request.bundle_path.strip()
        if not path:
            response.error_code, response.error_msg = LoadMap.Response.NOT_FOUND, "empty bundle_path"
            return response
        try:
            rooms, nets = self._load_bundle(path)
        except BundleNotFound as exc:
            response.error_code, response.error_msg = LoadMap.Response.NOT_FOUND, str(exc)
        except IncompatibleModel as exc:
            response.error_code, response.error_msg = LoadMap.Response.INCOMPATIBLE_MODEL, str(exc)
        except BundleError as exc:
            response.error_code, response.error_msg = LoadMap.Response.INVALID_BUNDLE, str(exc)
        except Exception as exc:  # noqa: BLE001
            response.error_code = LoadMap.Response.INVALID_BUNDLE
            response.error_msg = f"internal error: {type(exc).__name__}: {exc}"
        else:
            response.success, response.room_count, response.subnetwork_count = True, rooms, nets
            self.get_logger().info(f"bundle {path} loaded: {rooms} rooms, {nets} subnetworks")
            return response
        self.get_logger().error(f"load_map refused: {response.error_msg}")
        return response

    def _on_save_map(self, request: SaveMap.Request, response: SaveMap.Response) -> SaveMap.Response:
        path = request.bundle_path.strip()
        if not path:
            response.error_code, response.error_msg = SaveMap.Response.INVALID_REQUEST, "empty bundle_path"
            return response
        if not self._bundle_mode and self.config.mode != "fmm":
            # Save the latest state: rebuild from the newest inputs first (the background
            # rebuild may be up to rebuild_period behind the trainer's last checkpoint).
            try:
                with self._build_lock:
                    self._rebuild_live()
            except Exception as exc:  # noqa: BLE001 - save what is being served instead
                self.get_logger().warn(f"save_map: roadmap not refreshed ({type(exc).__name__}: {exc})")
        with self._build_lock:  # the store is rewritten by each build
            rm = self._planner.roadmap
            checkpoints = dict(self._checkpoints)
            kept = self._planner.segments
            segments = SegmentStore(dict(kept.grid), dict(kept.pairs))
        if rm is None:
            response.error_code = SaveMap.Response.NOTHING_TO_SAVE
            response.error_msg = "no map with rooms to save yet"
            return response
        content = BundleContent(
            grid=rm.grid,
            labels=rm.layout.labels,
            doors=rm.layout.doors,
            room_subnet=rm.layout.room_subnet,
            edges=tuple(roadmap_edges(rm, self.config.nominal_speed)),
            checkpoints={k: v for k, v in checkpoints.items() if k in rm.bank_index},
            info={"robot_radius": self.config.robot_radius, "source": "planner save_map", "host": os.uname().nodename},
            segments=segments,
        )
        protected = (self._bundle_path,) if self._bundle_path is not None else ()
        try:
            out = save_bundle(path, content, protected, self.config.save_root or None)
        except RefusedPath as exc:
            response.error_code, response.error_msg = SaveMap.Response.REFUSED, str(exc)
            self.get_logger().error(f"save_map refused: {exc}")
            return response
        except (BundleError, OSError) as exc:
            response.error_code, response.error_msg = SaveMap.Response.IO_ERROR, str(exc)
            self.get_logger().error(f"save_map failed: {exc}")
            return response
        response.success, response.bundle_path = True, str(out)
        self.get_logger().info(f"bundle saved to {out}")
        return response

    def destroy_node(self) -> None:
        self._stop.set()
        self._warm_stop.set()
        self._fresh.set()
        self._worker.join(timeout=5.0)
        if self._own_weights_dir:
            shutil.rmtree(self._weights.root, ignore_errors=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    # Map-sized arrays (clearance maps, whole-map solves, layouts) each get their own mapping,
    # returned when freed, instead of staying resident in the heap after the largest update.
    map_large_allocations()

    # rclpy's MultiThreadedExecutor spends much of a core in its own dispatch loop (rclpy#1452),
    # and plans hold the GIL most of the time: one thread unless asked for more.
    def executor(node: PlannerNode) -> MultiThreadedExecutor | None:
        n = node.config.worker_threads
        return MultiThreadedExecutor(num_threads=n) if n > 1 else None

    run_node(PlannerNode, args, executor=executor)


if __name__ == "__main__":
    main()
