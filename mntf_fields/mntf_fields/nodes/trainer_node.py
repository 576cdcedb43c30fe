"""trainer: one neural time field per subnetwork, trained online from the map and the rooms.

Wiring only (mntf_fields.core.trainer): ``map``, ``rooms``, ``room_labels`` and ``nav_graph``
feed :class:`SubnetTrainer`, taken in between slices with at most ``max_busy`` of the thread's
time (mntf_common.core.pacing); a worker thread trains one slice at a time (networks holding
unconfirmed rooms keep training as the map grows; a network is finished once all its rooms are
confirmed and its budget is spent; a confirmed room whose cells change is trained again).
Publishes ``subnetwork_status`` after every slice (and every second while idle) and
``edge_weights`` (predicted travel times between entry points, which become the graph's
weights). Each finished network's weights, and a learning network's best weights so far every
``checkpoint_period`` while they improve (the planner plans on them, Sec. IV.D), become a
checkpoint: served by ``get_weights`` (its bytes; ``subnetwork_status`` names each version by
its SHA-256) and, with ``model_dir`` set, written there too (temp file, fsync, rename), where a
restarted trainer resumes from them. Trainer and planner share nothing but the DDS domain, so
the trainer can run on another machine with a GPU (``device: cuda``).
"""

from __future__ import annotations

import array
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from rclpy.utilities import ok
from visualization_msgs.msg import MarkerArray

from mntf_common.conversions import grid_from_msg
from mntf_common.core.files import atomic_write_bytes
from mntf_common.core.health import Health, Level, RateMeter
from mntf_common.core.heap import HeapTrimmer, resident_memory
from mntf_common.core.pacing import Pacer
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import GridError
from mntf_common.params import declare_config, param
from mntf_common.qos import LATCHED, RELIABLE, SERVICE
from mntf_common.spinning import run_node
from mntf_fields.conversions import subnetwork_markers
from mntf_fields.core.checkpoint import SUFFIX as CHECKPOINT_SUFFIX
from mntf_fields.core.checkpoint import checkpoint_bytes, digest, load_checkpoint
from mntf_fields.core.config import FieldConfig, ModelConfig, SpeedConfig, TrainConfig
from mntf_fields.core.trainer import EdgeQuery, Subnet, SubnetTrainer
from mntf_fields.core.training import best_so_far, checkpoint_extra
from mntf_fields.errors import CheckpointError
from mntf_msgs.msg import (
    EdgeWeights,
    GraphEdge,
    NavGraph,
    RoomArray,
    RoomLabels,
    SubnetworkStatus,
    SubnetworkStatusArray,
)
from mntf_msgs.srv import GetWeights


@dataclass(frozen=True)
class TrainerConfig:
    robot_radius: float = param(ROBOT_RADIUS, "Robot disc radius: C-space erosion [m]", lo=0.0, hi=3.0)
    iterations: int = param(
        TrainConfig.iterations, "Training steps per network after its last change", lo=1, hi=10_000_000
    )
    time_budget: float = param(
        20.0,
        "Training time per network after its last change (CPU time of the training thread on cpu), times its area scale [s]",
        lo=0.1,
        hi=100_000.0,
    )
    area_reference: float = param(
        50.0, "A network's budget grows with its area beyond this (0: no scaling) [m^2]", lo=0.0, hi=100_000.0
    )
    max_scale: float = param(6.0, "Largest budget scale for a large network", lo=1.0, hi=1000.0)
    retrain_fraction: float = param(
        0.02,
        "Map changes of at most this share of an unchanged domain's free cells keep its training [1]",
        lo=0.0,
        hi=1.0,
    )
    converge_validations: int = param(
        TrainConfig.converge_validations,
        "A network stops training after this many validations in a row without a failed rollout (0: whole budget) [1]",
        lo=0,
        hi=1000,
    )
    slice_seconds: float = param(1.0, "Training time given to one network at a time [s]", lo=0.05, hi=600.0)
    batch_pairs: int = param(256, "Pairs per optimiser step", lo=16, hi=65536)
    width: int = param(64, "Hidden width of the encoder", lo=8, hi=4096)
    fourier_features: int = param(64, "Random Fourier frequencies", lo=4, hi=4096)
    device: str = param("cpu", "Torch device: cpu or cuda (used only when present)")
    model_dir: str = param(
        "", "Directory the checkpoints are also written to, and resumed from at start (empty: served over DDS only)"
    )
    checkpoint_period: float = param(
        10.0,
        "A learning network's best weights so far are published at most this often, for the planner (0: only finished networks) [s]",
        lo=0.0,
        hi=3600.0,
    )
    nominal_speed: float = param(1.0, "Converts predicted times to seconds [m/s]", lo=0.01, hi=10.0)
    seed: int = param(0, "Seed of every network (plus its id)", lo=0, hi=2**31 - 1)
    max_busy: float = param(
        0.3,
        "Most share of the training thread's time spent taking in maps (domain checks): after one of t s the next waits t (1 - s) / s [1]",
        lo=0.05,
        hi=1.0,
    )
    map_frame: str = param("map", "Frame of the outputs")


