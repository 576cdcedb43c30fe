"""map_publisher: publishes a known map_server world on ``map`` (like nav2's map_server).

Used to plan on a known floor plan without exploring, and by tests. The map is latched
(reliable, transient local, depth 1); ``load_map`` (nav_msgs/srv/LoadMap, map_server's service)
swaps in another world at run time. A world that cannot be read is logged with the file and
the problem, and the node keeps serving the previous map (or none).
"""

from __future__ import annotations

from dataclasses import dataclass

from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import LoadMap
from rclpy.node import Node

from mntf_common.conversions import grid_to_msg
from mntf_common.core.health import Health, Level
from mntf_common.core.world import load_world
from mntf_common.diagnostics import Diagnostics
from mntf_common.errors import WorldError
from mntf_common.params import declare_config, param
from mntf_common.qos import LATCHED
from mntf_common.spinning import run_node


@dataclass(frozen=True)
class MapPublisherConfig:
    yaml_filename: str = param("", "map_server world YAML to publish at start-up (empty: none)")
    frame_id: str = param("map", "Frame of the published map")


NODE_CONFIG = MapPublisherConfig


class MapPublisherNode(Node):
    def __init__(self) -> None:
        super().__init__("map_publisher")
        self.config = declare_config(self, MapPublisherConfig)
        self._pub = self.create_publisher(OccupancyGrid, "map", LATCHED)
        self._world = ""  # what is published: "name: cols x rows cells at resolution"
        self._error = ""  # why the last load failed
        Diagnostics(self, self._health)
        self.create_service(LoadMap, "load_map", self._on_load_map)
        if self.config.yaml_filename:
            self._load(self.config.yaml_filename)
        else:
            self.get_logger().warn("no yaml_filename given; call load_map to publish a world")

    def _load(self, path: str) -> OccupancyGrid | None:
        try:
            world = load_world(path)
        except WorldError as exc:
            self._error = str(exc)
            self.get_logger().error(str(exc))
            return None
        self._error = ""
        msg = grid_to_msg(world.grid, self.get_clock().now().to_msg(), self.config.frame_id)
        self._pub.publish(msg)
        g = world.grid
        self._world = f"{world.name}: {g.cols} x {g.rows} cells at {g.resolution} m"
        self.get_logger().info(f"published {self._world}")
        return msg

    def _health(self) -> list[Health]:
        """ERROR when the last world failed to load; WARN while none is published."""
        if self._error:
            level, message = Level.ERROR, f"world not loaded: {self._error}"
        elif not self._world:
            level, message = Level.WARN, "no world published yet (yaml_filename or load_map)"
        else:
            level, message = Level.OK, "ok"
        return [Health.of("map", level, message, {"world": self._world or "none"})]

    def _on_load_map(self, request: LoadMap.Request, response: LoadMap.Response) -> LoadMap.Response:
        msg = self._load(request.map_url.removeprefix("file://"))
        if msg is None:
            response.result = LoadMap.Response.RESULT_INVALID_MAP_DATA
        else:
            response.map = msg
            response.result = LoadMap.Response.RESULT_SUCCESS
        return response


def main(args: list[str] | None = None) -> None:
    run_node(MapPublisherNode, args)


if __name__ == "__main__":
    main()
