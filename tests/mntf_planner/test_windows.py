"""Searches in a box of the map (fmm.Window) and the rooms' boxes (hierarchical.RoomBoxes)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import building

from mntf_common.core.world import labels_path_for, load_labels, load_world
from mntf_planner.core.clearance import ClearanceMap
from mntf_planner.core.fmm import Window, extract_path, geodesic_field
from mntf_planner.core.hierarchical import RoomBoxes, rooms_bbox
from mntf_planner.errors import NoValidPath


@pytest.fixture(scope="module")
def office() -> tuple[ClearanceMap, np.ndarray]:
    path = building("office")
    world = load_world(path)
    return ClearanceMap(world.grid, 0.3), load_labels(labels_path_for(path), world.grid.data.shape)


def test_a_window_gives_the_distances_and_path_of_the_same_mask_over_the_whole_map(office) -> None:  # type: ignore[no-untyped-def]
    cmap, labels = office
    room = int(np.bincount(labels[labels > 0]).argmax())
    r0, r1, c0, c1 = RoomBoxes(labels).box(room)  # type: ignore[misc]
    r0, c0 = max(r0 - 3, 0), max(c0 - 3, 0)
    mask = labels[r0 : r1 + 3, c0 : c1 + 3] == room
    whole = np.zeros(labels.shape, dtype=bool)
    whole[r0 : r0 + mask.shape[0], c0 : c0 + mask.shape[1]] = mask
    cells = np.argwhere(whole & cmap.safe)
    goal = (int(cells[0, 0]), int(cells[0, 1]))
    start = (int(cells[-1, 0]), int(cells[-1, 1]))
    full = geodesic_field(cmap, goal, whole)
    boxed = geodesic_field(cmap, goal, Window(r0, c0, mask))
    # Both keep only the box of what is reachable, not a field over the whole map.
    assert boxed.offset == full.offset and boxed.distance.size < labels.size / 4
    rr, cc = np.nonzero(np.isfinite(full.distance))
    rr, cc = rr + full.offset[0], cc + full.offset[1]
    assert len(rr) > 100 and np.allclose(boxed.at(rr, cc), full.at(rr, cc))
    assert np.isinf(boxed.at([0, labels.shape[0] - 1], [0, labels.shape[1] - 1])).all()
    assert np.array_equal(extract_path(cmap, boxed, start), extract_path(cmap, full, start))


def test_a_goal_outside_the_window_is_refused(office) -> None:  # type: ignore[no-untyped-def]
    cmap, _ = office
    cells = np.argwhere(cmap.safe)
    r, c = (int(v) for v in cells[len(cells) // 2])
    with pytest.raises(NoValidPath, match="not a safe cell"):
        geodesic_field(cmap, (r, c), Window(r + 5, c + 5, np.ones((4, 4), dtype=bool)))
    with pytest.raises(NoValidPath, match="not a safe cell"):
        geodesic_field(cmap, (r, c), Window(0, 0, np.zeros((0, 0), dtype=bool)))


@pytest.mark.parametrize("ids", [(1, 2, 3), (7, 40), (3, 2_000_000_000)])
def test_room_boxes_match_each_rooms_cells(ids: tuple[int, ...]) -> None:
    rng = np.random.default_rng(len(ids))
    labels = np.zeros((40, 60), dtype=np.int32)
    for rid in ids:
        r, c = rng.integers(0, 30), rng.integers(0, 50)
        labels[r : r + rng.integers(2, 10), c : c + rng.integers(2, 10)] = rid
    boxes = RoomBoxes(labels)
    for rid in ids:
        rows, cols = np.nonzero(labels == rid)
        if not len(rows):
            assert boxes.box(rid) is None
            continue
        assert boxes.box(rid) == (rows.min(), rows.max() + 1, cols.min(), cols.max() + 1)
    assert boxes.box(999) is None and boxes.present((999, ids[0])) == (ids[0],)
    assert RoomBoxes(np.zeros((3, 3), dtype=np.int32)).box(1) is None
    if max(ids) < 65536:  # a RoomLabels message's uint16 ids: the same boxes
        narrow = RoomBoxes(labels.astype(np.uint16))
        assert all(narrow.box(rid) == boxes.box(rid) for rid in ids)


def test_rooms_bbox_with_and_without_the_boxes(office) -> None:  # type: ignore[no-untyped-def]
    cmap, labels = office
    rooms = tuple(int(v) for v in np.unique(labels[labels > 0])[:3])
    boxes = RoomBoxes(labels)
    assert rooms_bbox(cmap.grid, labels, rooms, boxes) == rooms_bbox(cmap.grid, labels, rooms)
    rr, cc = np.nonzero(np.isin(labels, rooms))
    x0, y0, x1, y1 = rooms_bbox(cmap.grid, labels, rooms, boxes)
    res = cmap.grid.resolution
    assert np.isclose(x0, cmap.grid.origin_x + (cc.min() - 1) * res)
    assert np.isclose(y1, cmap.grid.origin_y + (rr.max() + 2) * res)
    with pytest.raises(ValueError, match="no cell"):
        rooms_bbox(cmap.grid, labels, (10**6,), boxes)


def _random_pairs(cmap: ClearanceMap, seed: int, n: int) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """``n`` (start, goal) [m] at the centres of random safe cells."""
    rng = np.random.default_rng(seed)
    cells = np.argwhere(cmap.safe)
    out = []
    for _ in range(n):
        a, b = cells[rng.integers(len(cells), size=2)]
        s = cmap.grid.cell_to_world(a[0], a[1])
        g = cmap.grid.cell_to_world(b[0], b[1])
        out.append(((float(s[0]), float(s[1])), (float(g[0]), float(g[1]))))
    return out


def test_windowed_fmm_gives_the_whole_grids_shortest_path(office) -> None:  # type: ignore[no-untyped-def]
    """Random pairs of a generated office: the windowed plan's geodesic is the whole grid's
    (its box's path when provably shortest, else the whole grid solved)."""
    from mntf_planner.core.fmm import plan_fmm, plan_fmm_windowed

    cmap, _ = office
    checked = 0
    for s, g in _random_pairs(cmap, 3, 12):
        try:
            whole = plan_fmm(cmap, s, g)
        except NoValidPath:
            with pytest.raises(NoValidPath):
                plan_fmm_windowed(cmap, s, g, min_margin=1.0)
            continue
        boxed = plan_fmm_windowed(cmap, s, g, min_margin=1.0)
        assert boxed.geodesic == pytest.approx(whole.geodesic, rel=1e-9)
        checked += 1
    assert checked >= 8


def test_windowed_fmm_leaves_a_box_whose_path_is_a_detour() -> None:
    """A wall with its one gap far outside the box: the box holds only a long way round (or
    none), which is no proof; the whole grid is solved and its shorter path returned."""
    from mntf_common.core.grid import GridMap
    from mntf_planner.core.fmm import plan_fmm, plan_fmm_windowed

    data = np.zeros((400, 400), np.int8)
    data[200:204, 0:390] = 100  # a wall across, open only at its right end
    data[150:200, 100:104] = 100  # and a pocket wall near the start
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.1)
    s, g = (5.5, 9.0), (5.5, 10.6)  # 1.6 m apart, the wall between them
    whole = plan_fmm(cmap, s, g)
    boxed = plan_fmm_windowed(cmap, s, g, min_margin=1.0)
    assert whole.geodesic > 20.0  # round the wall's end
    assert boxed.geodesic == pytest.approx(whole.geodesic, rel=1e-9)


