"""Grid answers on 2 x 2 blocks (fmm.CoarseField) for starts whose reach spans a large box."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SHARED_WORLDS

from mntf_common.core.grid import GridMap
from mntf_common.core.world import load_world
from mntf_planner.core.clearance import ClearanceMap, path_is_safe, polyline_length
from mntf_planner.core.fmm import StartFields, plan_fmm, plan_fmm_windowed
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import NoValidPath


def _marched(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The cell count of each array the fast marching solver gets from now on."""
    import mntf_planner.core.fmm as fmm

    sizes: list[int] = []
    solve = fmm.skfmm.distance

    def counted(phi, dx):  # type: ignore[no-untyped-def]
        sizes.append(int(np.size(phi)))
        return solve(phi, dx=dx)

    monkeypatch.setattr(fmm.skfmm, "distance", counted)
    return sizes


@pytest.fixture(scope="module")
def office_d() -> ClearanceMap:
    path = SHARED_WORLDS / "ipa_office_d.yaml"
    if not path.exists():
        pytest.skip(f"{path} is not there (the shared worlds)")
    return ClearanceMap(load_world(path).grid, 0.3)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_far_goals_are_planned_on_blocks_near_the_shortest_path(
    office_d: ClearanceMap, monkeypatch: pytest.MonkeyPatch, seed: int
) -> None:
    """Random far goals from one start on a real floor plan, every reach box above the
    threshold: each answer is safe and at most 3 % (and 0.3 m) longer than the grid's own
    shortest path, those the blocks serve with no march of the grid's own cells, all from
    one march of a quarter of the reach's box."""
    cmap = office_d
    rng = np.random.default_rng(seed)
    safe = np.argwhere(cmap.safe)
    fields = StartFields()
    start_cell = safe[rng.integers(len(safe))]
    sx, sy = cmap.grid.cell_to_world(start_cell[0], start_cell[1])
    start = (float(sx), float(sy))
    box = fields.reach_box(cmap, (int(start_cell[0]), int(start_cell[1])))
    assert box is not None
    reach_cells = (box[1] - box[0]) * (box[3] - box[2])
    goals = []
    while len(goals) < 6:
        gc = safe[rng.integers(len(safe))]
        gx, gy = cmap.grid.cell_to_world(gc[0], gc[1])
        if np.hypot(gx - sx, gy - sy) > 15.0:
            goals.append((float(gx), float(gy)))
    want = {}
    for g in goals:
        try:
            want[g] = plan_fmm(cmap, start, g)
        except NoValidPath:  # in another component at this radius
            continue
    sizes = _marched(monkeypatch)
    served = 0
    for g, w in want.items():
        before = fields.coarse_misses
        got = plan_fmm_windowed(cmap, start, g, fields=fields, coarse_cells=1)
        assert path_is_safe(cmap, got.points)
        assert np.allclose(got.points[0], start) and np.allclose(got.points[-1], g)
        assert got.length <= 1.03 * w.length + 0.3
        served += fields.coarse_misses == before
    assert len(want) >= 4 and served >= len(want) - 1
    assert fields.coarse_solves == 1
    assert sizes and sizes[0] <= reach_cells / 4 + 1
    if fields.coarse_misses == 0:
        assert fields.solves == 0 and max(sizes) <= reach_cells / 4 + 1


def test_a_passage_narrower_than_a_block_is_planned_on_the_grids_own_cells() -> None:
    """A wall whose only gap leaves one column of safe cells: no block crosses it, so the
    goal behind it is planned on the whole grid, the grid's shortest path as before."""
    data = np.zeros((400, 400), np.int8)
    data[200:204, :] = 100
    data[200:204, 300:305] = 0  # five free cells: one safe column at a 0.1 m radius
    cmap = ClearanceMap(GridMap(data, 0.05, 0.0, 0.0), 0.1)
    s, g = (2.0, 5.0), (2.0, 15.0)
    want = plan_fmm(cmap, s, g)
    fields = StartFields()
    got = plan_fmm_windowed(cmap, s, g, fields=fields, coarse_cells=1)
    assert fields.coarse_solves == 1 and fields.coarse_misses == 1 and fields.solves == 1
    # The field from the start, in float32, against the one from the goal.
    assert got.geodesic == pytest.approx(want.geodesic, rel=1e-4)
    # The whole grid's field is kept for this start now, and serves its next goals first.
    near = plan_fmm_windowed(cmap, s, (18.0, 3.0), fields=fields, coarse_cells=1)
    assert near.geodesic == pytest.approx(plan_fmm(cmap, s, (18.0, 3.0)).geodesic, rel=1e-4)
    assert fields.coarse_misses == 1


@pytest.mark.parametrize(("coarse_cells", "coarse"), [(0, False), (1, True), (10**9, False)])
def test_the_planner_plans_on_blocks_only_past_its_option(coarse_cells: int, coarse: bool) -> None:
    """``PlannerOptions.grid_coarse_cells``: 0 never, a box larger than it on blocks."""
    data = np.zeros((300, 300), np.int8)
    data[100:104, 0:250] = 100
    grid = GridMap(data, 0.05, 0.0, 0.0)
    planner = Planner(PlannerOptions(robot_radius=0.1, grid_coarse_cells=coarse_cells))
    planner.set_map(grid)
    s, g = (2.0, 2.0), (2.0, 12.0)
    out = planner.plan(s, g)
    exact = plan_fmm(ClearanceMap(grid, 0.1), s, g)
    assert planner.coarse_solves == ((1, 0) if coarse else (0, 0))
    assert out.length <= 1.03 * exact.length + 0.3
    assert polyline_length(out.points) == pytest.approx(out.length)
