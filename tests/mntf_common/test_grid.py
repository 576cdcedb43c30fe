"""mntf_common.core.grid: the exact EDT every clearance check uses; which unknown space counts."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHARED_WORLD_NAMES, building, shared_world
from scipy import ndimage

from mntf_common.core.grid import FREE, OCCUPIED, UNKNOWN, GridMap, obstacle_distance, open_unknown, unseen_floor
from mntf_common.core.world import load_world


def _same_as_scipy(free: np.ndarray) -> None:
    want = ndimage.distance_transform_edt(free)
    got = obstacle_distance(free)
    assert got.dtype == np.float64 and got.shape == free.shape
    assert np.array_equal(got, want)


@pytest.mark.parametrize("name", SHARED_WORLD_NAMES)
def test_equals_scipy_on_the_shared_plans(name: str) -> None:
    data = load_world(shared_world(name)).grid.data
    free = (data >= 0) & (data < 50)
    _same_as_scipy(free)
    # Half the plan unknown, as while exploring: distances of tens of metres across it.
    half = free.copy()
    half[: half.shape[0] // 2] = False
    _same_as_scipy(half)


def test_equals_scipy_on_a_generated_building() -> None:
    data = load_world(building("office")).grid.data
    _same_as_scipy((data >= 0) & (data < 50))


@pytest.mark.parametrize("seed", range(5))
def test_equals_scipy_on_random_masks(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(1, 300, size=2))
    _same_as_scipy(rng.random(shape) > rng.uniform(0.0, 0.999))


def test_edges_of_the_grid_are_not_obstacles() -> None:
    free = np.ones((40, 70), dtype=bool)
    free[3, 5] = False
    _same_as_scipy(free)
    assert obstacle_distance(free)[39, 69] == pytest.approx(np.hypot(36, 64))


def test_no_obstacle_anywhere_is_infinitely_far() -> None:
    assert np.isinf(obstacle_distance(np.ones((5, 6), dtype=bool))).all()
    assert not obstacle_distance(np.zeros((5, 6), dtype=bool)).any()


def test_float32_distance_is_the_float64_one_rounded() -> None:
    """In cells, the float32 transform is the float64 one rounded (the correctly rounded square
    root of the same integers); in metres it is within a rounding of it."""
    rng = np.random.default_rng(3)
    free = rng.random((150, 200)) > 0.01
    d64 = obstacle_distance(free)
    d32 = obstacle_distance(free, dtype=np.float32)
    assert d32.dtype == np.float32 and np.array_equal(d32, d64.astype(np.float32))
    m32 = obstacle_distance(free, 0.05, np.float32)
    assert m32.dtype == np.float32
    np.testing.assert_allclose(m32, d64 * 0.05, rtol=3e-7, atol=0)
    assert np.array_equal(obstacle_distance(free, 0.05), d64 * 0.05)
    with pytest.raises(ValueError, match="dtype"):
        obstacle_distance(free, dtype=np.float16)  # type: ignore[arg-type]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("seed", range(6))
def test_distance_updated_where_the_map_changed_equals_the_whole_transform(seed: int, dtype: type) -> None:
    """obstacle_distance_update: walls and open space, then patches of cells turned free (a
    sweep uncovering unknown space) or blocked, near an edge or in the middle; in cells and in
    metres, in either precision, the same bits as the whole transform."""
    from mntf_common.core.grid import obstacle_distance, obstacle_distance_update

    rng = np.random.default_rng(seed)
    scale = 1.0 if seed % 2 else 0.05
    free = rng.random((120, 170)) > 0.02
    free[40, 10:150] = False
    free[:, 85] = False
    d = obstacle_distance(free, scale, dtype)
    for _ in range(5):
        new = free.copy()
        r, c = int(rng.integers(0, 110)), int(rng.integers(0, 160))
        h, w = int(rng.integers(1, 30)), int(rng.integers(1, 30))
        new[r : r + h, c : c + w] = rng.random() < 0.5
        new[rng.integers(0, 120, 3), rng.integers(0, 170, 3)] ^= True  # scattered flips too
        got = obstacle_distance_update(free, d, new, scale)
        assert got.dtype == dtype and np.array_equal(got, obstacle_distance(new, scale, dtype))
        free, d = new, got


def test_distance_update_edge_cases() -> None:
    from mntf_common.core.grid import obstacle_distance, obstacle_distance_update

    free = np.ones((30, 40), bool)
    d = obstacle_distance(free)  # all free: inf everywhere
    new = free.copy()
    new[3, 4] = False
    assert np.array_equal(obstacle_distance_update(free, d, new), obstacle_distance(new))
    back = obstacle_distance_update(new, obstacle_distance(new), free)  # the only obstacle gone
    assert np.isinf(back).all()
    same = obstacle_distance(new)
    assert obstacle_distance_update(new, same, new.copy()) is same  # nothing changed
    grown = np.ones((31, 40), bool)
    assert np.array_equal(obstacle_distance_update(new, same, grown), obstacle_distance(grown))


def test_unseen_floor_keeps_thin_unknown_away_from_walls() -> None:
    data = np.full((80, 120), FREE, np.int8)
    data[:, 0] = data[:, -1] = data[0] = data[-1] = OCCUPIED
    data[10:70, 20:26] = UNKNOWN  # a 0.3 m thick wall's inside ...
    data[10:70, 19] = data[10:70, 26] = OCCUPIED  # ... between its two faces
    data[30:40, 19] = UNKNOWN  # a 0.5 m stretch of one face no ray hit
    data[40:44, 60:100] = UNKNOWN  # a 0.2 m gap across open floor, 2 m long
    data[:, 110:] = UNKNOWN  # wide unknown space
    grid = GridMap(data, 0.05, 0.0, 0.0)
    wide = open_unknown(grid, 0.4)
    floor = unseen_floor(grid, 0.4)
    assert np.array_equal(floor & ~wide, floor ^ wide)  # only ever adds to open_unknown
    assert not floor[10:70, 19:27].any()  # the wall stays a wall
    assert floor[40:44, 60:100].sum() > 0.8 * 4 * 40  # the floor gap counts, but ...
    assert not wide[40:44, 60:100].any()  # ... open_unknown leaves it out
    assert floor[:, 112:119].all()
    # What it adds lies farther than 0.4 m from every occupied cell.
    near = obstacle_distance(data != OCCUPIED) * 0.05 <= 0.4
    assert not (floor & ~wide & near).any()


@pytest.mark.parametrize(
    "box",
    [
        (0, 80, 0, 120),  # the whole map
        (0, 12, 0, 20),  # the corner: the crop meets the map's own border
        (25, 50, 15, 30),  # across the thick wall and its unhit face
        (38, 46, 55, 70),  # one end of the floor gap
        (60, 80, 100, 120),  # against the wide unknown space and the map's edge
        (-5, 200, 110, 500),  # larger than the map: clipped
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_unseen_floor_on_a_box_equals_the_whole_maps(box: tuple[int, int, int, int], seed: int) -> None:
    rng = np.random.default_rng(seed)
    data = np.full((80, 120), FREE, np.int8)
    data[:, 0] = data[:, -1] = data[0] = data[-1] = OCCUPIED
    data[10:70, 20:26] = UNKNOWN
    data[10:70, 19] = data[10:70, 26] = OCCUPIED
    data[30:40, 19] = UNKNOWN
    data[40:44, 60:100] = UNKNOWN
    data[:, 110:] = UNKNOWN
    data[rng.random(data.shape) < 0.01] = UNKNOWN  # specks: a sparse scan's holes
    data[rng.random(data.shape) < 0.005] = OCCUPIED
    grid = GridMap(data, 0.05, 0.0, 0.0)
    whole = unseen_floor(grid, 0.4)
    r0, r1, c0, c1 = max(box[0], 0), min(box[1], 80), max(box[2], 0), min(box[3], 120)
    assert np.array_equal(unseen_floor(grid, 0.4, box=box), whole[r0:r1, c0:c1])