def _solved_boxes(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The cell count of each box the planner's grid searches solve from now on (the same
    solver, counted on the way in)."""
    import mntf_planner.core.fmm as fmm

    sizes: list[int] = []
    solve = fmm.geodesic_field

    def counted(cmap, goal_cell, domain=None):  # type: ignore[no-untyped-def]
        sizes.append(domain.mask.size if isinstance(domain, Window) else cmap.safe.size)
        return solve(cmap, goal_cell, domain)

    monkeypatch.setattr(fmm, "geodesic_field", counted)
    return sizes


@pytest.mark.parametrize(
    ("gap_col", "boxes"),
    [
        (90, 2),  # 3 m to the side: no path in the first box, one in the box three times as wide
        (70, 2),  # 2 m to the side: a path in the first box that proves nothing, then one that does
    ],
)
def test_a_box_that_proves_nothing_grows_before_the_whole_grid_is_solved(
    monkeypatch: pytest.MonkeyPatch, gap_col: int, boxes: int
) -> None:
    """A wall between start and goal with a gap a few metres to the side, on a 40 m map: the
    answer is the whole grid's geodesic, found in a grown box a small part of the map, with
    no whole-grid solve."""
    from mntf_common.core.grid import GridMap
    from mntf_planner.core.fmm import StartFields, plan_fmm, plan_fmm_windowed

    data = np.zeros((800, 800), np.int8)
    data[400:404, :] = 100
    data[400:404, gap_col : gap_col + 16] = 0  # a 0.8 m gap
    data[:, 250:254] = 100  # the domain's other half lies behind a wall, through its own gap
    data[700:716, 250:254] = 0
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.1)
    s, g = (1.5, 19.2), (1.5, 21.2)  # 2 m apart, the wall between them
    want = plan_fmm(cmap, s, g)
    sizes = _solved_boxes(monkeypatch)
    fields = StartFields()
    got = plan_fmm_windowed(cmap, s, g, min_margin=1.0, fields=fields)
    assert got.geodesic == pytest.approx(want.geodesic, rel=1e-9) and want.geodesic > 4.0
    assert fields.solves == 0 and len(sizes) == boxes
    assert sizes[0] < sizes[-1] < cmap.safe.size / 10


def test_a_box_bounded_by_the_starts_reach_needs_no_whole_grid_solve(monkeypatch: pytest.MonkeyPatch) -> None:
    """Start and goal by the wall of a closed hall, an inner wall between them: no path from
    the start crosses the hall's walls, so a box edge beyond them is no way out, and a box a
    fraction of the hall proves the way round the inner wall; the hall is never solved whole."""
    from mntf_common.core.grid import GridMap
    from mntf_planner.core.fmm import StartFields, plan_fmm, plan_fmm_windowed

    data = np.zeros((800, 800), np.int8)
    data[100:104, 100:600] = data[296:300, 100:600] = data[100:300, 100:104] = data[100:300, 596:600] = 100
    data[218:222, 100:180] = 100  # from the hall's left wall to 4 m into it
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.1)
    s, g = (5.8, 10.0), (5.8, 12.0)  # 2 m apart, either side of the inner wall
    want = plan_fmm(cmap, s, g)
    sizes = _solved_boxes(monkeypatch)
    fields = StartFields()
    got = plan_fmm_windowed(cmap, s, g, min_margin=1.0, fields=fields)
    assert got.geodesic == pytest.approx(want.geodesic, rel=1e-9) and want.geodesic > 6.0
    hall = 186 * 486  # its safe cells' box
    assert fields.solves == 0 and len(sizes) == 2 and sizes[-1] < hall / 2


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pointers_of_one_descent_give_the_cells_of_each_walk(office, seed: int) -> None:  # type: ignore[no-untyped-def]
    """``descent`` once per field, then ``follow_descent`` per start: the cells (and the
    refusals) of ``extract_path`` walking the field from each start, on a field with unsafe
    cells and a box edge, also at starts off the reachable cells."""
    from mntf_planner.core.fmm import descent, follow_descent

    cmap, labels = office
    rng = np.random.default_rng(seed)
    safe = np.argwhere(cmap.safe)
    goal = tuple(int(v) for v in safe[rng.integers(len(safe))])
    fld = geodesic_field(cmap, goal)
    nxt = descent(fld)
    rows, cols = cmap.safe.shape
    starts = [tuple(int(v) for v in safe[i]) for i in rng.integers(len(safe), size=40)]
    starts += [(int(rng.integers(rows)), int(rng.integers(cols))) for _ in range(20)]
    walked = 0
    for s in starts:
        try:
            want = extract_path(cmap, fld, s)
        except NoValidPath as exc:
            with pytest.raises(NoValidPath, match=str(exc).split(" (")[0]):
                follow_descent(fld, nxt, s)
            continue
        walked += 1
        assert np.array_equal(follow_descent(fld, nxt, s), want), s
    assert walked >= 30


def test_goals_from_one_start_share_one_whole_grid_solve() -> None:
    """Behind a wall open only at its far end every goal needs the whole grid: the field from
    the start serves them all, with the whole grid's geodesics and safe paths from start to
    goal; another start, another map or a cleared cache solves again."""
    from mntf_common.core.grid import GridMap
    from mntf_planner.core.clearance import path_is_safe
    from mntf_planner.core.fmm import StartFields, plan_fmm, plan_fmm_windowed

    data = np.zeros((400, 400), np.int8)
    data[200:204, 0:390] = 100  # a wall across, open only at its right end
    data[300, 300:320] = data[319, 300:320] = data[300:320, 300] = data[300:320, 319] = 100  # a closed pocket
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.1)
    fields = StartFields()
    start = (5.5, 9.0)
    goals = [(5.5, 10.6), (3.0, 11.5), (8.0, 12.0), (1.2, 19.0)]
    for g in goals:
        got = plan_fmm_windowed(cmap, start, g, min_margin=1.0, fields=fields)
        want = plan_fmm(cmap, start, g)
        # The discrete field from the start, read at the goal: the geodesic to 1e-3 of it.
        assert got.geodesic == pytest.approx(want.geodesic, rel=1e-3) and got.geodesic > 20.0
        assert np.allclose(got.points[0], start) and np.allclose(got.points[-1], g)
        assert path_is_safe(cmap, got.points)
        assert got.length == pytest.approx(want.length, rel=0.05)
    assert (fields.solves, fields.hits) == (1, len(goals) - 1)
    plan_fmm_windowed(cmap, (6.0, 9.0), goals[0], min_margin=1.0, fields=fields)
    assert fields.solves == 2  # another start
    plan_fmm_windowed(ClearanceMap(cmap.grid, 0.1), (6.0, 9.0), goals[0], min_margin=1.0, fields=fields)
    assert fields.solves == 3  # another clearance map (a new map)
    fields.clear()
    plan_fmm_windowed(ClearanceMap(cmap.grid, 0.1), (6.0, 9.0), goals[0], min_margin=1.0, fields=fields)
    assert fields.solves == 4
    with pytest.raises(NoValidPath, match="do not reach"):
        plan_fmm_windowed(cmap, start, (15.5, 15.5), min_margin=1.0, fields=fields)  # in the closed pocket
    assert (fields.solves, fields.refusals) == (4, 1)  # refused by the flood, no solve


def test_reach_is_what_fast_marching_reaches() -> None:
    """Two safe regions touching only at a corner are two components (the solver's stencil and
    the descent join axis neighbours only), a pocket is its own, and every cell's reach agrees
    with where the whole grid's field from the start is finite."""
    from mntf_common.core.grid import GridMap
    from mntf_planner.core.fmm import reach

    data = np.full((60, 60), 100, np.int8)
    data[5:30, 5:30] = 0  # a room
    data[30:55, 30:55] = 0  # another, touching the first at the corner (29, 29) / (30, 30) only
    data[40:50, 5:15] = 0  # a pocket
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.0)
    for start in [(10, 10), (29, 29), (30, 30), (45, 8)]:
        w = reach(cmap, start)
        assert w is not None
        fld = geodesic_field(cmap, start)
        rr, cc = np.mgrid[0:60, 0:60]
        finite = np.isfinite(fld.at(rr.ravel(), cc.ravel())).reshape(60, 60)
        held = np.array([[w.holds((r, c)) for c in range(60)] for r in range(60)])
        assert np.array_equal(held, finite), start
        assert w.mask.shape == (int(finite.any(axis=1).sum()), int(finite.any(axis=0).sum()))
    assert reach(cmap, (0, 0)) is None and reach(cmap, (-1, 3)) is None and reach(cmap, (3, 60)) is None


def test_refusals_by_reach_agree_with_whole_grid_solves(office) -> None:  # type: ignore[no-untyped-def]
    """Random pairs at a radius that closes some doorways: a pair the whole grid has no path
    for is refused without a solve, every other one gets the whole grid's geodesic."""
    from mntf_planner.core.fmm import StartFields, plan_fmm, plan_fmm_windowed

    cmap0, _ = office
    cmap = ClearanceMap(cmap0.grid, 0.45)
    fields = StartFields()
    refused = planned = 0
    for s, g in _random_pairs(cmap, 5, 16):
        try:
            want = plan_fmm(cmap, s, g)
        except NoValidPath:
            solves = fields.solves
            with pytest.raises(NoValidPath, match="do not reach"):
                plan_fmm_windowed(cmap, s, g, min_margin=1.0, fields=fields)
            assert fields.solves == solves
            refused += 1
            continue
        got = plan_fmm_windowed(cmap, s, g, min_margin=1.0, fields=fields)
        # A box's answer is the goal's field, a whole-grid one the start's: they agree to ~1e-3.
        assert got.geodesic == pytest.approx(want.geodesic, rel=3e-3)
        planned += 1
    assert refused >= 3 and planned >= 3 and fields.refusals == refused
