"""The explorer's decisions as a pure, event-driven session (no DDS, no node).

Each test feeds a session events (map, pose, pause/resume, arrival) and drives
``decide(now)`` with the planner's answers, as the node does, checking the commands.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from mntf_common.core.grid import OCCUPIED, UNKNOWN, GridMap
from mntf_explorer.core.explorer import ExplorerOptions, View
from mntf_explorer.core.session import (
    Command,
    ExplorationSession,
    Follow,
    Frontiers,
    Log,
    Phase,
    PlanAnswer,
    PlanRequest,
    SessionOptions,
    Stop,
)
from mntf_planner.core.clearance import densify
from mntf_planner.core.codes import PlanErrorCode as Code

Answer = Callable[[PlanRequest], PlanAnswer | None]


def _half_known(unknown_from: int = 70) -> GridMap:
    """A 6 x 4 m room, unknown from column ``unknown_from`` on: one frontier at x = 3.5 m."""
    data = np.zeros((80, 120), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[1:-1, unknown_from:-1] = UNKNOWN
    return GridMap(data, 0.05, 0.0, 0.0)


def _known() -> GridMap:
    data = np.zeros((80, 120), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    return GridMap(data, 0.05, 0.0, 0.0)


def straight(req: PlanRequest) -> PlanAnswer:
    """A planner that answers the straight line (the room has no obstacle inside)."""
    path = np.array([req.start, req.goal], dtype=np.float64)
    return PlanAnswer(Code.NONE, "", path, float(np.hypot(*(path[1] - path[0]))))


def refuse(req: PlanRequest) -> PlanAnswer:
    return PlanAnswer(Code.NO_VALID_PATH, "no path")


def decide(
    session: ExplorationSession,
    now: float,
    answer: Answer,
    between: Callable[[], None] | None = None,
    prepared: Frontiers | None = None,
) -> tuple[list[Command], list[PlanRequest]]:
    """Run one decision to its end; ``between`` runs while the first request is in flight."""
    asked: list[PlanRequest] = []
    gen = session.decide(now, prepared)
    try:
        req = gen.send(None)
        while True:
            asked.append(req)
            if between is not None and len(asked) == 1:
                between()
            req = gen.send(answer(req))
    except StopIteration as end:
        return list(end.value), asked


def _session(
    grid: GridMap, pose: tuple[float, float, float] = (1.0, 2.0, 0.0), opts: SessionOptions | None = None
) -> ExplorationSession:
    s = ExplorationSession(opts or SessionOptions())
    s.on_map(grid)
    s.on_pose(*pose)
    return s


def _follows(cmds: list[Command]) -> list[Follow]:
    return [c for c in cmds if isinstance(c, Follow)]


def test_the_least_time_view_is_driven_to() -> None:
    s = _session(_half_known())
    cmds, asked = decide(s, 0.0, straight)
    (f,) = _follows(cmds)
    assert asked and s.target is not None and f.goal == s.target.xy
    assert 3.0 < f.goal[0] < 3.5  # the view sits before the frontier at x = 3.5 m
    assert s.following and s.phase == Phase.EXPLORING


def test_a_pause_while_a_plan_is_in_flight_moves_nothing_until_resume() -> None:
    s = _session(_half_known())
    paused: list[list[Command]] = []

    def pause() -> None:
        ok, _msg, cmds = s.pause()
        assert ok
        paused.append(cmds)

    cmds, asked = decide(s, 0.0, straight, between=pause)
    assert len(asked) == 1  # the decision stops at the first answer after the pause
    assert cmds == [] and not s.following and s.phase == Phase.PAUSED
    assert any(isinstance(c, Stop) for c in paused[0])
    assert decide(s, 1.0, straight) == ([], [])  # paused: no decision at all
    assert s.resume() == (True, "resumed")
    cmds, _ = decide(s, 2.0, straight)
    assert _follows(cmds)


def test_a_resume_during_a_paused_plan_voids_it_too() -> None:
    s = _session(_half_known())

    def pause_and_resume() -> None:
        s.pause()
        s.resume()

    cmds, asked = decide(s, 0.0, straight, between=pause_and_resume)
    assert cmds == [] and len(asked) == 1


def test_an_unreachable_view_backtracks_to_where_it_was_observed_then_tries_again() -> None:
    s = _session(_half_known(), pose=(1.0, 2.0, 0.0))
    decide(s, 0.0, straight)  # the view is first seen from (1, 2)
    view = s.target
    assert view is not None and view.observed_from == (1.0, 2.0)
    s.on_arrived()
    # Elsewhere now, the view is unreachable: a backtrack to (1, 2).
    s.target = None
    s.on_pose(2.5, 1.0, 0.0)
    s.memory.views[view.id].retry_at = 0.0

    def only_home(req: PlanRequest) -> PlanAnswer:
        return straight(req) if math.dist(req.goal, (1.0, 2.0)) < 0.1 else refuse(req)

    cmds, _ = decide(s, 20.0, only_home)
    (f,) = _follows(cmds)
    assert f.goal == (1.0, 2.0)
    assert s.phase == Phase.BACKTRACKING and s.backtracking and s.target is view
    assert view.attempts == 1
    # Arrived where it was observed: the view is asked for again, and driven to.
    s.on_pose(1.0, 2.0, 0.0)
    s.on_arrived()
    cmds, asked = decide(s, 21.0, straight)
    assert math.dist(asked[0].goal, view.xy) < 0.35
    assert _follows(cmds) and s.phase == Phase.EXPLORING and not s.backtracking


def test_a_view_that_fails_max_attempts_times_is_given_up() -> None:
    s = _session(_half_known(), pose=(1.0, 2.0, 0.0))
    now = 0.0
    for _ in range(3):
        decide(s, now, refuse)
        now += 100.0  # past retry_period
    assert all(v.abandoned for v in s.memory.views.values())


def test_no_progress_for_stuck_time_of_node_time_backs_out() -> None:
    s = _session(_half_known(), pose=(2.0, 2.0, 0.0))
    decide(s, 100.0, straight)
    assert s.following
    decide(s, 101.0, straight)  # the first decision while following marks the position
    cmds, _ = decide(s, 104.0, straight)  # 3 s without moving: not yet
    assert not any(isinstance(c, Stop) for c in cmds)
    cmds, _ = decide(s, 107.5, straight)  # 6.5 s on the node's (sim) clock
    assert isinstance(cmds[0], Stop) and "stuck" in cmds[0].reason
    assert any(isinstance(c, Log) and c.key == "stuck" for c in cmds)
    (back,) = _follows(cmds)
    assert back.goal == pytest.approx((1.7, 2.0))  # 0.3 m back along the heading
    assert back.options == s.opts.recover


def test_finish_waits_finish_patience_of_node_time() -> None:
    s = _session(_known())
    for now in (50.0, 60.0, 64.9):
        cmds, asked = decide(s, now, straight)
        assert asked == [] and s.phase == Phase.EXPLORING
        assert s.message == "no reachable view: waiting for the map"
    cmds, _ = decide(s, 65.0, straight)
    assert s.phase == Phase.FINISHED
    assert any(isinstance(c, Stop) for c in cmds) and s.message == "no frontier left"


def test_with_max_visits_1_a_first_visit_that_leaves_the_frontier_gives_the_view_up() -> None:
    s, view = _arrived_at_the_view(SessionOptions(views=ExplorerOptions(max_visits=1)))
    decide(s, 10.0, straight)  # dwelling
    cmds, _ = decide(s, 12.0, straight)
    assert view.attempts == 1 and view.abandoned and s.given_up == 1
    assert any(isinstance(c, Log) and c.key == "visited" for c in cmds)


def _unknown_strip() -> GridMap:
    """The half-known room with only its last metre unknown: 5.85 m^2 more free area."""
    return _half_known(unknown_from=100)


def _stalling(stall_time: float = 100.0, stall_gain: float = 3.0) -> ExplorationSession:
    """A session whose map grows only when a test gives it another (the tests refuse every
    plan: the frontier stays)."""
    return _session(_half_known(), opts=SessionOptions(stall_time=stall_time, stall_gain=stall_gain))


def test_a_map_that_stops_growing_ends_exploration_after_stall_time() -> None:
    s = _stalling()
    for now in (0.0, 50.0, 99.9):
        decide(s, now, refuse)
        assert s.phase in (Phase.EXPLORING, Phase.BACKTRACKING)
    cmds, asked = decide(s, 100.0, refuse)
    assert s.phase == Phase.FINISHED and not asked
    assert any(isinstance(c, Stop) for c in cmds)
    assert s.message.startswith("the map stopped growing: 0.0 m² newly mapped in 100 s")
    assert any(isinstance(c, Log) and c.key == "finished" for c in cmds)


def test_growth_of_stall_gain_restarts_the_stall_clock_and_less_does_not() -> None:
    s = _stalling(stall_gain=3.0)
    decide(s, 0.0, refuse)
    s.on_map(_unknown_strip())  # +5.85 m^2
    decide(s, 60.0, refuse)
    decide(s, 159.9, refuse)
    assert s.phase != Phase.FINISHED
    s = _stalling(stall_gain=8.0)
    decide(s, 0.0, refuse)
    s.on_map(_unknown_strip())  # less than the 8 m^2 asked
    decide(s, 60.0, refuse)
    decide(s, 100.0, refuse)
    assert s.phase == Phase.FINISHED and s.message.startswith("the map stopped growing: 5.9 m²")


def test_paused_time_does_not_count_as_a_stall_and_zero_disables_it() -> None:
    s = _stalling()
    decide(s, 0.0, refuse)
    s.pause()
    s.resume()
    decide(s, 500.0, refuse)  # the clock restarts at the first decision after the resume
    decide(s, 599.9, refuse)
    assert s.phase != Phase.FINISHED
    decide(s, 600.0, refuse)
    assert s.phase == Phase.FINISHED and s.message.startswith("the map stopped growing")
    s = _stalling(stall_time=0.0)
    for now in (0.0, 1e4, 1e6):
        decide(s, now, refuse)
    assert s.phase != Phase.FINISHED


def test_a_robot_inside_the_margin_backs_out_by_the_escape_rule() -> None:
    s = _session(_half_known(), pose=(0.3, 2.0, math.pi))  # 0.25 m from the wall at x = 0.05
    assert s.cmap is not None
    need = s.opts.robot_radius + s.opts.monitor_margin
    assert float(s.cmap.clearance_at(np.array([[0.3, 2.0]]))[0]) < need
    cmds, asked = decide(s, 0.0, straight)
    (f,) = _follows(cmds)
    assert asked == [] and f.options == s.opts.recover and s.message.startswith("recovering")
    assert float(s.cmap.clearance_at(np.array([f.goal]))[0]) >= need
    assert math.dist(f.goal, (0.3, 2.0)) <= s.opts.recovery_reach


def test_the_margin_ladder_asks_smaller_radii_only_after_a_refusal() -> None:
    s = _session(_half_known())
    _, asked = decide(s, 0.0, refuse)
    radii = sorted({round(r.radius, 3) for r in asked}, reverse=True)
    o = s.opts
    assert radii == [
        round(o.robot_radius + o.plan_margin, 3),
        round(o.robot_radius + o.monitor_margin, 3),
        round(o.robot_radius, 3),
    ]
    s2 = _session(_half_known())
    _, asked2 = decide(s2, 0.0, straight)
    assert {r.radius for r in asked2} == {o.robot_radius + o.plan_margin}


def test_transient_answers_do_not_count_against_a_view() -> None:
    s = _session(_half_known())
    cmds, _ = decide(s, 0.0, lambda req: PlanAnswer(Code.TIMEOUT, "busy"))
    assert not _follows(cmds) and all(v.attempts == 0 for v in s.memory.views.values())
    assert s.message == "waiting for the planner: busy"
    cmds, _ = decide(s, 1.0, lambda req: None)
    assert s.message == "waiting for the planner: planner timeout"


def test_a_map_change_under_the_path_re_plans() -> None:
    s = _session(_half_known(), pose=(1.0, 2.0, 0.0))
    decide(s, 0.0, straight)
    assert s.path is not None and s.goal is not None
    assert s.grid is not None
    data = s.grid.data.copy()
    data[30:50, 40] = OCCUPIED  # a wall across the straight path
    s.on_map(GridMap(data, 0.05, 0.0, 0.0))
    s.on_pose(1.05, 2.0, 0.0)
    goal = s.goal
    cmds, asked = decide(s, 1.0, refuse)
    assert asked and math.dist(asked[0].goal, goal) < 0.35
    assert any(isinstance(c, Stop) and c.reason.startswith("re-planning failed") for c in cmds)


def test_views_are_asked_neural_only_and_a_failed_rollout_backtracks() -> None:
    s = _session(_half_known(), pose=(1.0, 2.0, 0.0))
    _, asked = decide(s, 0.0, straight)
    assert asked and all(r.neural_only for r in asked)
    assert s.neural_only_plans == len(asked)
    view = s.target
    assert view is not None
    s.on_arrived()
    s.target = None
    s.on_pose(2.5, 1.0, 0.0)
    s.memory.views[view.id].retry_at = 0.0

    def networks_fail(req: PlanRequest) -> PlanAnswer:
        if req.neural_only:
            return PlanAnswer(Code.NO_NEURAL_PATH, "segment 0 (room 1): the network's rollout did not arrive")
        return straight(req)

    cmds, asked = decide(s, 20.0, networks_fail)
    # One neural-only request for the view (no margin ladder for a network's failure), then a
    # grid-backed plan back to where the view was observed.
    assert [r.neural_only for r in asked] == [True, False]
    (f,) = _follows(cmds)
    assert f.goal == (1.0, 2.0) and s.backtracking and s.backtracks == 1 and s.neural_failures == 1


def test_with_neural_only_off_views_keep_the_grid_fallback() -> None:
    s = ExplorationSession(SessionOptions(neural_only=False))
    s.on_map(_half_known())
    s.on_pose(1.0, 2.0, 0.0)
    _, asked = decide(s, 0.0, straight)
    assert asked and not any(r.neural_only for r in asked) and s.neural_only_plans == 0


def test_a_view_the_networks_keep_failing_is_handed_to_the_grid_not_abandoned() -> None:
    s = _session(_half_known(), pose=(1.0, 2.0, 0.0))

    def networks_fail(req: PlanRequest) -> PlanAnswer:
        return PlanAnswer(Code.NO_NEURAL_PATH, "did not arrive") if req.neural_only else straight(req)

    now = 0.0
    for _ in range(3):  # max_attempts neural failures, waiting retry_period in between
        cmds, asked = decide(s, now, networks_fail)
        assert asked and all(r.neural_only for r in asked) and not _follows(cmds)
        now += 11.0
    (view,) = s.memory.views.values()
    assert view.grid and not view.abandoned and s.to_grid == 1 and s.given_up == 0
    cmds, asked = decide(s, now, networks_fail)
    assert asked and not asked[0].neural_only and _follows(cmds)


def test_a_view_refused_while_another_is_reachable_waits_and_goes_to_the_grid() -> None:
    """Two frontiers; the networks never reach the far one. The robot drives to the near one,
    the far one is not asked again within retry_period, and after max_attempts refusals it is
    planned with the grid (no backtrack was needed: the robot had somewhere to go)."""
    grid = _half_known()
    data = grid.data.copy()
    data[1:30, 20:-1] = UNKNOWN  # a second frontier, to the lower right of the robot
    grid = GridMap(data, 0.05, 0.0, 0.0)
    s = _session(grid, pose=(0.6, 2.0, 0.0))

    def far_fails(req: PlanRequest) -> PlanAnswer:
        far = math.dist(req.start, req.goal) >= 2.0
        return PlanAnswer(Code.NO_NEURAL_PATH, "did not arrive") if far and req.neural_only else straight(req)

    cmds, asked = decide(s, 0.0, far_fails)
    assert _follows(cmds) and len({r.goal for r in asked}) == 2 and s.backtracks == 0
    (far,) = [v for v in s.memory.views.values() if v.neural_attempts]
    assert far.retry_at == 10.0 and not far.grid
    # Decide again from where it stands (as after a stop and re-plan), before it arrives.
    s.on_arrived()
    s.target = None
    _, asked = decide(s, 5.0, far_fails)
    assert all(r.goal != far.xy for r in asked)  # waiting
    for now in (11.0, 22.0):
        s.on_arrived()
        s.target = None
        decide(s, now, far_fails)
    assert far.grid and s.to_grid == 1 and not far.abandoned and s.backtracks == 0


def test_views_can_be_ranked_by_path_length_instead_of_time() -> None:
    """Two views: the nearer one predicted slower. Time ranking takes the far one, length the near."""
    grid = _half_known()
    data = grid.data.copy()
    data[1:30, 20:-1] = UNKNOWN  # a second frontier, to the lower right of the robot
    grid = GridMap(data, 0.05, 0.0, 0.0)

    def slow_near(req: PlanRequest) -> PlanAnswer:
        ans = straight(req)
        near = math.dist(req.start, req.goal) < 2.0
        return PlanAnswer(ans.code, "", ans.path, ans.travel_time * (10.0 if near else 1.0))

    picked = {}
    for rank in ("time", "length"):
        s = ExplorationSession(SessionOptions(rank_views=rank))
        s.on_map(grid)
        s.on_pose(0.6, 2.0, 0.0)
        _, asked = decide(s, 0.0, slow_near)
        assert s.target is not None and len({r.goal for r in asked}) >= 2
        picked[rank] = math.dist((0.6, 2.0), s.target.xy)
        assert s.view_choices == 1
    assert picked["length"] < 2.0 <= picked["time"]


def test_small_frontiers_are_visited_only_when_no_larger_one_is_left() -> None:
    # A room whose right part is unknown, and a short frontier (8 cells) at a gap in the wall
    # on the left: the large frontier is chosen while it lasts, the short one after, and
    # exploration ends only when both are gone.
    data = _half_known().data.copy()
    data[30:50, 0] = UNKNOWN
    data[30:50, 1] = OCCUPIED
    data[36:44, 1] = 0  # 8 free cells looking out through the gap
    grid = GridMap(data, 0.05, 0.0, 0.0)
    s = _session(grid, (2.0, 2.0, 0.0))
    cmds, asked = decide(s, 0.0, straight)
    assert asked and all(r.goal[0] > 2.5 for r in asked)  # only the large frontier's view
    assert _follows(cmds)
    data[1:-1, 70:-1] = 0  # the large frontier seen: only the short one is left
    s.on_map(GridMap(data, 0.05, 0.0, 0.0))
    s.on_arrived()
    cmds, asked = decide(s, 1.0, straight)
    assert asked and all(r.goal[0] < 1.0 for r in asked)  # the short one, not the end
    assert not any(isinstance(c, Stop) for c in cmds)


def test_frontiers_clustered_outside_the_decision_are_the_ones_it_uses() -> None:
    """The node clusters before it takes its lock; the decision uses that answer while it is
    the one it would compute (same map, the robot among the same reachable cells)."""
    grid = _half_known()
    s = _session(grid)
    assert s.grid is not None and s.cmap is not None and s.pose is not None
    ready = s.frontiers(s.grid, s.cmap, s.pose)
    assert ready.covers((1.0, 2.0)) and ready.covers((2.0, 1.0))
    alone, _ = decide(_session(grid), 0.0, straight)
    cmds, _ = decide(s, 0.0, straight, prepared=ready)
    assert [f.goal for f in _follows(cmds)] == [f.goal for f in _follows(alone)]
    # A prepared answer saying "no frontier" is what decides, as long as it applies...
    s = _session(grid)
    mine = s.frontiers(s.grid, s.cmap, s.pose)  # type: ignore[arg-type]
    empty = Frontiers(mine.grid, mine.cmap, mine.reach, ([], 0), mine.component)
    cmds, asked = decide(s, 0.0, straight, prepared=empty)
    assert not asked and not _follows(cmds) and s.message == "no reachable view: waiting for the map"
    # ...also when a newer map came meanwhile (the decision is taken on the map they are for)...
    s.on_map(_half_known())
    cmds, asked = decide(s, 0.0, straight, prepared=empty)
    assert not asked and not _follows(cmds)
    assert _follows(decide(s, 0.0, straight)[0])  # (on the newer map itself: its own frontiers)
    # ...nor from a cell outside its reachable ones.
    s = _session(grid)
    mine = s.frontiers(s.grid, s.cmap, s.pose)  # type: ignore[arg-type]
    s.on_pose(5.0, 2.0, 0.0)  # beyond the frontier, in unknown space: not one of them
    assert not mine.covers((5.0, 2.0))
    s = _session(grid, pose=(0.02, 0.02, 0.0))  # inside the wall: reachable cells are all safe ones
    far = s.frontiers(s.grid, s.cmap, s.pose)  # type: ignore[arg-type]
    assert not far.component and not far.covers((1.0, 2.0))


def test_a_clearance_map_built_beforehand_is_kept_only_for_its_own_grid() -> None:
    grid, other = _half_known(), _half_known()
    s = ExplorationSession(SessionOptions())
    built = s.clearance(grid)
    s.on_map(grid, built)
    assert s.cmap is built
    s.on_map(other, built)  # built for another grid: rebuilt
    assert s.cmap is not built and s.cmap is not None and s.cmap.grid is other
    s.reconfigure(SessionOptions(monitor_margin=0.1))
    s.on_map(grid, built)  # built with the margin before: rebuilt
    assert s.cmap is not None and s.cmap is not built and s.cmap.robot_radius == pytest.approx(0.4)


def _arrived_at_the_view(opts: SessionOptions | None = None) -> tuple[ExplorationSession, View]:
    """A session whose robot has driven to the half-known room's view and arrived there."""
    s = _session(_half_known(), opts=opts)
    cmds, _ = decide(s, 0.0, straight)
    (f,) = _follows(cmds)
    view = s.target
    assert view is not None
    s.on_pose(f.goal[0], f.goal[1], 0.0)
    s.on_arrived()
    return s, view


