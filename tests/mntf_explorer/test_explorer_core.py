"""Frontier clustering and the backtracking rule (explorer core, no ROS)."""

from __future__ import annotations

import numpy as np

from mntf_common.core.grid import OCCUPIED, UNKNOWN, GridMap
from mntf_explorer.core.explorer import ExplorerOptions, ViewMemory
from mntf_explorer.core.frontiers import (
    FrontierOptions,
    cluster_frontiers,
    escape_point,
    frontier_mask,
    reachable_mask,
)
from mntf_planner.core.clearance import ClearanceMap


def _half_known() -> GridMap:
    """A 6 x 4 m room, its right part unknown; a 1-cell speck of unknown inside the known part."""
    data = np.zeros((80, 120), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[1:-1, 70:-1] = UNKNOWN
    data[40, 20] = UNKNOWN  # isolated: DBSCAN noise, not a frontier worth a view
    return GridMap(data, 0.05, 0.0, 0.0)


def test_frontiers_cluster_and_noise_is_dropped() -> None:
    grid = _half_known()
    mask = frontier_mask(grid)
    assert mask[:, 69].sum() >= 70 and mask[40, 19]
    cmap = ClearanceMap(grid, 0.3)
    clusters, n = cluster_frontiers(grid, cmap.safe, FrontierOptions())
    assert n == int(frontier_mask(grid, FrontierOptions().min_unknown_width).sum())
    assert len(clusters) == 1  # the speck's 4 cells are noise
    c = clusters[0]
    assert abs(c.centre[0] - 3.475) < 0.05 and abs(c.centre[1] - 2.0) < 0.2
    assert c.view is not None and cmap.points_safe(np.array([c.view]))[0]


def test_views_only_where_the_robot_can_drive() -> None:
    grid = _half_known()
    data = grid.data.copy()
    data[:, 40] = OCCUPIED  # a wall between the robot and the frontier
    g2 = GridMap(data, grid.resolution, 0.0, 0.0)
    cmap = ClearanceMap(g2, 0.3)
    reach = reachable_mask(cmap, (1.0, 1.0))
    clusters, _ = cluster_frontiers(g2, reach, FrontierOptions(approach=False))
    assert clusters and all(c.view is None for c in clusters)
    # Approached instead: the reachable cell nearest the frontier, on the robot's side.
    clusters, _ = cluster_frontiers(g2, reach, FrontierOptions())
    views = np.array([c.view for c in clusters])
    assert len(views) and bool(reach[grid.world_to_cell(views[:, 0], views[:, 1])].all())
    assert (views[:, 0] > 1.6).all() and (views[:, 0] < 2.0).all()  # next to the wall at x 2.0 m


def test_a_frontier_beyond_a_sparse_scan_is_approached() -> None:
    # A 20 m room seen from its middle with 1 deg rays (kth_50052751): beyond a few metres
    # unknown stripes lie between the rays, so the reachable area is a disc far short of the
    # room's one open side, and no frontier had a view: exploration ended at 5 %.
    res, n = 0.05, 400
    data = np.full((n, n), UNKNOWN, np.int8)
    cy = cx = n // 2
    for a in np.radians(np.arange(0.0, 360.0, 1.0)):
        r = np.arange(0.0, 9.5, res / 2)
        rr = (cy + r * np.sin(a) / res).astype(int)
        cc = (cx + r * np.cos(a) / res).astype(int)
        data[rr, cc] = 0
    data[:, 5] = OCCUPIED  # walls; the top side (row 395) stays open
    data[:, n - 6] = OCCUPIED
    data[5, :] = OCCUPIED
    grid = GridMap(data, res, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.3)
    robot = (cx * res, cy * res)
    reach = reachable_mask(cmap, robot)
    clusters, _ = cluster_frontiers(grid, reach, FrontierOptions(approach=False))
    assert clusters and all(c.view is None for c in clusters)
    clusters, _ = cluster_frontiers(grid, reach, FrontierOptions())
    views = np.array([c.view for c in clusters])
    assert len(views) and bool(reach[grid.world_to_cell(views[:, 0], views[:, 1])].all())
    assert float(np.hypot(views[:, 0] - robot[0], views[:, 1] - robot[1]).max()) > 1.5  # towards the frontier


def test_a_doorway_narrowed_below_the_margin_does_not_wall_the_robot_in() -> None:
    # Two rooms joined by a 0.7 m doorway: a disc of 0.35 m does not fit through, the bare
    # 0.30 m body does (ipa_office_d: noisy jamb cells, exploration ended inside a room).
    data = np.zeros((80, 160), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[:, 80] = OCCUPIED
    data[33:47, 80] = 0  # 14 free cells
    data[1:-1, 120:-1] = UNKNOWN  # the far room's unknown half
    grid = GridMap(data, 0.05, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.35)
    assert not reachable_mask(cmap, (1.0, 2.0))[40, 100]
    reach = reachable_mask(cmap, (1.0, 2.0), connect_radius=0.30)
    assert reach[40, 100] and not reach[40, 80]  # the far room, but no view in the doorway itself
    clusters, _ = cluster_frontiers(grid, reach, FrontierOptions())
    assert [c for c in clusters if c.view is not None and c.view[0] > 4.1]


def test_a_thin_wedge_seen_through_a_doorway_gets_its_view_at_the_doorway() -> None:
    # A closed room whose one door shows a long thin wedge of rays into unknown space (seen on
    # ipa_lab_c: the wedge's mean lay metres beyond the door, no view, exploration over at 5 %).
    data = np.full((240, 200), UNKNOWN, np.int8)
    data[160:240, 50:151] = OCCUPIED
    data[161:239, 51:150] = 0  # the room: y 8.05-11.95 m
    data[160, 92:109] = 0  # a 0.85 m doorway in its bottom wall
    for k in range(1, 150):  # the wedge: 0.45 m wide at the door, narrowing over 7.5 m
        half = max(1, 4 - k // 40)
        data[160 - k, 100 - half : 100 + half + 1] = 0
    grid = GridMap(data, 0.05, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.3)
    reach = reachable_mask(cmap, (5.0, 10.0))
    clusters, _ = cluster_frontiers(grid, reach, FrontierOptions())
    views = [c.view for c in clusters if c.view is not None]
    assert views, "no view: exploration would end here"
    assert all(abs(v[0] - 5.0) < 0.5 and 8.0 <= v[1] <= 8.7 for v in views)  # just inside the door
    assert all(cmap.points_safe(np.array(views)))


def test_thin_unknown_space_makes_no_frontier_but_a_doorway_does() -> None:
    # A 10 m corridor (y 0.05-1.95 m) under a 0.3 m thick wall whose insides are unknown and
    # whose corridor face is dotted (cells no ray hit); the room beyond it is known, except
    # for one unknown room reached through a doorway at x 8 m (seen on ipa_office_d: the
    # dotted wall was one long frontier the robot visited again and again).
    data = np.zeros((100, 200), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[40:46, 1:-1] = UNKNOWN  # the wall's insides, y 2.0-2.3 m
    data[39, 1:-1] = data[46, 1:-1] = OCCUPIED
    data[39, 5:150:4] = data[39, 6:150:4] = UNKNOWN  # holes in its corridor face
    data[47:99, 140:199] = UNKNOWN  # the unknown room behind, x 7-10 m, walled off
    data[47:99, 139] = OCCUPIED
    data[46, 140:199] = UNKNOWN
    data[39:47, 155:173] = 0  # a 0.9 m doorway through the wall into it
    grid = GridMap(data, 0.05, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.3)
    reach = reachable_mask(cmap, (2.0, 1.0))
    clusters, _ = cluster_frontiers(grid, reach, FrontierOptions())
    assert len(clusters) == 1
    (c,) = clusters
    assert abs(c.centre[0] - 8.2) < 0.5 and c.centre[1] > 2.2  # the doorway's far side
    walls, _ = cluster_frontiers(grid, reach, FrontierOptions(min_unknown_width=0.0))
    assert any(w.centre[0] < 6.0 for w in walls)  # without the rule the dotted wall is one


def slanted_doorway() -> GridMap:
    """A 10 x 2 m corridor under a wall with a doorway at x 8 m into an unknown room, seen at
    a slant: the rays hit its jambs and saw 8 cells of it free."""
    data = np.zeros((100, 200), np.int8)
    data[0, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[40, :] = OCCUPIED
    data[41:, 1:-1] = UNKNOWN  # the room beyond
    data[40, 160:168] = 0  # what the slanted rays saw of the doorway
    return GridMap(data, 0.05, 0.0, 0.0)


def test_a_short_frontier_through_a_doorway_is_offered_as_small() -> None:
    # Freiburg52: exploration ended "no frontier left" with a room behind such a doorway
    # unseen (91 % coverage), because its frontier had fewer than min_cluster_cells cells.
    grid = slanted_doorway()
    cmap = ClearanceMap(grid, 0.3)
    reach = reachable_mask(cmap, (2.0, 1.0))
    clusters, _ = cluster_frontiers(grid, reach, FrontierOptions())
    assert len(clusters) == 1
    (c,) = clusters
    assert 5 <= c.cells < FrontierOptions().min_cluster_cells  # small: visited only when nothing larger is left
    assert abs(c.centre[0] - 8.2) < 0.3 and c.view is not None and reach[grid.world_to_cell(*c.view)]
    assert cluster_frontiers(grid, reach, FrontierOptions(small_cluster_cells=0))[0] == []
    big, _ = cluster_frontiers(_half_known(), ClearanceMap(_half_known(), 0.3).safe, FrontierOptions())
    assert [b.cells >= FrontierOptions().min_cluster_cells for b in big] == [True]


def test_a_view_visited_again_and_again_is_given_up() -> None:
    mem = ViewMemory(ExplorerOptions(max_visits=3, retry_period=10.0))
    (v,) = mem.update([((2.0, 1.0), 12)], (0.0, 0.0))
    assert not mem.visited(v, 0.0) and mem.candidates([v], (2.0, 1.0), 5.0) == []  # waits
    assert not mem.visited(v, 20.0)
    assert mem.visited(v, 40.0) and v.abandoned
    assert mem.update([((2.0, 1.0), 12)], (2.0, 1.0)) == []  # its frontier offered again: still given up


def _line(x0: float, x1: float, y: float) -> np.ndarray:
    """[m] frontier cells 5 cm apart along a line."""
    xs = np.arange(x0, x1, 0.05)
    return np.column_stack([xs, np.full_like(xs, y)])


def test_a_given_up_frontier_that_comes_back_moved_stays_given_up() -> None:
    # A 4 m frontier is visited and given up; as the map around it fills in it shrinks to its
    # left half and its view moves 1.5 m, past match_distance: the same frontier all the same.
    mem = ViewMemory(ExplorerOptions(max_visits=1, match_distance=1.0))
    (v,) = mem.update([((2.0, 0.0), 80)], (0.0, 0.0), [_line(0.0, 4.0, 1.0)])
    assert mem.visited(v, 0.0) and v.abandoned
    assert mem.update([((0.5, 0.0), 40)], (0.0, 0.0), [_line(0.0, 2.0, 1.3)]) == []
    assert mem.given_up_again == 1
    # A frontier mostly elsewhere (a new room next to it) is a new view.
    (w,) = mem.update([((4.5, 0.0), 80)], (0.0, 0.0), [_line(3.5, 7.5, 1.0)])
    assert not w.abandoned and w.id != v.id and mem.given_up_again == 1
    # Without the cells, only the distance rule: a moved view is new (the old behaviour).
    bare = ViewMemory(ExplorerOptions(max_visits=1))
    (b,) = bare.update([((2.0, 0.0), 80)], (0.0, 0.0))
    assert bare.visited(b, 0.0)
    assert [x.id for x in bare.update([((0.5, 0.0), 40)], (0.0, 0.0))] == [b.id + 1]


def test_a_view_abandoned_as_unreachable_remembers_its_cells_too() -> None:
    mem = ViewMemory(ExplorerOptions(max_attempts=1))
    (v,) = mem.update([((2.0, 0.0), 80)], (0.0, 0.0), [_line(0.0, 4.0, 1.0)])
    assert mem.failed(v, (0.0, 0.0), 0.0).kind == "abandon"
    assert mem.update([((3.6, 0.0), 60)], (0.0, 0.0), [_line(1.0, 4.0, 0.8)]) == []


def test_a_view_refused_while_another_is_chosen_waits_and_goes_to_the_grid() -> None:
    mem = ViewMemory(ExplorerOptions(max_attempts=3, retry_period=10.0))
    (v, w) = mem.update([((5.0, 5.0), 20), ((9.0, 1.0), 20)], (1.0, 1.0))
    # The view itself refused: it waits, and no try counts (it may be reachable from nearer).
    assert not mem.refused(w, neural=False, now=0.0)
    assert w.attempts == 0 and not w.grid and mem.candidates([v, w], (1.0, 1.0), 5.0) == [v]
    # A network's rollout refused three times: the networks give it up, no backtrack asked.
    assert [mem.refused(v, neural=True, now=t) for t in (0.0, 20.0, 40.0)] == [False, False, True]
    assert v.grid and v.neural_attempts == 3 and not v.abandoned
    assert not mem.refused(v, neural=True, now=60.0) and v.neural_attempts == 3  # once


def test_backtracking_rule() -> None:
    mem = ViewMemory(ExplorerOptions(max_visits=3, retry_period=10.0))
    live = mem.update([((5.0, 5.0), 20)], robot=(1.0, 1.0))
    (v,) = live
    assert v.observed_from == (1.0, 1.0)
    # The same view next update keeps its id and the pose it was observed from.
    (v2,) = mem.update([((5.3, 5.0), 22)], robot=(3.0, 3.0))
    assert v2.id == v.id and v2.observed_from == (1.0, 1.0)
    # Unreachable from elsewhere: go back to where it was observed.
    d = mem.failed(v2, robot=(3.0, 3.0), now=0.0)
    assert d.kind == "backtrack" and d.goal == (1.0, 1.0)
    assert mem.candidates([v2], (3.0, 3.0), now=5.0) == []  # waiting after the failure
    assert mem.candidates([v2], (3.0, 3.0), now=11.0) == [v2]
    # Unreachable at the observing pose too: wait, then give it up.
    assert mem.failed(v2, robot=(1.1, 1.0), now=11.0).kind == "wait"
    assert mem.failed(v2, robot=(1.1, 1.0), now=22.0).kind == "abandon"
    assert mem.update([((5.3, 5.0), 22)], robot=(1.0, 1.0)) == []  # stays abandoned
    assert mem.reachable(10) and not mem.reachable(10**6) and not mem.reachable(0)


def test_a_robot_too_close_for_the_margin_escapes_to_where_it_fits() -> None:
    # A pillar 0.33 m from the robot: plans keep 0.40 m, so the robot first steps away from
    # it, straight, to the nearest cell where 0.40 m fits (never through the pillar).
    data = np.zeros((80, 80), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[38:42, 30:34] = OCCUPIED  # pillar, x in [1.5, 1.7] m, y in [1.9, 2.1] m
    grid = GridMap(data, 0.05, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.35)
    robot = (2.025, 2.025)
    assert 0.30 <= float(cmap.clearance_at(np.array([robot]))[0]) < 0.40
    esc = escape_point(cmap, robot, 0.40, 0.30, 0.3)
    assert esc is not None
    assert float(cmap.clearance_at(np.array([esc]))[0]) >= 0.40
    assert esc[0] > robot[0] and np.hypot(esc[0] - robot[0], esc[1] - robot[1]) <= 0.3
    assert escape_point(cmap, robot, 0.40, 0.30, 0.02) is None  # too far to step
    assert escape_point(cmap, robot, 1.5, 0.30, 0.3) is None  # fits nowhere near


def _office_with_unknown_blobs(seed: int, border: bool = False) -> GridMap:
    """A generated office with eight 3 m squares of it unknown (dozens of frontier clusters);
    ``border``: its bottom row unknown too."""
    from conftest import building

    from mntf_common.core.world import load_world

    grid = load_world(building("office")).grid
    data = grid.data.copy()
    rng = np.random.default_rng(seed)
    for _ in range(8):
        r, c = rng.integers(0, data.shape[0]), rng.integers(0, data.shape[1])
        data[max(r - 30, 0) : r + 30, max(c - 30, 0) : c + 30] = UNKNOWN
    if border:
        data[0, :] = UNKNOWN
    return GridMap(data, grid.resolution, grid.origin_x, grid.origin_y)


def test_views_are_the_nearest_safe_cells_of_the_whole_map() -> None:
    """The view search looks only at the cells around each cluster; on a building with
    unknown blobs (dozens of clusters) it finds what a search of every safe cell finds: the
    safe cell nearest the cluster's mean, the first of equals in row-major order."""
    g = _office_with_unknown_blobs(seed=3)
    safe = ClearanceMap(g, 0.35).safe
    opts = FrontierOptions(approach=False)
    clusters, _ = cluster_frontiers(g, safe, opts)
    rc = np.argwhere(safe)
    every = np.column_stack(g.cell_to_world(rc[:, 0], rc[:, 1]))
    checked = 0
    for cl in clusters:
        d = np.hypot(*(every - np.array(cl.centre)).T)
        if d.min() <= opts.view_search:
            assert cl.view == tuple(every[int(np.argmin(d))])
            checked += 1
        elif cl.view is not None:  # from the cluster's cells: within reach of one of them
            assert bool(safe[g.world_to_cell(*cl.view)])
    assert checked >= 5


def test_frontier_cells_and_reachable_cells_are_scipys() -> None:
    """OpenCV's dilation and labelling give the cells scipy's binary_dilation and label give
    (the definitions: free cells 4-adjacent to open unknown space; the robot's 8-connected
    component of passable cells, cut to the safe ones)."""
    from scipy import ndimage

    from mntf_common.core.grid import open_unknown

    g = _office_with_unknown_blobs(seed=5, border=True)
    cross = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)
    want = (g.data == 0) & ndimage.binary_dilation(open_unknown(g, 0.4), cross)
    assert want.any() and np.array_equal(frontier_mask(g, 0.4), want)
    cmap = ClearanceMap(g, 0.35)
    passable = cmap.fits(0.3)
    cells = np.argwhere(passable)
    for r, c in cells[np.random.default_rng(5).integers(len(cells), size=5)]:
        lab, _ = ndimage.label(passable, structure=np.ones((3, 3), dtype=bool))
        robot = tuple(float(v) for v in g.cell_to_world(r, c))
        assert np.array_equal(reachable_mask(cmap, robot, 0.3), (lab == lab[r, c]) & cmap.safe)
