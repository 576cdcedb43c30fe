"""The one collision rule of the stack (clearance.py) on hand-made grids."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from mntf_common.core.grid import OCCUPIED, UNKNOWN, GridMap
from mntf_planner.core.clearance import ClearanceMap, centre_path, densify, path_is_safe, paths_safe, polyline_length


def corridor(width_cells: int = 20, length_cells: int = 60, res: float = 0.05) -> GridMap:
    data = np.zeros((width_cells + 2, length_cells), np.int8)
    data[0, :] = OCCUPIED
    data[-1, :] = OCCUPIED
    return GridMap(data, res, 0.0, 0.0)


def test_clearance_and_safe_band() -> None:
    g = corridor()
    cm = ClearanceMap(g, 0.3)
    # Corridor interior spans y in [0.05, 1.05]; its centre line has 0.5 m to each wall face.
    assert cm.clearance_at(np.array([[1.0, 0.55]]))[0] == pytest.approx(0.5, abs=0.03)
    assert cm.points_safe(np.array([[1.0, 0.55]]))[0]
    assert not cm.points_safe(np.array([[1.0, 0.2]]))[0]
    assert not cm.points_safe(np.array([[-1.0, 0.55]]))[0]  # outside the grid


def test_unknown_counts_as_obstacle() -> None:
    g = corridor()
    data = g.data.copy()
    data[:, 30] = UNKNOWN
    cm = ClearanceMap(g.with_data(data), 0.3)
    assert not path_is_safe(cm, np.array([[0.5, 0.55], [2.5, 0.55]]))
    assert path_is_safe(cm, np.array([[0.4, 0.55], [1.0, 0.55]]))


def test_thin_diagonal_wall_is_not_crossed() -> None:
    data = np.zeros((40, 40), np.int8)
    for i in range(40):
        data[i, i] = OCCUPIED  # one-cell diagonal wall
    cm = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.0)
    a, b = np.array([0.5, 1.5]), np.array([1.5, 0.5])
    assert not path_is_safe(cm, np.array([a, b]))


def test_densify_and_length() -> None:
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    d = densify(pts, 0.1)
    assert np.max(np.hypot(*np.diff(d, axis=0).T)) <= 0.1 + 1e-9
    assert np.allclose(d[0], pts[0]) and np.allclose(d[-1], pts[-1])
    assert polyline_length(d) == pytest.approx(3.0)


def test_non_finite_paths_are_unsafe() -> None:
    cm = ClearanceMap(corridor(), 0.1)
    assert not path_is_safe(cm, np.array([[1.0, 0.55], [np.nan, 0.55]]))
    assert not path_is_safe(cm, np.zeros((0, 2)))


def test_many_paths_checked_at_once_agree_with_one_at_a_time() -> None:
    """paths_safe is path_is_safe over a list: random polylines through a room with a pillar,
    single points, empty and non-finite ones."""
    data = np.zeros((60, 80), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[25:35, 35:45] = OCCUPIED
    data[10, 60] = UNKNOWN
    cm = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.15)
    rng = np.random.default_rng(3)
    paths = [rng.uniform([-0.2, -0.2], [4.2, 3.2], size=(int(rng.integers(1, 6)), 2)) for _ in range(300)]
    paths += [np.zeros((0, 2)), np.array([[1.0, np.nan], [2.0, 1.0]]), np.array([[1.0, 1.5]])]
    got = paths_safe(cm, paths)
    assert got.tolist() == [path_is_safe(cm, q) for q in paths]
    assert 20 < got.sum() < len(paths) - 20  # both outcomes met
    assert paths_safe(cm, []).shape == (0,)


def test_another_radius_shares_the_edt_and_agrees_with_a_fresh_map() -> None:
    rng = np.random.default_rng(5)
    data = np.where(rng.random((60, 70)) < 0.04, 100, 0).astype(np.int8)
    grid = GridMap(data, 0.05, -1.0, 2.0)
    base = ClearanceMap(grid, 0.30)
    for radius in (0.0, 0.12, 0.45):
        other = base.with_radius(radius)
        assert other.edt is base.edt and other.robot_radius == radius
        assert np.array_equal(other.safe, ClearanceMap(grid, radius).safe)


@pytest.mark.parametrize("side", [-1, 1])
def test_a_path_grazing_one_jamb_of_a_doorway_moves_to_its_middle(side: int) -> None:
    # A 1 m doorway (20 cells) at x = 2.0-3.0 m in a wall at y = 2 m; the path crosses it a
    # centimetre or two beyond the bare radius from one jamb, as a shortest path bending
    # round that jamb does.
    data = np.zeros((80, 100), np.int8)
    data[39:41, :40] = OCCUPIED
    data[39:41, 60:] = OCCUPIED
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.30)
    jamb = 2.0 if side < 0 else 3.0
    x = jamb - side * 0.34
    path = np.array([[x, 0.5], [x, 3.5]])
    assert path_is_safe(cmap, path)
    moved = centre_path(cmap, path, want=0.40, reach=0.15)
    before = cmap.clearance_at(densify(path, 0.0125))
    after = cmap.clearance_at(densify(moved, 0.0125))
    assert np.allclose(moved[0], path[0]) and np.allclose(moved[-1], path[-1])
    assert after.min() >= 0.40 - 1e-9 > before.min()
    assert path_is_safe(cmap, moved)


def test_a_path_on_the_ridge_of_a_narrow_passage_stays() -> None:
    # A passage 13 cells wide: its middle column has the most clearance there is.
    data = np.zeros((60, 60), np.int8)
    data[:, :20] = OCCUPIED
    data[:, 33:] = OCCUPIED
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.30)
    path = np.array([[1.325, 0.5], [1.325, 2.5]])
    moved = centre_path(cmap, path, want=0.40, reach=0.15)
    assert np.allclose(moved[:, 0], 1.325)


def test_a_clearance_map_updated_from_the_last_equals_a_fresh_one() -> None:
    """ClearanceMap.updated: a sweep turns unknown cells free and finds a wall; the EDT and the
    safe cells equal a fresh map's; a grid placed elsewhere is built fresh."""
    data = np.full((80, 120), UNKNOWN, np.int8)
    data[10:70, 10:60] = 0
    data[10:70, 10] = OCCUPIED
    first = GridMap(data, 0.05, -1.0, 2.0)
    prev = ClearanceMap(first, 0.3)
    swept = data.copy()
    swept[10:70, 60:100] = 0
    swept[10:70, 100] = OCCUPIED
    swept[30:34, 70:74] = OCCUPIED
    grid = first.with_data(swept)
    got = ClearanceMap.updated(prev, grid, 0.25)
    fresh = ClearanceMap(grid, 0.25)
    assert np.array_equal(got.edt, fresh.edt) and np.array_equal(got.safe, fresh.safe)
    assert got.grid is grid and got.robot_radius == 0.25
    assert ClearanceMap.updated(prev, first, 0.3).edt is prev.edt  # nothing changed: shared
    moved = GridMap(swept, 0.05, -0.95, 2.0)
    assert np.array_equal(ClearanceMap.updated(prev, moved, 0.25).edt, ClearanceMap(moved, 0.25).edt)
    assert np.array_equal(ClearanceMap.updated(None, grid, 0.25).safe, fresh.safe)


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_float32_clearance_keeps_the_exact_rule(res: float) -> None:
    """The float32 distances [m] give the safe cells of the rule in exact arithmetic, whose
    squared distances are integers: ``d2 >= ((r + res / 2) / res)^2`` in cells, for radii
    whose threshold falls exactly on a cell distance (0.375 m at 0.05 m) and between them."""
    rng = np.random.default_rng(7)
    data = np.where(rng.random((300, 400)) < 0.004, OCCUPIED, 0).astype(np.int8)
    data[150, 40:360] = OCCUPIED
    data[rng.random(data.shape) < 0.001] = UNKNOWN
    grid = GridMap(data, res, -3.0, 2.0)
    free = (data >= 0) & (data < 50)
    d2 = np.rint(ndimage.distance_transform_edt(free) ** 2)  # integers, exact
    for radius in (0.25, 0.3, 0.35, 0.375, 0.4, 0.45, 0.475, 0.55, 1.0, 1.25):
        cm = ClearanceMap(grid, radius)
        assert cm.edt.dtype == np.float32
        need = (radius + 0.5 * res) / res
        want = d2 >= need * need - 1e-9 * need
        assert np.array_equal(cm.safe, want), radius
