"""room_segmenter: ``map`` -> rooms, navigation graph, room labels and RViz markers.

Wiring only (algorithms in mntf_mapping.core.pipeline). Re-segments at most every ``period``
seconds when the map changed, and spends at most ``max_busy`` of wall time doing it
(mntf_common.core.pacing: a large map's updates take seconds); confirmed rooms are frozen by
the core. Predicted travel times
from the trainer (``edge_weights``) replace the estimates. Once the explorer reports
``exploration_status`` FINISHED, every room is confirmed (the map is as known as it will get).
All outputs are latched.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from builtin_interfaces.msg import Time
from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from mntf_common.conversions import grid_from_msg, map_digest
from mntf_common.core.health import Health, Level, RateMeter
from mntf_common.core.pacing import Pacer
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import GridError
from mntf_common.params import declare_config, param
from mntf_common.qos import LATCHED, RELIABLE
from mntf_common.spinning import run_node
from mntf_mapping.conversions import graph_msg, labels_msg, markers_msg, rooms_msg
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraph, RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions
from mntf_msgs.msg import EdgeWeights, ExplorationStatus, NavGraph, RoomArray, RoomLabels


@dataclass(frozen=True)
class RoomSegmenterConfig:
    erosion_levels: tuple[float, ...] = param(
        (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0), "Erosion radii tried in turn; half the door widths to close [m]"
    )
    max_room_area: float = param(40.0, "Eroded area under which a component becomes a room [m^2]", lo=1.0, hi=10000.0)
    max_grown_area: float = param(
        60.0, "...and the free area within the erosion radius of it at most this (0: no limit) [m^2]", lo=0.0, hi=1e5
    )
    min_seed_area: float = param(0.3, "Smaller eroded components are noise [m^2]", lo=0.0, hi=100.0)
    min_room_area: float = param(1.0, "Seedless free regions at least this large become rooms [m^2]", lo=0.0, hi=100.0)
    min_component_area: float = param(
        8.0, "Enclosed free pockets smaller than this get no room [m^2]", lo=0.0, hi=1000.0
    )
    max_open_gap: float = param(
        0.5,
        "Room boundary stretches on unknown space up to this long are sensor holes, not openings [m]",
        lo=0.0,
        hi=10.0,
    )
    max_room_length: float = param(
        20.0, "Rooms longer than this (corridors) are cut into pieces joined by doorways (0: never) [m]", lo=0.0, hi=1e4
    )
    min_unknown_width: float = param(
        0.4,
        "Unknown space thinner than this and within this of a wall does not keep a room open [m]",
        lo=0.0,
        hi=5.0,
    )
    max_door_width: float = param(
        1.5, "Gaps between two collinear wall stretches up to this wide are doorways (0: off) [m]", lo=0.0, hi=10.0
    )
    max_bay_width: float = param(
        4.0,
        "Parallel walls ending level up to this far apart, each at least as long, bound a bay open on that side (0: off) [m]",
        lo=0.0,
        hi=20.0,
    )
    min_wall_run: float = param(
        0.3, "A wall stretch is at least this long, and longer along than across [m]", lo=0.05, hi=10.0
    )
    min_closed_room_area: float = param(
        4.0, "Rooms under this that doorways close off (closets) join the room in front [m^2]", lo=0.0, hi=1000.0
    )
    single_room: bool = param(
        False, "One room over all free space, no doorways: the one-network baseline (ANTFields, Table I)"
    )
    estimate: str = param("grid", "Edge estimate before training: grid (FMM in the room) or euclidean")
    nominal_speed: float = param(1.0, "Converts distances to travel times [m/s]", lo=0.01, hi=10.0)
    min_overlap: float = param(0.5, "Share of a room's box inside a subnetwork's box to join it [1]", lo=0.0, hi=1.0)
    max_size: float = param(12.0, "Largest side of a subnetwork's bounding box [m]", lo=1.0, hi=1000.0)
    period: float = param(1.0, "Re-segment at most this often [s]", lo=0.05, hi=60.0)
    max_busy: float = param(
        0.5,
        "Most share of wall time spent re-segmenting: after an update of t s the next waits t (1 - s) / s [1]",
        lo=0.05,
        hi=1.0,
    )
    map_frame: str = param("map", "Frame of the outputs")


NODE_CONFIG = RoomSegmenterConfig


class RoomSegmenterNode(Node):
    def __init__(self) -> None:
        super().__init__("room_segmenter")
        self.config = c = declare_config(self, RoomSegmenterConfig)
        self.builder = RoomGraphBuilder(
            SegmentationOptions(
                erosion_levels=c.erosion_levels,
                max_room_area=c.max_room_area,
                max_grown_area=c.max_grown_area,
                min_seed_area=c.min_seed_area,
                min_room_area=c.min_room_area,
                min_component_area=c.min_component_area,
                max_open_gap=c.max_open_gap,
                max_room_length=c.max_room_length,
                min_unknown_width=c.min_unknown_width,
                max_door_width=c.max_door_width,
                max_bay_width=c.max_bay_width,
                min_wall_run=c.min_wall_run,
                min_closed_room_area=c.min_closed_room_area,
                single_room=c.single_room,
            ),
            GraphOptions(
                estimate=c.estimate, nominal_speed=c.nominal_speed, min_overlap=c.min_overlap, max_size=c.max_size
            ),
        )
        self._map: OccupancyGrid | None = None
        self._digest = ""
        self._fresh = False  # a new map (or exploration finished): segment again
        self._reweigh = False  # new predictions only: re-weigh the last graph
        self._complete = False
        self._pacer = Pacer(c.period, c.max_busy)
        # RViz markers are built only for a subscriber: a cube per 0.2 m of room is tens of
        # thousands of Python messages, as costly as the segmentation itself on a large map.
        self._markers_of: tuple[RoomGraph, Time] | None = None  # graph whose markers are not out yet
        self._rooms_pub = self.create_publisher(RoomArray, "rooms", LATCHED)
        self._graph_pub = self.create_publisher(NavGraph, "nav_graph", LATCHED)
        self._labels_pub = self.create_publisher(RoomLabels, "room_labels", LATCHED)
        self._markers_pub = self.create_publisher(MarkerArray, "room_markers", LATCHED)
        self.create_subscription(OccupancyGrid, "map", self._on_map, LATCHED)
        self.create_subscription(EdgeWeights, "edge_weights", self._on_weights, RELIABLE)
        self.create_subscription(ExplorationStatus, "exploration_status", self._on_status, RELIABLE)
        self.create_timer(c.period, self._update)
        self.map_rate, self.error_rate = RateMeter(), RateMeter(window=30.0)
        self._error = ""
        self._summary: dict[str, object] = {}
        self._updates = 0  # maps segmented
        Diagnostics(self, self._health)

    def _health(self) -> list[Health]:
        """WARN before the first map; ERROR when a map could not be segmented in the last 30 s."""
        age = self.map_rate.age()
        if age is None:
            level, message = Level.WARN, "waiting for map"
        elif self.error_rate.rate():
            level, message = Level.ERROR, f"map skipped: {self._error}"
        else:
            level, message = Level.OK, "ok"
        values: dict[str, object] = {"map_age_s": "none yet" if age is None else age, "maps": self.map_rate.total}
        values.update(self._summary)
        values["exploration_finished"] = self._complete
        return [Health.of("segmentation", level, message, values)]

    def _on_map(self, msg: OccupancyGrid) -> None:
        self.map_rate.tick()
        digest = map_digest(msg)
        if digest == self._digest:
            return  # the same map again (the robot stands still): nothing to re-segment
        self._digest = digest
        self._map = msg
        self._fresh = True

    def _on_weights(self, msg: EdgeWeights) -> None:
        changed = False
        for e in msg.edges:
            key = (min(e.from_id, e.to_id), max(e.from_id, e.to_id))
            value = (e.travel_time, e.length)
            if self.builder.predicted.get(key) != value:
                self.builder.predicted[key] = value
                changed = True
        self._reweigh = self._reweigh or (changed and self._map is not None)

    def _on_status(self, msg: ExplorationStatus) -> None:
        complete = msg.state == ExplorationStatus.STATE_FINISHED
        if complete and not self._complete:
            self.get_logger().info("exploration finished: every room is confirmed")
        self._fresh = self._fresh or (complete != self._complete and self._map is not None)
        self._complete = complete

    def _publish_markers(self) -> None:
        """The last graph's markers, once someone subscribes to them (latched: a late RViz
        gets them on its first timer tick)."""
        if self._markers_of is None or self._markers_pub.get_subscription_count() == 0:
            return
        (rg, stamp), self._markers_of = self._markers_of, None
        self._markers_pub.publish(markers_msg(rg, stamp, self.config.map_frame))

    def _update(self) -> None:
        self._publish_markers()
        if self._map is None or not (self._fresh or self._reweigh):
            return
        stamp = self._map.header.stamp
        f = self.config.map_frame
        if not self._fresh:
            self._reweigh = False
            rg = self.builder.reweigh()
            if rg is not None:
                self._graph_pub.publish(graph_msg(rg, stamp, f))
                self._markers_of = (rg, stamp)
                self._publish_markers()
            return
        started = time.monotonic()
        if not self._pacer.ready(started):
            return  # the last update's share of wall time is not spent yet
        self._fresh = self._reweigh = False
        try:
            grid = grid_from_msg(self._map)
        except GridError as exc:
            self._error = str(exc)
            self.error_rate.tick()
            self.get_logger().warn(f"map skipped: {exc}", throttle_duration_sec=5.0)
            return
        t0 = time.perf_counter()
        rg = self.builder.update(grid, self._complete)
        self._updates += 1
        self._rooms_pub.publish(rooms_msg(rg, stamp, f))
        self._graph_pub.publish(graph_msg(rg, stamp, f))
        self._labels_pub.publish(labels_msg(rg, stamp, f))
        self._markers_of = (rg, stamp)
        self._publish_markers()
        self._pacer.done(started, time.monotonic())
        n_conf = sum(r.confirmed for r in rg.segmentation.rooms.values())
        self._summary = {
            "rooms": len(rg.segmentation.rooms),
            "rooms_confirmed": n_conf,
            "doorways": len(rg.doors),
            "subnetworks": len(set(rg.subnetworks.values())),
            "segmentation_s": time.perf_counter() - t0,
            "updates": self._updates,
        }
        self.get_logger().info(
            f"{len(rg.segmentation.rooms)} rooms ({n_conf} confirmed), {len(rg.doors)} doorways, "
            f"{len(set(rg.subnetworks.values()))} subnetworks in {time.perf_counter() - t0:.2f} s",
            throttle_duration_sec=10.0,
        )


def main(args: list[str] | None = None) -> None:
    run_node(RoomSegmenterNode, args)


if __name__ == "__main__":
    main()
