"""One update of the high level (paper Sec. IV.A): segment, find doorways, weigh edges, assign.

Shared by the room_segmenter node, ``mntf segment`` and the benchmark, so that the offline and
the online results come from the same code and parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from mntf_common.core.grid import GridMap
from mntf_mapping.core.graph import (
    Door,
    DoorRegistry,
    Edge,
    GraphOptions,
    RoomDistances,
    SubnetworkAssigner,
    room_edges,
)
from mntf_mapping.core.rooms import RoomSegmenter, Segmentation, SegmentationOptions


@dataclass(frozen=True, eq=False)
class RoomGraph:
    segmentation: Segmentation
    doors: list[Door]
    edges: list[Edge]
    subnetworks: dict[int, int]  # room id -> subnetwork id


class RoomGraphBuilder:
    def __init__(self, seg_opts: SegmentationOptions, graph_opts: GraphOptions) -> None:
        self.segmenter = RoomSegmenter(seg_opts)
        self.doors = DoorRegistry(graph_opts)
        self.assigner = SubnetworkAssigner(graph_opts)
        self.distances = RoomDistances()
        self.graph_opts = graph_opts
        # Travel times the trainer predicted: (door a, door b) with a < b -> (seconds, metres).
        self.predicted: dict[tuple[int, int], tuple[float, float]] = {}
        self._last: RoomGraph | None = None
        self._estimated: list[Edge] = []  # the last update's edges before predictions

    def update(self, grid: GridMap, complete: bool = False) -> RoomGraph:
        """``complete``: exploration has finished, every room is confirmed (``RoomSegmenter.segment``)."""
        seg = self.segmenter.segment(grid, complete)
        doors = self.doors.doors(seg)
        self._estimated = room_edges(seg, doors, self.graph_opts, self.distances)
        nets = self.assigner.assign(seg, doors)
        self._last = RoomGraph(seg, doors, [self._with_prediction(e) for e in self._estimated], nets)
        return self._last

    def reweigh(self) -> RoomGraph | None:
        """The last graph with the current ``predicted`` travel times, for new predictions on an
        unchanged map: no re-segmentation (about a second on an 800 m^2 office, which every
        prediction would cost again). None before the first ``update``."""
        if self._last is None:
            return None
        self._last = replace(self._last, edges=[self._with_prediction(e) for e in self._estimated])
        return self._last

    def _with_prediction(self, e: Edge) -> Edge:
        key = (min(e.a, e.b), max(e.a, e.b))
        hit = self.predicted.get(key)
        if hit is None:
            return e
        return replace(e, travel_time=hit[0], length=hit[1], predicted=True)