def test_at_a_view_the_map_gets_arrival_dwell_before_a_visit_counts() -> None:
    """Arrived at the view with its frontier still on the map: nothing counts for
    ``arrival_dwell`` (the scans from there are still coming); a frontier gone by then makes
    the view explored, one that stays is a visit, and ``max_visits`` of those give it up."""
    s, view = _arrived_at_the_view()
    cmds, asked = decide(s, 10.0, straight)
    assert not asked and not cmds and view.attempts == 0 and s.message.endswith("waiting for the map")
    cmds, asked = decide(s, 11.9, straight)
    assert not asked and view.attempts == 0
    # The frontier stays past the dwell: one visit; the view waits retry_period, nothing else
    # is offered, so the robot waits too.
    decide(s, 12.0, straight)
    assert view.attempts == 1 and not view.abandoned and s.target is None
    # The second visit (max_visits 2) gives it up.
    cmds, _ = decide(s, 30.0, straight)
    assert s.target is view and _follows(cmds)
    s.on_arrived()
    decide(s, 40.0, straight)
    decide(s, 42.0, straight)
    assert view.attempts == 2 and view.abandoned and s.given_up == 1


def test_a_frontier_seen_during_the_dwell_makes_the_view_explored_not_visited() -> None:
    s, view = _arrived_at_the_view()
    decide(s, 10.0, straight)  # dwelling
    s.on_map(_known())  # the scans from the view came in: no frontier left
    cmds, asked = decide(s, 11.0, straight)
    assert view.attempts == 0 and s.given_up == 0 and s.target is None
    assert not asked and not _follows(cmds)


