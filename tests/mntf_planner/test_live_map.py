"""The live planner's two maps and its encoder caches (core, no DDS).

While exploring, the latest map arrives every second and the roadmap trails it by a build:
requests are checked on the latest map, planned by the roadmap where its older map covers
them, else on the latest map with FMM; encoder caches are rebuilt only for networks whose
rooms changed (``FieldLoader``).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from mntf_common.core.grid import OCCUPIED, UNKNOWN, GridMap
from mntf_fields.core.checkpoint import save_checkpoint
from mntf_fields.core.config import FieldConfig
from mntf_fields.core.model import TimeField
from mntf_planner.core.clearance import ClearanceMap, path_is_safe
from mntf_planner.core.hierarchical import DoorNode, RoomLayout
from mntf_planner.core.models import FieldLoader
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import GoalOccupied, GoalUnknown, IncompatibleModel

RES = 0.05  # [m]


def two_rooms(unknown_right: bool) -> tuple[GridMap, RoomLayout]:
    """Two 2 x 2 m rooms joined by a 1 m door at x = 2 m; optionally the far half of the right
    room still unexplored (as the roadmap's older map sees it)."""
    data = np.zeros((42, 83), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[:, 41] = OCCUPIED
    data[11:31, 41] = 0
    if unknown_right:
        data[1:-1, 62:-1] = UNKNOWN
    labels = np.zeros(data.shape, np.int32)
    labels[1:-1, 1:41] = 1
    labels[1:-1, 42:-1] = 2
    labels[data != 0] = 0
    layout = RoomLayout(labels, (DoorNode(7, 41 * RES + RES / 2, 21 * RES, (1, 2)),), {1: -1, 2: -1})
    return GridMap(data, RES, 0.0, 0.0), layout


@pytest.fixture
def stale() -> tuple[Planner, GridMap, GridMap]:
    """A planner whose roadmap was built on the older map, then given the latest one."""
    old, layout = two_rooms(unknown_right=True)
    new, _ = two_rooms(unknown_right=False)
    planner = Planner(PlannerOptions(robot_radius=0.2))
    planner.set_map(old)
    planner.set_roadmap(old, layout, [])
    planner.set_map(new)
    return planner, old, new


def test_set_map_keeps_the_roadmap_and_becomes_the_map_requests_are_checked_on(stale) -> None:  # type: ignore[no-untyped-def]
    planner, old, new = stale
    assert planner.grid is new and planner.roadmap is not None and planner.roadmap.grid is old
    assert not planner.roadmap_current
    # A live rebuild that finishes on the old map keeps the latest one; a bundle replaces it.
    _, layout = two_rooms(unknown_right=True)
    planner.set_roadmap(old, layout, [], keep_map=True)
    assert planner.grid is new and not planner.roadmap_current
    planner.set_roadmap(new, two_rooms(unknown_right=False)[1], [], keep_map=True)
    assert planner.grid is new and planner.roadmap_current
    planner.set_roadmap(old, layout, [])
    assert planner.grid is old and planner.roadmap_current


def test_a_rebuild_on_the_latest_map_reuses_its_clearance_map() -> None:
    grid, layout = two_rooms(unknown_right=False)
    planner = Planner(PlannerOptions(robot_radius=0.2))
    planner.set_map(grid)
    served = planner.clearance()  # built for a request on the latest map
    planner.set_roadmap(grid, layout, [], keep_map=True)
    assert planner.clearance() is served and planner.roadmap_current
    # Another map (an equal copy) gets a clearance map of its own.
    copy = GridMap(grid.data.copy(), RES, 0.0, 0.0)
    planner.set_roadmap(copy, layout, [])
    assert planner.clearance() is not served and planner.grid is copy


def test_goal_the_roadmap_has_not_seen_is_planned_on_the_latest_map(stale) -> None:  # type: ignore[no-untyped-def]
    planner, old, new = stale
    start, goal = (0.5, 1.0), (3.8, 1.0)  # the goal is unexplored on the roadmap's map
    out = planner.plan(start, goal)
    assert out.planner == "fmm" and out.room_sequence == ()  # whole-grid FMM, no graph route
    assert path_is_safe(ClearanceMap(new, 0.2), out.points)
    # Not a network's failure: a neural-only request gets the same answer.
    assert planner.plan(start, goal, neural_only=True).room_sequence == ()
    # What the roadmap's map covers is still routed through the graph.
    inside = planner.plan(start, (2.6, 1.0))
    assert inside.room_sequence == (1, 2)
    # Planned on the old map alone, the same goal is refused: the situation the two maps fix.
    alone = Planner(PlannerOptions(robot_radius=0.2))
    alone.set_roadmap(old, two_rooms(unknown_right=True)[1], [])
    with pytest.raises(GoalUnknown):
        alone.plan(start, goal)


def test_answers_are_checked_on_the_latest_map() -> None:
    old, layout = two_rooms(unknown_right=False)
    data = old.data.copy()
    data[14:28, 18:22] = OCCUPIED  # a new obstacle in the left room, on the straight line
    data[35, 10] = OCCUPIED  # and one where the old map had the goal free
    new = GridMap(data, RES, 0.0, 0.0)
    planner = Planner(PlannerOptions(robot_radius=0.2))
    planner.set_roadmap(old, layout, [])
    planner.set_map(new)
    start, goal = (0.3, 1.05), (1.7, 1.05)
    out = planner.plan(start, goal)
    assert path_is_safe(ClearanceMap(new, 0.2), out.points)
    assert not path_is_safe(ClearanceMap(new, 0.2), np.array([start, goal]))
    with pytest.raises(GoalOccupied):
        planner.plan(start, (10 * RES, 35 * RES))


def _checkpoint(path: Path, nid: int, rooms: list[int], centre: tuple[float, float]) -> Path:
    cfg = FieldConfig()
    model = TimeField(cfg.model, cfg.seed)
    extra = {"subnetwork": nid, "rooms": rooms, "centre": list(centre), "extent": 2.0}
    return save_checkpoint(path, model, cfg, extra)


def test_field_loader_rebuilds_only_what_changed(tmp_path: Path) -> None:
    grid, layout = two_rooms(unknown_right=False)
    a = _checkpoint(tmp_path / "a.safetensors", 1, [1], (1.0, 1.0))
    b = _checkpoint(tmp_path / "b.safetensors", 2, [2], (3.0, 1.0))
    loader = FieldLoader()
    fa = loader.field(a, grid, layout.labels)
    fb = loader.field(b, grid, layout.labels)
    assert (loader.built, loader.reused) == (2, 0)
    loader.prune()
    # Room 2 shrinks (re-segmented); room 1 is as it was: only network 2's cache is rebuilt.
    labels = layout.labels.copy()
    labels[:, 70:] = 0
    assert loader.field(a, grid, labels) is fa
    fb2 = loader.field(b, grid, labels)
    assert fb2 is not fb and fb2.cache.cols < fb.cache.cols
    assert (loader.built, loader.reused) == (1, 1)
    # New weights in the same file (the trainer's next checkpoint) are read again.
    st = a.stat()
    _checkpoint(a, 1, [1], (1.0, 1.0))
    os.utime(a, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert loader.field(a, grid, labels) is not fa
    loader.prune()
    assert len(loader) == 3  # all this round used: both versions of network 1, network 2
    # A build that uses only network 1 leaves only its cache held.
    loader.field(a, grid, labels)
    loader.prune()
    assert len(loader) == 1
    # A network none of whose rooms is on the map is refused, by name.
    with pytest.raises(IncompatibleModel, match="none of the rooms"):
        loader.field(b, grid, np.where(labels == 2, 0, labels))


def four_rooms(blocked_room: int = 0) -> tuple[GridMap, RoomLayout]:
    """Rooms 1-4 in a row, 2 x 2 m each, joined by doors; optionally a new obstacle (a box
    seen since) in the middle of one room."""
    data = np.zeros((42, 165), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    labels = np.zeros(data.shape, np.int32)
    doors = []
    for k in range(4):
        labels[1:-1, 1 + 41 * k : 41 * (k + 1)] = k + 1
        if k:
            data[:, 41 * k] = OCCUPIED
            data[11:31, 41 * k] = 0
            doors.append(DoorNode(10 + k, 41 * k * RES + RES / 2, 21 * RES, (k, k + 1)))
    if blocked_room:
        c = 41 * (blocked_room - 1) + 23  # clear of the doorway shared with the room before
        data[18:25, c - 3 : c + 4] = OCCUPIED
    labels[data != 0] = 0
    return GridMap(data, RES, 0.0, 0.0), RoomLayout(labels, tuple(doors), {k: -1 for k in range(1, 5)})


def test_grid_segments_are_reused_across_builds_where_their_room_did_not_change() -> None:
    planner = Planner(PlannerOptions(robot_radius=0.2))
    first = planner.set_roadmap(*four_rooms(), [])
    assert len(first.edge) == 2  # rooms 2 and 3 have two entry points each: one segment each
    again = planner.set_roadmap(*four_rooms(), [])
    assert all(again.edge[k].points is first.edge[k].points for k in first.edge)
    # A box seen in room 3: its segment is planned again (around it), room 2's is kept.
    grid, layout = four_rooms(blocked_room=3)
    changed = planner.set_roadmap(grid, layout, [])
    by_room = {seg.room: (k, seg) for k, seg in changed.edge.items()}
    k2, k3 = by_room[2][0], by_room[3][0]
    assert changed.edge[k2].points is first.edge[k2].points
    assert changed.edge[k3].points is not first.edge[k3].points
    assert path_is_safe(ClearanceMap(grid, 0.2), changed.edge[k3].points)
    assert not path_is_safe(ClearanceMap(grid, 0.2), first.edge[k3].points)
