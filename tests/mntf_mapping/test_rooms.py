"""Room segmentation, doorways, graph and subnetworks on generated and real plans (pure)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import shared_world
from scipy import ndimage

from mntf_common.core.grid import FREE, UNKNOWN, GridMap
from mntf_common.core.world import labels_path_for, load_labels, load_world
from mntf_mapping.core.graph import BBox, GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import RoomSegmenter, SegmentationOptions, segment_once
from mntf_sim.core.building import BuildingOptions, generate_building


def best_overlap_f1(pred: np.ndarray, gt: np.ndarray) -> float:
    prec = []
    for p in np.unique(pred[pred > 0]):
        m = pred == p
        v, c = np.unique(gt[m], return_counts=True)
        prec.append(c[v > 0].max() / m.sum() if (v > 0).any() else 0.0)
    rec = []
    for g in np.unique(gt[gt > 0]):
        m = gt == g
        v, c = np.unique(pred[m], return_counts=True)
        rec.append(c[v > 0].max() / m.sum() if (v > 0).any() else 0.0)
    p, r = float(np.mean(prec)), float(np.mean(rec))
    return 2 * p * r / (p + r)


def test_generated_building_rooms_and_doors() -> None:
    b = generate_building(BuildingOptions(rooms=8, seed=0, furniture_per_room=(0, 0)))
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(b.grid)
    assert best_overlap_f1(rg.segmentation.labels, b.labels) > 0.9
    # Every room reaches every other through the graph's doorways.
    rooms = set(rg.segmentation.rooms)
    adj: dict[int, set[int]] = {r: set() for r in rooms}
    for d in rg.doors:
        a, c = d.rooms
        adj[a].add(c)
        adj[c].add(a)
    seen, todo = set(), [min(rooms)]
    while todo:
        r = todo.pop()
        if r not in seen:
            seen.add(r)
            todo += list(adj[r])
    assert seen == rooms
    # Entry points sit in free cells; widths are doors (0.8-1.2 m) or openings where a corridor
    # was split in two (up to its width plus the spine's).
    for d in rg.doors:
        r, c = (int(v) for v in b.grid.world_to_cell(d.x, d.y))
        assert b.grid.data[r, c] == FREE
        assert 0.2 <= d.width <= 5.0
    # Edges join entry points of the same room with positive, finite estimates.
    for e in rg.edges:
        assert e.travel_time > 0 and np.isfinite(e.length) and not e.predicted


@pytest.mark.parametrize("name", ["ipa_Freiburg52_scan", "ipa_lab_c_scan", "ipa_office_d"])
def test_shared_world_segmentation_quality(name: str) -> None:
    """Best-overlap F1 of at least 0.92 (issue 21's goal) on the plans whose ground truth
    labels all their free space; lab_c needs its bays closed by bay lines."""
    w = load_world(shared_world(name))
    gt = load_labels(labels_path_for(w.yaml_path), w.grid.data.shape)
    seg = segment_once(w.grid)
    assert best_overlap_f1(seg.whole_room_labels(), gt) >= 0.92


def test_long_corridor_is_cut_into_pieces_joined_by_doorways() -> None:
    data = np.full((60, 1000), 100, np.int8)
    data[10:50, 10:990] = FREE  # 49 m x 2 m
    grid = GridMap(data, 0.05, 0.0, 0.0)
    rg = RoomGraphBuilder(SegmentationOptions(max_room_length=20.0), GraphOptions()).update(grid)
    seg = rg.segmentation
    assert len(seg.rooms) == 3  # ceil(49 / 20)
    spans = []
    for room in seg.rooms.values():
        assert room.part_of == min(seg.rooms)
        cols = room.cells[:, 1]
        spans.append((int(cols.min()), int(cols.max())))
        assert (cols.max() - cols.min() + 1) * 0.05 <= 20.0
    spans.sort()
    # Cut across the corridor (iso-distance arcs from one end: a few cells of curvature).
    assert all(-8 <= b[0] - a[1] <= 1 for a, b in zip(spans, spans[1:], strict=False))
    assert len(rg.doors) == 2 and all(d.width == pytest.approx(2.0, abs=0.1) for d in rg.doors)
    assert len(np.unique(seg.whole_room_labels()[data == FREE])) == 1
    # Off: one room.
    assert len(segment_once(grid, SegmentationOptions(max_room_length=0.0)).rooms) == 1


def test_confirmed_rooms_are_frozen_while_the_map_grows() -> None:
    b = generate_building(BuildingOptions(rooms=6, seed=2, furniture_per_room=(0, 0)))
    full = b.grid
    seg = RoomSegmenter(SegmentationOptions())
    # Reveal the building from left to right, as exploration would.
    history: dict[int, set[tuple[int, int]]] = {}
    for frac in (0.35, 0.55, 0.75, 1.0):
        data = full.data.copy()
        cut = int(full.cols * frac)
        data[:, cut:] = UNKNOWN
        s = seg.segment(GridMap(data, full.resolution, full.origin_x, full.origin_y))
        for rid, room in s.rooms.items():
            cells = set(map(tuple, room.cells.tolist()))
            if rid in history:
                assert cells == history[rid], f"confirmed room {rid} changed"
            if room.confirmed:
                history.setdefault(rid, cells)
        # A room touching the unknown part is never confirmed.
        for room in s.rooms.values():
            if room.confirmed:
                assert room.cells[:, 1].max() < cut - 1
    assert len(history) >= 4


def test_a_dotted_thick_wall_does_not_keep_its_rooms_open() -> None:
    # Two known 5 x 4 m rooms on either side of a 0.3 m thick wall whose insides are unknown and
    # whose faces have unhit cells (ipa_office_d: after exploration ended, rooms along such
    # walls were never confirmed and got no network). A 1 m opening to unknown space does.
    from mntf_common.core.grid import OCCUPIED

    data = np.zeros((100, 200), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[1:-1, 100:106] = UNKNOWN
    data[1:-1, 99] = data[1:-1, 106] = OCCUPIED
    data[10:24, 99] = data[50:66, 106] = data[70:73, 99] = UNKNOWN  # 0.7 m, 0.8 m, 0.15 m unhit
    grid = GridMap(data, 0.05, 0.0, 0.0)
    seg = segment_once(grid)
    assert len(seg.rooms) == 2 and all(r.confirmed for r in seg.rooms.values())
    assert not any(r.confirmed for r in segment_once(grid, SegmentationOptions(min_unknown_width=0.0)).rooms.values())
    opened = data.copy()
    opened[-1, 20:40] = UNKNOWN  # 1 m of the outer wall unseen, with unknown space beyond
    big = np.full((140, 200), UNKNOWN, np.int8)
    big[:100] = opened
    seg = segment_once(GridMap(big, 0.05, 0.0, 0.0))
    assert sorted(r.confirmed for r in seg.rooms.values()) == [False, True]
    # Once exploration has finished, what is left unknown opens no room.
    done = RoomSegmenter(SegmentationOptions()).segment(GridMap(big, 0.05, 0.0, 0.0), complete=True)
    assert all(r.confirmed for r in done.rooms.values())


def _hall_seen_to_range(spacing_deg: float, tips: float) -> GridMap:
    """A 40 x 30 m hall seen from its middle out to 8 m, rays every ``spacing_deg`` going on
    ``tips`` [m] further with unknown between their tips (a range edge), unknown beyond."""
    from mntf_common.core.grid import OCCUPIED

    res = 0.05
    data = np.full((600, 800), UNKNOWN, np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    rr, cc = np.mgrid[0:600, 0:800]
    centre = (300, 300)
    data[np.hypot(rr - centre[0], cc - centre[1]) * res <= 8.0] = FREE
    for a in np.deg2rad(np.arange(0.0, 360.0, spacing_deg)):
        for d in np.arange(8.0, 8.0 + tips, res / 2):
            data[int(round(centre[0] + d / res * np.sin(a))), int(round(centre[1] + d / res * np.cos(a)))] = FREE
    return GridMap(data, res, 0.0, 0.0)


@pytest.mark.parametrize(("spacing_deg", "tips"), [(1.0, 0.5), (1.0, 1.0), (2.0, 0.4)])
def test_the_ragged_edge_of_a_range_keeps_a_hall_open(spacing_deg: float, tips: float) -> None:
    # The unknown fringe between the tips of rays is thinner than min_unknown_width but lies
    # far from any wall: floor not seen yet. Left out, the hall's edge on it touches unknown
    # space only at the tips, in stretches shorter than max_open_gap, and the pieces of the
    # half-seen hall were confirmed and frozen (the live runs' arcs of tiny rooms).
    grid = _hall_seen_to_range(spacing_deg, tips)
    seg = segment_once(grid)
    edge = {rid for rid, r in seg.rooms.items() if np.hypot(r.cells[:, 0] - 300, r.cells[:, 1] - 300).max() > 150}
    assert edge and not any(seg.rooms[rid].confirmed for rid in edge)
    # Seen all the way to the walls, nothing is left open.
    full = grid.data.copy()
    full[full == UNKNOWN] = FREE
    full[0, :] = full[-1, :] = full[:, 0] = full[:, -1] = 100
    assert all(r.confirmed for r in segment_once(GridMap(full, 0.05, 0.0, 0.0)).rooms.values())


def test_frozen_rooms_survive_a_moving_origin() -> None:
    b = generate_building(BuildingOptions(rooms=4, seed=1, furniture_per_room=(0, 0)))
    g = b.grid
    seg = RoomSegmenter(SegmentationOptions())
    first = seg.segment(g)
    pad = 40  # the map grew by 2 m to the left and bottom
    data = np.full((g.rows + pad, g.cols + pad), UNKNOWN, np.int8)
    data[pad:, pad:] = g.data
    second = seg.segment(GridMap(data, g.resolution, g.origin_x - pad * g.resolution, g.origin_y - pad * g.resolution))
    for rid, room in first.rooms.items():
        if room.confirmed:
            assert np.array_equal(second.rooms[rid].cells, room.cells)
            rr, cc = (room.cells - np.array(second.offset)).T
            assert np.all(second.labels[rr, cc] == rid)


def test_subnetwork_rule() -> None:
    b = generate_building(BuildingOptions(rooms=10, seed=4, furniture_per_room=(0, 0)))
    uncut = SegmentationOptions(max_room_length=0.0)  # the greedy rule meets pieces of a cut corridor late
    rg = RoomGraphBuilder(uncut, GraphOptions(min_overlap=0.0, max_size=1000.0)).update(b.grid)
    # No size limit and no overlap requirement: connected rooms all join one network.
    assert len(set(rg.subnetworks.values())) == 1
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions(min_overlap=0.0, max_size=6.0)).update(b.grid)
    builder_nets = set(rg.subnetworks.values())
    assert len(builder_nets) > 1
    assert BBox(0, 0, 2, 2).intersection_area(BBox(1, 1, 3, 3)) == 1.0


def test_new_predictions_reweigh_the_graph_without_segmenting_again() -> None:
    b = generate_building(BuildingOptions(rooms=5, seed=3, furniture_per_room=(0, 0)))
    builder = RoomGraphBuilder(SegmentationOptions(), GraphOptions())
    assert builder.reweigh() is None  # nothing to re-weigh before the first map
    first = builder.update(b.grid)
    e = first.edges[0]
    builder.predicted[(min(e.a, e.b), max(e.a, e.b))] = (42.0, 7.0)
    again = builder.reweigh()
    assert again is not None and again.segmentation is first.segmentation and again.doors is first.doors
    hit = next(x for x in again.edges if (x.a, x.b) == (e.a, e.b))
    assert hit.predicted and hit.travel_time == 42.0 and hit.length == 7.0
    others = [(x, y) for x, y in zip(again.edges, first.edges, strict=True) if {x.a, x.b} != {e.a, e.b}]
    assert others and all(x.travel_time == y.travel_time for x, y in others)
    # A full update keeps the prediction.
    full = builder.update(b.grid)
    assert next(x for x in full.edges if (x.a, x.b) == (e.a, e.b)).travel_time == 42.0


def test_open_bays_along_a_corridor_become_rooms_of_their_own() -> None:
    # A 1.9 m corridor with four 3 m x 5 m bays open along their whole width (ipa_lab_c's lab
    # bays): eroded, corridor and bays stay one component, small by its eroded area, until the
    # corridor vanishes; only the grown-area limit keeps it eroding. (The corridor then goes
    # to the bays' rooms: no seed is left in it.)
    data = np.full((200, 360), 100, np.int8)
    data[20:58, 10:350] = FREE  # corridor 17 m x 1.9 m
    for k in range(4):
        c0 = 20 + k * 80
        data[58:158, c0 : c0 + 60] = FREE  # bay 3 m x 5 m
    grid = GridMap(data, 0.05, 0.0, 0.0)

    def bay_rooms(opts: SegmentationOptions) -> int:
        labels = segment_once(grid, opts).labels
        rooms = set()
        for k in range(4):
            c0 = 20 + k * 80
            bay = labels[80:158, c0 : c0 + 60]
            v, n = np.unique(bay[bay > 0], return_counts=True)
            rooms.add(int(v[np.argmax(n)]))
        return len(rooms)

    assert bay_rooms(SegmentationOptions(max_grown_area=0.0, max_bay_width=0.0)) == 1
    assert bay_rooms(SegmentationOptions(max_bay_width=0.0)) == 4
    # Bay lines close the bays whatever the erosion does, and the corridor is a room of its own.
    assert bay_rooms(SegmentationOptions(max_grown_area=0.0)) == 4
    labels = segment_once(grid, SegmentationOptions(max_grown_area=0.0)).labels
    corridor = labels[25:53, 15:345]
    assert np.all(corridor == corridor[0, 0]) and corridor[0, 0] not in labels[80:158, 20:80]


def _bays(width_m: float, depth_m: float, res: float = 0.05) -> np.ndarray:
    """A 2 m corridor (rows 20-59) with walls 0.1 m thick hanging below it, ``width_m`` apart
    (free width between them) and ``depth_m`` long, standing on a back wall: three bays, open
    floor beyond the fourth wall."""
    data = np.full((60 + round(depth_m / res) + 20, 400), FREE, np.int8)
    data[:, 0] = data[:, -1] = data[0, :] = data[-1, :] = 100
    data[:20, :] = 100  # the corridor's far wall
    bottom = 60 + round(depth_m / res)
    data[bottom:, :] = 100  # the bays' back wall
    w = round(width_m / res)
    for k in range(4):
        c = 20 + k * (w + 2)
        data[60:bottom, c : c + 2] = 100
    return data


@pytest.mark.parametrize(
    ("width_m", "depth_m", "lines"),
    [(2.4, 5.0, True), (3.9, 5.0, True), (4.2, 5.0, False), (3.0, 2.0, False)],
)
def test_bay_lines_close_the_open_side_of_bays(width_m: float, depth_m: float, lines: bool) -> None:
    """Parallel walls ending level, at most max_bay_width apart and at least as deep as that:
    their ends are joined across the bay's open side, on row 60 (the walls' first row)."""
    from mntf_mapping.core.rooms import door_lines

    res = 0.05
    data = _bays(width_m, depth_m, res)
    free = data == FREE
    got = door_lines(data > 0, free, SegmentationOptions(max_door_width=0.0), res)
    w = round(width_m / res)
    expected = np.zeros_like(free)
    if lines:
        for k in range(3):
            c = 20 + k * (w + 2)
            expected[60, c + 2 : c + 2 + w] = True
    assert np.array_equal(got, expected)


def test_bay_lines_need_level_ends_and_real_ends() -> None:
    from mntf_mapping.core.rooms import door_lines

    res = 0.05
    opts = SegmentationOptions(max_door_width=1.5)
    data = _bays(2.4, 5.0, res)
    # The second wall starts 0.5 m lower: the bays beside it have no level ends.
    data[60:70, 70:72] = FREE
    lines = door_lines(data > 0, data == FREE, opts, res)
    assert lines[60, 22:70].sum() == 0 and lines[60, 72:120].sum() == 0
    assert lines[60, 122:170].all()  # the third bay still closes
    # A 1 m hole in the first wall, level with the second's end (a doorway): neither end of the
    # hole pairs with the walls beside it.
    data = _bays(2.4, 5.0, res)
    data[80:100, 20:22] = FREE
    data[80:100, 70:72] = FREE
    lines = door_lines(data > 0, data == FREE, SegmentationOptions(max_door_width=1.5, max_bay_width=4.0), res)
    assert not lines[79, 22:70].any() and not lines[100, 22:70].any()
    assert lines[60, 22:70].all()  # the bay's open side is still one
    # The first wall's face (column 21) broken for 2.5 m, 2 m below its end: that row of the wall
    # is shorter than the bay is wide, the row behind it is not, and joins the second wall.
    data = _bays(2.4, 5.0, res)
    data[100:150, 21] = FREE
    lines = door_lines(data > 0, data == FREE, opts, res)
    assert lines[60, 22:70].all()


def test_single_room_mode_makes_one_room_and_no_doorways() -> None:
    """The one-network baseline (ANTFields): all free space one room, one subnetwork."""
    b = generate_building(BuildingOptions(rooms=6, seed=1, furniture_per_room=(0, 0)))
    rg = RoomGraphBuilder(SegmentationOptions(single_room=True), GraphOptions()).update(b.grid)
    assert len(rg.segmentation.rooms) == 1 and not rg.doors and not rg.edges
    (room,) = rg.segmentation.rooms.values()
    free = (b.grid.data == FREE).sum()
    assert len(room.cells) >= 0.95 * free and room.confirmed  # a finished plan has no opening
    assert set(rg.subnetworks) == {room.id}
    # While the map grows, the one room stays unconfirmed and keeps its id.
    data = b.grid.data.copy()
    data[:, data.shape[1] // 2 :] = UNKNOWN
    seg = RoomSegmenter(SegmentationOptions(single_room=True))
    first = seg.segment(GridMap(data, b.grid.resolution, b.grid.origin_x, b.grid.origin_y))
    assert len(first.rooms) == 1 and not next(iter(first.rooms.values())).confirmed
    again = seg.segment(b.grid)
    assert set(again.rooms) == set(first.rooms)
    # Confirmed while a closed part is all that is known, it still takes what is seen later.
    closed = b.grid.data.copy()
    closed[:, closed.shape[1] // 2 :] = 100
    seg2 = RoomSegmenter(SegmentationOptions(single_room=True))
    part = seg2.segment(GridMap(closed, b.grid.resolution, b.grid.origin_x, b.grid.origin_y))
    assert len(part.rooms) == 1 and next(iter(part.rooms.values())).confirmed
    whole = seg2.segment(b.grid)
    assert set(whole.rooms) == set(part.rooms) and len(next(iter(whole.rooms.values())).cells) >= 0.95 * free


def _flood_by_rings(labels: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The definition ``_flood`` implements, pass by pass over the whole grid."""
    lab = labels.copy()
    todo = free & (lab == 0)
    while todo.any():
        grown = np.zeros_like(lab)
        grown[1:, :] = np.maximum(grown[1:, :], lab[:-1, :])
        grown[:-1, :] = np.maximum(grown[:-1, :], lab[1:, :])
        grown[:, 1:] = np.maximum(grown[:, 1:], lab[:, :-1])
        grown[:, :-1] = np.maximum(grown[:, :-1], lab[:, 1:])
        take = todo & (grown > 0)
        if not take.any():
            break
        lab[take] = grown[take]
        todo &= ~take
    return lab