NODE_CONFIG = TrainerConfig
_STATE_NAMES = {0: "waiting", 1: "training", 2: "trained", 3: "failed"}  # SubnetworkStatus.STATE_*


class TrainerNode(Node):
    def __init__(self) -> None:
        super().__init__("trainer")
        self.config = c = declare_config(self, TrainerConfig)
        self.field_config = FieldConfig(
            model=ModelConfig(width=c.width, fourier_features=c.fourier_features),
            speed=SpeedConfig(robot_radius=c.robot_radius),
            train=TrainConfig(
                iterations=c.iterations,
                time_budget=c.time_budget,
                batch_pairs=c.batch_pairs,
                device=c.device,
                area_reference=c.area_reference,
                max_scale=c.max_scale,
                retrain_fraction=c.retrain_fraction,
                converge_validations=c.converge_validations,
            ),
            seed=c.seed,
        )
        self.core = SubnetTrainer(self.field_config, c.slice_seconds)
        self._lock = threading.Lock()
        self._map: OccupancyGrid | None = None
        self._rooms: RoomArray | None = None
        self._labels: RoomLabels | None = None
        self._graph: NavGraph | None = None
        self._fresh = threading.Event()
        self._stop = threading.Event()
        self._status_pub = self.create_publisher(SubnetworkStatusArray, "subnetwork_status", RELIABLE)
        self._weights_pub = self.create_publisher(EdgeWeights, "edge_weights", RELIABLE)
        self._markers_pub = self.create_publisher(MarkerArray, "subnetwork_markers", RELIABLE)
        self.create_subscription(OccupancyGrid, "map", lambda m: self._take("_map", m), LATCHED)
        self.create_subscription(RoomArray, "rooms", lambda m: self._take("_rooms", m), LATCHED)
        self.create_subscription(RoomLabels, "room_labels", lambda m: self._take("_labels", m), LATCHED)
        self.create_subscription(NavGraph, "nav_graph", lambda m: self._take("_graph", m), LATCHED)
        self.create_service(GetWeights, "get_weights", self._on_get_weights, qos_profile=SERVICE)
        # net -> (SHA-256, checkpoint bytes) of its latest weights; replaced whole, so the
        # service callback always reads one consistent version.
        self._weights: dict[int, tuple[str, bytes]] = {}
        self._checkpoints: dict[int, str] = {}  # net -> its checkpoint file in model_dir
        self._paths: dict[int, str] = {}  # checkpoints found at start, published once resumed
        self._status_at = 0.0  # [s monotonic] of the last subnetwork_status
        self._written: dict[int, tuple[float, float]] = {}  # net -> (monotonic time, validation) of its last checkpoint
        self.failure_rate = RateMeter(window=30.0)
        # The cost of taking in one map (domain checks, resets): the curve issue 21 asks for.
        self._update_s: float | None = None  # [s] of the latest map taken in
        self._updates = 0
        Diagnostics(self, self._health)
        self._resume_from_model_dir()
        self._worker = threading.Thread(target=self._run, name="trainer", daemon=True)
        self._worker.start()
        self.get_logger().info(
            f"trainer ready on {self.field_config.train.device}; checkpoints in {c.model_dir or '(none)'}"
        )

    def _take(self, attr: str, msg: object) -> None:
        with self._lock:
            setattr(self, attr, msg)
        self._fresh.set()

    def _resume_from_model_dir(self) -> None:
        """Offer the core every checkpoint a previous run left in ``model_dir`` (a restarted
        trainer continues instead of training from zero and overwriting them)."""
        if not self.config.model_dir:
            return
        root = Path(self.config.model_dir).resolve()
        offered = 0
        for path in sorted(root.glob(f"subnetwork_*{CHECKPOINT_SUFFIX}")):
            try:
                model, _cfg, extra = load_checkpoint(path, expected=self.field_config)
                nid = int(extra["subnetwork"])
            except (CheckpointError, KeyError, TypeError, ValueError) as exc:
                self.get_logger().warn(f"checkpoint not resumed: {exc}")
                continue
            self.core.resume(nid, model.state_dict(), extra)
            self._paths[nid] = str(path)
            data = path.read_bytes()
            self._weights[nid] = (digest(data), data)
            offered += 1
        if offered:
            self.get_logger().info(f"resuming from {offered} checkpoints in {root}")

    def _announce_resumed(self) -> None:
        for nid in self.core.resumed:
            if nid in self._paths:
                self._checkpoints[nid] = self._paths[nid]
            self._publish_weights(nid)
        if self.core.resumed:
            self.core.resumed.clear()
            self._publish_status()

    def _sync(self) -> bool:
        """Hand the latest consistent inputs (same stamp for rooms and labels) to the core;
        False when they were not consistent yet."""
        from mntf_mapping.conversions import labels_from_msg

        with self._lock:
            m, rooms, labels, graph = self._map, self._rooms, self._labels, self._graph
        if m is None or rooms is None or labels is None:
            return False
        if (rooms.header.stamp.sec, rooms.header.stamp.nanosec) != (
            labels.header.stamp.sec,
            labels.header.stamp.nanosec,
        ):
            return False
        try:
            grid = grid_from_msg(m)
        except GridError as exc:
            self.get_logger().warn(f"map skipped: {exc}", throttle_duration_sec=5.0)
            return False
        lab = labels_from_msg(labels)
        if lab.shape != grid.data.shape:
            return False  # the labels belong to another map than the latest: wait for the next pair
        room_info = {r.id: (r.subnetwork_id, r.confirmed) for r in rooms.rooms}
        entries: dict[int, list[tuple[float, float]]] = {}
        if graph is not None:
            for node in graph.nodes:
                for rid in node.room_ids:
                    nid = room_info.get(rid, (-1, False))[0]
                    if nid >= 0:
                        entries.setdefault(nid, []).append((node.position.x, node.position.y))
        t0 = time.perf_counter()
        self.core.update(grid, lab, room_info, entries)
        self._update_s, self._updates = time.perf_counter() - t0, self._updates + 1
        return True

    def _run(self) -> None:
        # Maps come every half second; taking one in re-checks every domain (seconds on a
        # large building), time the networks do not train in.
        pacer = Pacer(0.0, self.config.max_busy)
        heap = HeapTrimmer()  # each intake's map-sized temporaries would stay resident
        while not self._stop.is_set() and ok(context=self.context):
            started = time.monotonic()
            if self._fresh.is_set() and pacer.ready(started):
                self._fresh.clear()
                try:
                    if self._sync():
                        heap.trim()
                        pacer.done(started, time.monotonic())
                    self._announce_resumed()
                except Exception as exc:  # noqa: BLE001 - a bad input must not stop training
                    self.get_logger().error(f"inputs skipped: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0)
            try:
                net = self.core.step()
            except Exception as exc:  # noqa: BLE001
                self.failure_rate.tick()
                self.get_logger().error(
                    f"training slice failed: {type(exc).__name__}: {exc}", throttle_duration_sec=5.0
                )
                net = None
            if net is None:
                # Idle (all finished, or waiting for rooms): the status again every second, for
                # subscribers that joined after the last change (a restarted planner).
                if self.core.nets and time.monotonic() - self._status_at >= 1.0:
                    self._publish_status()
                if self._fresh.is_set():  # a map waits for the pacer
                    self._stop.wait(min(max(pacer.wait(time.monotonic()), 0.01), 0.2))
                else:
                    self._fresh.wait(0.2)
                continue
            if net.status == 2:  # finished: checkpoint and predicted weights
                self._checkpoint(net)
                # Only a finished network's predictions: rolling out every edge of a network
                # after each slice would take more of the trainer's time than training does.
                self._publish_weights(net.id)
            elif net.status == 1 and self._checkpoint_due(net):
                # Still learning: its best weights so far, which the planner plans on.
                self._checkpoint(net)
            self._publish_status()

    def _checkpoint_due(self, net: Subnet) -> bool:
        period = self.config.checkpoint_period
        if period <= 0 or net.state is None:
            return False
        last = self._written.get(net.id)
        # Not when written lately, nor when nothing scored better since.
        return last is None or (time.monotonic() - last[0] >= period and last[1] != net.state.best_validation)

    def _checkpoint(self, net: Subnet) -> None:
        if net.state is None or net.domain is None:
            return
        self._written[net.id] = (time.monotonic(), net.state.best_validation)
        extra = {
            **checkpoint_extra(net.id, list(net.rooms), net.domain, net.state),
            # What a restarted trainer needs to resume instead of training again.
            "mask_key": net.mask_key,
            "since_change": net.since_change,
            "time_since_change": net.time_since_change,
            "perfect_streak": net.state.perfect_streak,
        }
        model = net.state.model if net.status == 2 else best_so_far(net.state)  # finished: best restored
        data = checkpoint_bytes(model, self.field_config, extra)
        self._weights[net.id] = (digest(data), data)
        if self.config.model_dir:
            path = Path(self.config.model_dir).resolve() / f"subnetwork_{net.id:03d}{CHECKPOINT_SUFFIX}"
            self._checkpoints[net.id] = str(atomic_write_bytes(path, data))

    def _on_get_weights(self, request: GetWeights.Request, response: GetWeights.Response) -> GetWeights.Response:
        nid = request.subnetwork_id
        response.subnetwork_id = nid
        entry = self._weights.get(nid)
        if entry is None:
            response.error_code = GetWeights.Response.UNKNOWN_SUBNETWORK
            response.error_msg = f"no weights of subnetwork {nid} (yet)"
            return response
        response.success = True
        response.sha256 = entry[0]
        response.checkpoint = array.array("B", entry[1])  # uint8[]: one copy, no per-byte checks
        return response

    def _publish_weights(self, nid: int) -> None:
        with self._lock:
            graph, rooms = self._graph, self._rooms
        if graph is None or rooms is None:
            return
        net_rooms = {r.id for r in rooms.rooms if r.subnetwork_id == nid}
        pos = {n.id: (n.position.x, n.position.y) for n in graph.nodes}
        queries = [
            EdgeQuery(e.from_id, e.to_id, e.room_id, nid, pos[e.from_id], pos[e.to_id])
            for e in graph.edges
            if e.room_id in net_rooms and e.from_id in pos and e.to_id in pos
        ]
        if not queries:
            return
        msg = EdgeWeights()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.config.map_frame
        for est in self.core.edge_estimates(queries, self.config.nominal_speed):
            msg.edges.append(
                GraphEdge(
                    from_id=est.a,
                    to_id=est.b,
                    room_id=est.room,
                    subnetwork_id=est.subnet,
                    travel_time=est.travel_time,
                    length=est.length,
                    cost_source=GraphEdge.COST_PREDICTED,
                )
            )
        self._weights_pub.publish(msg)

    def _health(self) -> list[Health]:
        """One item for the trainer, one per subnetwork (docs/diagnostics.md): ERROR for a failed
        network or a failed training slice in the last 30 s, WARN while no rooms arrived."""
        nets = sorted(list(self.core.nets.values()), key=lambda n: n.id)  # one C call: a snapshot
        states = [_STATE_NAMES.get(n.status, str(n.status)) for n in nets]
        failed = states.count("failed")
        if failed:
            level, message = Level.ERROR, f"{failed} subnetworks failed"
        elif self.failure_rate.rate():
            level, message = Level.ERROR, "a training slice failed in the last 30 s"
        elif not nets:
            level, message = Level.WARN, "waiting for map, rooms and room_labels"
        else:
            level, message = Level.OK, "ok"
        values: dict[str, object] = {name: states.count(name) for name in _STATE_NAMES.values()}
        values.update(device=self.field_config.train.device, slice_failures=self.failure_rate.total)
        values.update(map_updates=self._updates, map_update_s="none yet" if self._update_s is None else self._update_s)
        mem = resident_memory()
        if mem is not None:
            values.update(resident_mb=mem.rss / 2**20, resident_peak_mb=mem.peak / 2**20)
        items = [Health.of("training", level, message, values)]
        for net, state in zip(nets, states, strict=True):
            st = net.state
            items.append(
                Health.of(
                    f"subnetwork {net.id}",
                    Level.ERROR if state == "failed" else Level.OK,
                    net.message or state,
                    {
                        "state": state,
                        "rooms": " ".join(str(r) for r in net.rooms),
                        "iterations": st.iterations if st is not None else 0,
                        "loss": float(st.loss) if st is not None else float("nan"),
                        "train_time_s": float(st.train_time) if st is not None else 0.0,
                        "checkpoint": self._checkpoints.get(net.id, ""),
                        "weights_sha256": self._weights.get(net.id, ("",))[0][:12],
                    },
                )
            )
        return items

    def _publish_status(self) -> None:
        self._status_at = time.monotonic()
        msg = SubnetworkStatusArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.config.map_frame
        for net in sorted(self.core.nets.values(), key=lambda n: n.id):
            s = SubnetworkStatus()
            s.id = net.id
            if net.domain is not None:
                cx, cy = net.domain.centre
                h = net.domain.extent / 2
                s.bbox_min.x, s.bbox_min.y, s.bbox_max.x, s.bbox_max.y = cx - h, cy - h, cx + h, cy + h
            s.room_ids = list(net.rooms)
            if net.state is not None:
                s.iterations = net.state.iterations
                s.loss = float(net.state.loss)
                s.train_time = float(net.state.train_time)
            s.state = net.status
            s.checkpoint = self._checkpoints.get(net.id, "")
            s.weights_sha256 = self._weights.get(net.id, ("",))[0]
            s.message = net.message or f"device {self.field_config.train.device}"
            msg.subnetworks.append(s)
        self._status_pub.publish(msg)
        self._markers_pub.publish(subnetwork_markers(msg))

    def destroy_node(self) -> None:
        self._stop.set()
        self._fresh.set()
        self._worker.join(timeout=5.0)
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run_node(TrainerNode, args)


if __name__ == "__main__":
    main()
