"""Message conversions of mntf_mapping, without rclpy.init."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time

from mntf_common.core.grid import OCCUPIED, GridMap
from mntf_mapping.conversions import markers_msg, rooms_msg
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import Room, SegmentationOptions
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


def test_room_polygons_are_cell_centre_corners_and_kept_for_a_frozen_room() -> None:
    data = np.zeros((80, 120), np.int8)  # one 5.9 x 3.9 m room inside walls, 0.05 m cells
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    builder = RoomGraphBuilder(SegmentationOptions(), GraphOptions())
    grid = GridMap(data, 0.05, -1.0, 2.0)
    rg = builder.update(grid, complete=True)
    (room,) = rg.segmentation.rooms.values()
    corners = {(round(p.x, 3), round(p.y, 3)) for p in rooms_msg(rg, Time()).rooms[0].polygon.points}
    assert corners == {(-0.925, 2.075), (4.925, 2.075), (4.925, 5.925), (-0.925, 5.925)}
    # The map grows by a margin on every side (its origin moves): the frozen room is the same
    # object with the same outline, and its polygon stays where it was in the map frame.
    grown = GridMap(np.pad(data, 10, constant_values=OCCUPIED), 0.05, -1.5, 1.5)
    again = builder.update(grown, complete=True)
    assert again.segmentation.rooms[room.id] is room and room.outline is room.outline
    moved = {(round(p.x, 3), round(p.y, 3)) for p in rooms_msg(again, Time()).rooms[0].polygon.points}
    assert moved == corners
    assert Room(9, np.zeros((0, 2), np.int64), True).outline.shape == (0, 2)


def test_labels_from_msg_as_int32_copies_and_as_uint16_shares_the_message() -> None:
    from mntf_common.errors import MessageError
    from mntf_mapping.conversions import labels_from_msg, labels_msg

    b = generate_building(BuildingOptions(rooms=6, seed=2, furniture_per_room=(0, 0)))
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(b.grid)
    msg = labels_msg(rg, Time())
    wide = labels_from_msg(msg)
    narrow = labels_from_msg(msg, np.uint16)
    assert wide.dtype == np.int32 and narrow.dtype == np.uint16
    assert np.array_equal(wide, rg.segmentation.labels) and np.array_equal(narrow, wide)
    assert np.shares_memory(narrow, np.frombuffer(msg.data, dtype=np.uint16))
    assert not np.shares_memory(wide, np.frombuffer(msg.data, dtype=np.uint16))
    msg.info.width += 1
    with pytest.raises(MessageError, match="header"):
        labels_from_msg(msg, np.uint16)
