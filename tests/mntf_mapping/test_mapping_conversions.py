"""Message conversions of mntf_mapping, without rclpy.init."""

from __future__ import annotations

from builtin_interfaces.msg import Time

from mntf_mapping.conversions import markers_msg
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions
from mntf_sim.core.building import BuildingOptions, generate_building


def test_room_cubes_every_0_2_m_thinned_to_a_cap() -> None:
    b = generate_building(BuildingOptions(rooms=12, seed=5, furniture_per_room=(0, 0)))
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(b.grid)
    cubes = [m for m in markers_msg(rg, Time()).markers if m.ns == "rooms"][0]
    free_m2 = float((rg.segmentation.labels > 0).sum()) * b.grid.resolution**2
    assert abs(len(cubes.points) - free_m2 / 0.04) < 0.1 * free_m2 / 0.04  # one per 0.2 m x 0.2 m
    assert cubes.scale.x == 0.2
    few = [m for m in markers_msg(rg, Time(), max_cubes=500).markers if m.ns == "rooms"][0]
    assert 100 < len(few.points) <= 500 and few.scale.x > 0.2
    assert {c.a for c in few.colors} <= {0.8, 0.35}
    entry = [m for m in markers_msg(rg, Time()).markers if m.ns == "entry_points"][0]
    assert len(entry.points) == len(rg.doors)