def test_a_plan_at_the_bare_radius_is_driven_along_the_middle_of_its_doorway() -> None:
    # A wall at x = 2.5 m with a 0.8 m doorway; the frontier beyond it. The planner answers
    # only at the bare radius, with a path grazing the doorway's lower jamb.
    data = np.zeros((80, 120), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[:, 50:52] = OCCUPIED
    data[32:48, 50:52] = 0  # y = 1.6-2.4 m
    data[1:-1, 90:-1] = UNKNOWN
    grid = GridMap(data, 0.05, 0.0, 0.0)
    s = _session(grid, (1.0, 1.0, 0.0))
    o = s.opts

    def bare_only(req: PlanRequest) -> PlanAnswer:
        if req.radius > o.robot_radius + 1e-9:
            return refuse(req)
        low = 1.6 + o.robot_radius + 0.03
        path = np.array([req.start, (2.3, low), (2.8, low), req.goal], dtype=np.float64)
        return PlanAnswer(Code.NONE, "", path, 5.0)

    cmds, _ = decide(s, 0.0, bare_only)
    (f,) = _follows(cmds)
    cmap = s.clearance(grid)
    planned = bare_only(PlanRequest(f.path[0], f.goal, o.robot_radius, True)).path
    assert planned is not None
    grazing = float(cmap.clearance_at(densify(planned, 0.0125)).min())
    driven = float(cmap.clearance_at(densify(f.path, 0.0125)).min())
    assert grazing < o.robot_radius + o.monitor_margin
    assert driven > grazing
    assert np.allclose(f.path[0], planned[0]) and np.allclose(f.path[-1], planned[-1])
