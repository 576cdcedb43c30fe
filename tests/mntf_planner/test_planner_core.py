"""Planner core: FMM paths on the shared worlds and every request error code."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import building

from mntf_common.core.world import load_world
from mntf_planner.core.clearance import path_is_safe
from mntf_planner.core.codes import PlanErrorCode
from mntf_planner.core.fmm import plan_fmm
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import NoMap, PlanningError


@pytest.fixture(scope="module")
def office() -> Planner:
    planner = Planner(PlannerOptions(robot_radius=0.3))
    planner.set_map(load_world(building("office")).grid)
    return planner


def random_safe_points(planner: Planner, n: int, seed: int) -> np.ndarray:
    cm = planner.clearance()
    cells = np.argwhere(cm.safe)
    pick = cells[np.random.default_rng(seed).integers(len(cells), size=n)]
    x, y = cm.grid.cell_to_world(pick[:, 0], pick[:, 1])
    return np.column_stack([x, y])


def test_random_pairs_give_valid_paths_close_to_the_geodesic(office: Planner) -> None:
    pts = random_safe_points(office, 20, seed=1)
    cm = office.clearance()
    ratios = []
    for a, b in zip(pts[::2], pts[1::2], strict=False):
        try:
            gp = plan_fmm(cm, tuple(a), tuple(b))
        except PlanningError as exc:
            assert exc.code == PlanErrorCode.NO_VALID_PATH  # a disconnected pocket of the plan
            continue
        assert path_is_safe(cm, gp.points)
        assert np.allclose(gp.points[0], a) and np.allclose(gp.points[-1], b)
        ratios.append(gp.length / max(gp.geodesic, 1e-6))
    assert len(ratios) >= 7
    # Shortcutting keeps the path at or below the staircase FMM geodesic, never far above.
    assert float(np.median(ratios)) < 1.05


@pytest.mark.parametrize(
    ("start", "goal", "code"),
    [
        ((-5.0, 5.0), (10.0, 10.0), PlanErrorCode.START_OUTSIDE_MAP),
        ("free", (500.0, 5.0), PlanErrorCode.GOAL_OUTSIDE_MAP),
        ((float("nan"), 1.0), "free", PlanErrorCode.INVALID_REQUEST),
        ("wall", "free", PlanErrorCode.START_OCCUPIED),
        ("free", "wall", PlanErrorCode.GOAL_OCCUPIED),
        ("unknown", "free", PlanErrorCode.START_UNKNOWN),
        ("free", "unknown", PlanErrorCode.GOAL_UNKNOWN),
    ],
)
def test_bad_requests_get_their_code(office: Planner, start: object, goal: object, code: PlanErrorCode) -> None:
    grid = office.grid
    assert grid is not None
    free = tuple(random_safe_points(office, 1, seed=3)[0])
    wall_cell = np.argwhere(grid.data == 100)[0]
    unknown_cell = np.argwhere(grid.data < 0)[0]
    named = {
        "free": free,
        "wall": tuple(float(v) for v in grid.cell_to_world(*wall_cell)),
        "unknown": tuple(float(v) for v in grid.cell_to_world(*unknown_cell)),
    }
    s = named.get(start, start) if isinstance(start, str) else start
    g = named.get(goal, goal) if isinstance(goal, str) else goal
    with pytest.raises(PlanningError) as err:
        office.plan(s, g)  # type: ignore[arg-type]
    assert err.value.code == code
    assert str(err.value)


def test_no_map_and_bad_radius() -> None:
    p = Planner(PlannerOptions())
    with pytest.raises(NoMap):
        p.plan((0.0, 0.0), (1.0, 1.0))
    p.set_map(load_world(building("house")).grid)
    with pytest.raises(PlanningError) as err:
        p.plan((1.0, 1.0), (2.0, 2.0), robot_radius=-1.0)
    assert err.value.code == PlanErrorCode.INVALID_REQUEST


def test_codes_match_the_service_definition() -> None:
    from mntf_msgs.srv import PlanPath

    for code in PlanErrorCode:
        assert getattr(PlanPath.Response, code.name) == int(code)


def test_views_weighed_from_one_start_share_the_whole_map_solve() -> None:
    """Grid answers from one start (an explorer weighing candidate views) solve the whole map
    once while the map stays; a new map drops the field and solves again. Behind a wall open
    only at its far end no box around a pair proves its path: each needs the whole map."""
    from mntf_common.core.grid import GridMap

    data = np.zeros((400, 400), np.int8)
    data[200:204, 0:390] = 100
    grid = GridMap(data, 0.05, 0.0, 0.0)
    planner = Planner(PlannerOptions(robot_radius=0.1))
    planner.set_map(grid)
    cm = planner.clearance()
    start = (5.5, 9.0)
    goals = [(5.5, 10.6), (3.0, 11.5), (8.0, 12.0), (1.2, 19.0), (12.0, 14.0)]
    for goal in goals:
        out = planner.plan(start, goal)
        assert out.planner == "fmm" and out.length > 20.0 and path_is_safe(cm, out.points)
        assert np.allclose(out.points[0], start) and np.allclose(out.points[-1], goal)
    assert planner.whole_map_solves == (1, len(goals) - 1)
    planner.set_map(grid.with_data(grid.data.copy()))  # a new map, the same cells
    planner.plan(start, goals[0])
    assert planner.whole_map_solves == (2, len(goals) - 1)
    # A goal sealed off from the start: refused with no solve.
    sealed = grid.data.copy()
    sealed[300, 300:320] = sealed[319, 300:320] = sealed[300:320, 300] = sealed[300:320, 319] = 100
    planner.set_map(grid.with_data(sealed))
    with pytest.raises(PlanningError) as err:
        planner.plan(start, (15.5, 15.5))
    assert err.value.code == PlanErrorCode.NO_VALID_PATH
    assert planner.whole_map_solves == (2, len(goals) - 1) and planner.whole_map_refusals == 1


def test_map_sized_work_runs_one_step_at_a_time() -> None:
    """A grid request waits while other map-sized work (a rebuild converting its layout under
    ``map_work``) runs, and goes on once it is done: on a map whose clearance map is built (its
    box solve waits) and on a new map (its clearance map waits too)."""
    import threading

    from mntf_common.core.grid import GridMap

    data = np.zeros((200, 200), np.int8)
    grid = GridMap(data, 0.05, 0.0, 0.0)
    planner = Planner(PlannerOptions(robot_radius=0.1))
    planner.set_map(grid)
    planner.plan((1.0, 1.0), (2.0, 2.0))  # this map's clearance map is built
    holding, release = threading.Event(), threading.Event()

    def rebuild() -> None:
        with planner.map_work():
            holding.set()
            release.wait(10.0)

    holder = threading.Thread(target=rebuild)
    holder.start()
    assert holding.wait(5.0)
    done = [threading.Event(), threading.Event()]

    def request(i: int) -> None:
        if i:
            planner.set_map(grid.with_data(data.copy()))  # a new map: its clearance map is map work
        planner.plan((1.5, 1.0), (3.0, 3.0), timeout=30.0)  # another start: a solve of its own
        done[i].set()

    for i in (0, 1):
        waiter = threading.Thread(target=request, args=(i,))
        waiter.start()
        assert not done[i].wait(0.5)  # waits for the rebuild's step
        if i:
            release.set()
            assert done[1].wait(10.0) and done[0].wait(10.0)
        waiter.join(timeout=0.0)
    holder.join()