@pytest.mark.parametrize("seed", range(6))
def test_wavefront_flood_equals_ring_passes(seed: int) -> None:
    from mntf_mapping.core.rooms import _flood

    rng = np.random.default_rng(seed)
    for _ in range(40):
        h, w = (int(v) for v in rng.integers(1, 50, 2))
        free = rng.random((h, w)) < rng.uniform(0.3, 0.95)
        labels = np.where(rng.random((h, w)) < rng.uniform(0.0, 0.05), rng.integers(1, 6, (h, w)), 0).astype(np.int32)
        if rng.random() < 0.5:
            labels[~free] = 0
        assert np.array_equal(_flood(labels, free), _flood_by_rings(labels, free))


def _same_partition(a: np.ndarray, b: np.ndarray) -> dict[int, int]:
    """The label of ``b`` for each label of ``a`` when both cut the same cells into the same
    rooms (numbered differently); fails otherwise."""
    assert np.array_equal(a > 0, b > 0)
    pairs = np.unique(np.column_stack([a[a > 0], b[b > 0]]), axis=0)
    assert len(np.unique(pairs[:, 0])) == len(pairs) == len(np.unique(pairs[:, 1]))
    return {int(x): int(y) for x, y in pairs}


@pytest.mark.parametrize(("top", "left"), [(0, 0), (7, 13), (30, 2)])
def test_segmenting_each_piece_of_what_is_left_gives_the_same_rooms(top: int, left: int) -> None:
    """Frozen rooms leave parts of the map to segment, here two far apart: each piece in its
    own box gives the same rooms as the whole grid at once (odd offsets included)."""
    from mntf_mapping.core.rooms import _cropped_rooms, _rooms, door_lines, free_mask

    b = generate_building(BuildingOptions(rooms=16, seed=4, furniture_per_room=(0, 2)))
    o = SegmentationOptions(max_room_length=8.0)  # cut long rooms too
    free = free_mask(b.grid, o)
    left_over = np.zeros_like(free)
    rows, cols = free.shape
    left_over[top : top + rows // 2, left : left + cols // 3] = True
    left_over[rows // 2 :, cols * 2 // 3 :] = True
    open_free = free & left_over
    doors = door_lines(b.grid.data > o.free_threshold, open_free, o, b.grid.resolution)
    whole, cut_whole = _rooms(open_free, doors, o, b.grid.resolution)
    boxed, cut_boxed = _cropped_rooms(open_free, doors, o, b.grid.resolution)
    assert whole.max() > 3 and cut_whole and doors.any()  # several rooms, some cut pieces, doors
    assert ndimage.label(open_free, structure=np.ones((3, 3)))[1] >= 2  # several pieces
    same = _same_partition(whole, boxed)
    assert {same[k]: same[v] for k, v in cut_whole.items()} == cut_boxed


def test_pieces_given_what_they_were_given_last_time_keep_their_rooms(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two pieces left to segment; the second call changes one of them: only that one is
    segmented again, and the rooms equal those of a call with no memo."""
    from mntf_mapping.core import rooms as rooms_mod

    b = generate_building(BuildingOptions(rooms=16, seed=4, furniture_per_room=(0, 2)))
    o = SegmentationOptions(max_room_length=8.0)
    res = b.grid.resolution
    free = rooms_mod.free_mask(b.grid, o)
    rows, cols = free.shape
    left_over = np.zeros_like(free)
    left_over[: rows // 2, : cols // 3] = True
    left_over[rows // 2 :, cols * 2 // 3 :] = True
    calls: list[tuple[int, ...]] = []
    real = rooms_mod._rooms

    def counted(open_free: np.ndarray, doors: np.ndarray, o: SegmentationOptions, res: float):  # type: ignore[no-untyped-def]
        calls.append(open_free.shape)
        return real(open_free, doors, o, res)

    monkeypatch.setattr(rooms_mod, "_rooms", counted)
    memo: dict = {}
    for step in range(3):
        open_free = free & left_over
        if step == 2:
            open_free[rows // 2 :, cols * 2 // 3 : cols * 2 // 3 + 40] = False  # one piece shrinks
        doors = rooms_mod.door_lines(b.grid.data > o.free_threshold, open_free, o, res)
        calls.clear()
        plain, cut_plain = rooms_mod._cropped_rooms(open_free, doors, o, res)
        segmented = len(calls)
        calls.clear()
        kept, cut_kept = rooms_mod._cropped_rooms(open_free, doors, o, res, memo)
        assert np.array_equal(kept, plain) and cut_kept == cut_plain
        assert len(calls) == (segmented if step == 0 else 0 if step == 1 else 1), step
    assert segmented >= 2  # several pieces
    # A changed option is no hit.
    calls.clear()
    rooms_mod._cropped_rooms(open_free, doors, SegmentationOptions(max_room_length=9.0), res, memo)
    assert len(calls) == segmented


def test_a_segmenter_reusing_pieces_gives_the_rooms_of_one_that_does_not() -> None:
    b = generate_building(BuildingOptions(rooms=12, seed=5, furniture_per_room=(0, 1)))
    full = b.grid
    reusing, fresh = RoomSegmenter(SegmentationOptions()), RoomSegmenter(SegmentationOptions())
    for frac in (0.3, 0.45, 0.45, 0.6, 0.8, 1.0):
        data = full.data.copy()
        data[:, int(full.cols * frac) :] = UNKNOWN
        grid = GridMap(data, full.resolution, full.origin_x, full.origin_y)
        fresh._pieces.clear()  # no piece of the last call: every piece segmented again
        a, b2 = reusing.segment(grid, complete=frac == 1.0), fresh.segment(grid, complete=frac == 1.0)
        assert np.array_equal(a.labels, b2.labels), frac
        assert {k: (r.confirmed, r.cells.tobytes()) for k, r in a.rooms.items()} == {
            k: (r.confirmed, r.cells.tobytes()) for k, r in b2.rooms.items()
        }


@pytest.mark.parametrize("frac", [0.3, 0.6])
def test_each_rooms_unseen_floor_on_its_crop_equals_the_whole_maps(frac: float) -> None:
    """Confirmation reads the unseen floor next to each candidate on the candidate's own crop
    once rooms are frozen: the same cells as the whole map's, for every room of a half-seen
    building with furniture."""
    from mntf_common.core.grid import unseen_floor
    from mntf_mapping.core.rooms import _dilate

    b = generate_building(BuildingOptions(rooms=12, seed=5, furniture_per_room=(1, 3)))
    data = b.grid.data.copy()
    data[:, int(b.grid.cols * frac) :] = UNKNOWN
    rng = np.random.default_rng(0)
    data[(rng.random(data.shape) < 0.01) & (data == FREE)] = UNKNOWN  # a sparse scan's holes
    grid = GridMap(data, b.grid.resolution, b.grid.origin_x, b.grid.origin_y)
    seg = RoomSegmenter(SegmentationOptions())
    o = seg.opts
    labels = seg.segment(grid).labels
    whole = _dilate(unseen_floor(grid, o.min_unknown_width, o.free_threshold), eight=True)
    slices = [sl for sl in ndimage.find_objects(labels) if sl is not None]
    assert len(slices) >= 4
    for sl in slices:
        assert np.array_equal(seg._near_unknown(grid, sl), whole[sl])


def test_slivers_left_beside_frozen_rooms_get_no_room_and_change_nothing() -> None:
    """Specks of free space outside the part left to segment (the newly seen cells along a
    frozen room's edge) are pieces too small for a seed or a room: skipped, they leave the
    rooms exactly as segmenting the whole grid at once gives them, and stay unlabelled."""
    from mntf_mapping.core.rooms import _cropped_rooms, _rooms, door_lines, free_mask

    b = generate_building(BuildingOptions(rooms=16, seed=4, furniture_per_room=(0, 2)))
    o = SegmentationOptions()
    free = free_mask(b.grid, o)
    rows, cols = free.shape
    left_over = np.zeros_like(free)
    left_over[: rows // 2, : cols // 3] = True
    specks = np.zeros_like(free)
    specks[rows // 2 + 2 :: 9, ::7] = True  # single cells, 8-neighbours of none of the others
    specks[rows // 2 + 6 :: 23, 3::29] = True
    # and a piece just large enough to be a room on its own (pieces are kept from this size)
    side = int(np.ceil(np.sqrt(max(o.min_seed_area, o.min_room_area)) / b.grid.resolution)) + 2
    block = np.zeros_like(free)
    top = rows // 2 + side  # clear of left_over
    r0, c0 = np.argwhere(ndimage.binary_erosion(free, np.ones((side + 4, side + 4)))[top:])[0]
    block[top + r0 - side // 2 :, c0 - side // 2 :][:side, :side] = True
    assert not ndimage.binary_dilation(block, np.ones((3, 3)))[left_over].any()
    specks &= ~ndimage.binary_dilation(block, np.ones((5, 5)))
    open_free = free & (left_over | specks | block)
    lone = open_free & ~left_over & ~block
    assert lone.sum() > 100
    doors = door_lines(b.grid.data > o.free_threshold, open_free, o, b.grid.resolution)
    whole, cut_whole = _rooms(open_free, doors, o, b.grid.resolution)
    boxed, cut_boxed = _cropped_rooms(open_free, doors, o, b.grid.resolution)
    assert whole.max() > 3
    assert not boxed[lone].any() and not whole[lone].any()
    assert boxed[block & free].all()
    same = _same_partition(whole, boxed)
    assert {same[k]: same[v] for k, v in cut_whole.items()} == cut_boxed


def _walled(rows: int, cols: int) -> np.ndarray:
    data = np.full((rows, cols), FREE, np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = 100
    return data


@pytest.mark.parametrize(("gap_m", "is_door"), [(0.9, True), (1.45, True), (1.6, False), (3.0, False)])
def test_door_lines_close_gaps_between_collinear_walls(gap_m: float, is_door: bool) -> None:
    from mntf_mapping.core.rooms import door_lines

    res = 0.05
    data = _walled(120, 200)
    gap = round(gap_m / res)
    data[60:63, 1:80] = 100  # a wall from the left, 3 cells thick
    data[60:63, 80 + gap : -1] = 100  # and its continuation after the gap
    free = data == FREE
    lines = door_lines(data > 0, free, SegmentationOptions(max_door_width=1.5), res)
    if is_door:
        expected = np.zeros_like(free)
        expected[60:63, 80 : 80 + gap] = True  # the gap, as thick as the wall
        assert np.array_equal(lines, expected)
    else:
        assert not lines.any()


def test_door_lines_never_cross_a_corridor_between_thick_walls() -> None:
    """Two 0.5 m walls 1 m apart: cut across, each is a 10-cell run, shorter than it is long
    along the corridor, so no door line spans the corridor."""
    from mntf_mapping.core.rooms import door_lines

    res = 0.05
    data = _walled(200, 120)
    data[1:-1, 20:30] = 100
    data[1:-1, 50:60] = 100  # corridor: columns 30-49, 1 m wide
    lines = door_lines(data > 0, data == FREE, SegmentationOptions(), res)
    assert not lines[:, 30:50].any()


def test_rooms_meet_at_the_door_line_and_closets_join_their_room() -> None:
    """A 4 m x 3 m room behind a 1.2 m door in the wall of a hall ends exactly at the door
    line; a 1.5 m x 1.2 m closet behind a 0.8 m door (under min_closed_room_area) is part of
    the hall."""
    res = 0.05
    data = _walled(260, 300)
    data[100:103, 1:-1] = 100  # wall between hall (rows 103-258) and the rooms above it
    data[1:100, 100:103] = 100  # the room (columns 1-99) and the closet (103-132) side by side
    data[1:100, 133:136] = 100
    data[1:76, 103:133] = 100  # the closet is only 1.2 m deep (rows 76-99)
    data[100:103, 40:64] = FREE  # the room's 1.2 m door
    data[100:103, 108:124] = FREE  # the closet's 0.8 m door
    data[1:100, 136:-1] = 100  # nothing else above the wall
    seg = segment_once(GridMap(data, res, 0.0, 0.0))
    labels = seg.labels
    room, hall = int(labels[50, 50]), int(labels[200, 150])
    assert room != hall and room > 0 and hall > 0
    assert np.all(labels[1:100, 1:100][data[1:100, 1:100] == FREE] == room)
    assert np.all(labels[103:, :][data[103:, :] == FREE] == hall)
    assert set(np.unique(labels[100:103, 40:64])) <= {room, hall}  # the door itself: either side
    assert int(labels[90, 118]) == hall  # the closet


def test_updates_keep_doorways_and_distances_of_confirmed_rooms() -> None:
    """Once every room is confirmed, a later update (a speck of new obstacle beside a doorway,
    as a re-observed map has) keeps every doorway, entry point and estimated edge, and solves
    no room's distances again."""
    from mntf_mapping.core.graph import RoomDistances, room_edges

    b = generate_building(BuildingOptions(rooms=8, seed=2, furniture_per_room=(0, 1)))
    builder = RoomGraphBuilder(SegmentationOptions(), GraphOptions())
    first = builder.update(b.grid, complete=True)
    assert all(r.confirmed for r in first.segmentation.rooms.values()) and len(first.doors) >= 6
    data = b.grid.data.copy()
    d = first.doors[0]
    r, c = (int(v) for v in b.grid.world_to_cell(d.x, d.y))
    data[r + 3, c + 3] = 100
    again = builder.update(GridMap(data, b.grid.resolution, b.grid.origin_x, b.grid.origin_y))
    assert again.doors == first.doors
    assert again.edges == first.edges
    kept = builder.distances
    solved = {rid: v[2] for rid, v in kept._kept.items()}
    room_edges(again.segmentation, again.doors, GraphOptions(), kept)
    assert all(kept._kept[rid][2] is arr for rid, arr in solved.items())
    fresh = room_edges(again.segmentation, again.doors, GraphOptions(), RoomDistances())
    assert fresh == again.edges  # what was kept is what a fresh solve gives


def test_an_unconfirmed_room_with_the_same_cells_keeps_its_distances() -> None:
    """An unconfirmed room is a new object in every segmentation: the same cells and entry
    points take the distances solved for it before; other cells are solved again."""
    from dataclasses import replace

    from mntf_mapping.core.graph import DoorRegistry, RoomDistances, room_edges

    b = generate_building(BuildingOptions(rooms=8, seed=2, furniture_per_room=(0, 1)))
    seg = RoomSegmenter(SegmentationOptions()).segment(b.grid, complete=True)
    doors = DoorRegistry(GraphOptions()).doors(seg)
    kept = RoomDistances()
    first = room_edges(seg, doors, GraphOptions(), kept)
    solved = {rid: v[2] for rid, v in kept._kept.items()}
    assert len(solved) >= 3
    copies = {rid: replace(r, cells=r.cells.copy(), confirmed=False) for rid, r in seg.rooms.items()}
    rid = next(iter(solved))
    copies[rid] = replace(copies[rid], cells=copies[rid].cells[1:])  # one cell fewer
    again = replace(seg, rooms=copies)
    assert room_edges(again, doors, GraphOptions(), kept) == first
    assert all((kept._kept[r][2] is arr) == (r != rid) for r, arr in solved.items())


def test_bay_lines_among_dozens_of_level_ends() -> None:
    """Stretches 0.3 m long on every third row, 2 m apart along it (no floor plan; a map
    message can be anything): each end is level with 26 others within the bay width. Each
    end still tries only its nearest beyond its own wall, and joins the end right below it
    across the two free rows between; the map is still segmented."""
    from mntf_mapping.core.rooms import door_lines

    res = 0.05
    data = np.full((600, 600), FREE, np.int8)
    for c in range(0, 600, 40):
        data[::3, c : c + 6] = 100
    lines = door_lines(data > 0, data == FREE, SegmentationOptions(max_door_width=0.0), res)
    expected = np.zeros_like(lines)
    for r in range(0, 597, 3):
        for c in range(0, 600, 40):
            # a left end at the map's edge has nothing beyond it: no end
            for end in [c + 5] if c == 0 else [c, c + 5]:
                expected[r + 1 : r + 3, end] = True
    assert np.array_equal(lines, expected)
    segment_once(GridMap(data, res, 0.0, 0.0))
