"""Next-best-view selection with the paper's backtracking rule (Sec. IV.C), without ROS.

Views (one per frontier cluster) are remembered across map updates: a view within
``match_distance`` of a remembered one is the same view, and keeps the robot position from
which it was first *observed* (where the robot stood when the frontier appeared).

The next best view is the candidate with the least estimated travel time from the robot (the
planner's answer; ``ViewMemory`` only ranks and records). A view is *unreachable* when the
planner refuses it or returns a path of more than ``max_path_points`` poses (the paper's step
budget: a rollout through a field not yet trained wanders). Then, as the paper prescribes, the
robot backtracks: it first drives to the position from which the view was observed and tries
the view again from there; a view that fails ``max_attempts`` times is abandoned. A view whose
neural-only plan did not arrive backtracks the same way; after ``max_attempts`` such failures
the networks give it up and it is planned with the grid fallback. A view the planner refuses
while the robot has another one to go to waits ``retry_period`` before it is asked again, and a
network's refusal counts towards that fallback the same way (no backtracking: the robot is busy).

A view given up is remembered by its frontier cells as well as its position: a frontier that
no visit cleared changes shape as the map around it fills in, and its view moves with it; a
new view whose cells lie mostly (``given_up_overlap``) within ``match_distance`` of a given-up
view's cells is that frontier back, and is given up at once. Without this a building with many
such frontiers (behind slots too narrow for the robot) offers the same ones again and again and
exploration never ends.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

Points = npt.NDArray[np.float64]  # (N, 2) [m] frame map


@dataclass(frozen=True)
class ExplorerOptions:
    match_distance: float = 1.0  # [m] a view this close to a remembered one is the same view
    max_path_points: int = 3000  # [1] a longer plan counts as unreachable (the step budget)
    max_attempts: int = 3  # [1] failed tries before a view is abandoned
    max_visits: int = 2  # [1] visits after which a view whose frontier stays is given up
    reached_tolerance: float = 0.4  # [m] a backtracking point closer than this is already reached
    candidates: int = 6  # [1] views (nearest first, straight line) the planner is asked about
    retry_period: float = 10.0  # [s] a view that failed is not asked about again for this long
    given_up_overlap: float = 0.5  # [1] share of a new view's cells near a given-up view's that gives it up too


@dataclass
class View:
    id: int
    xy: tuple[float, float]  # [m] frame map
    observed_from: tuple[float, float]  # [m] robot position when the view first appeared
    cells: int = 0
    attempts: int = 0
    abandoned: bool = False
    retry_at: float = 0.0  # [s] (the caller's clock) earliest time to try it again
    neural_attempts: int = 0  # neural-only plans to it that did not arrive
    grid: bool = False  # the networks gave it up: planned with the grid fallback from now on
    cells_xy: Points = field(default_factory=lambda: np.empty((0, 2)), repr=False, compare=False)  # [m]


@dataclass(frozen=True)
class Decision:
    kind: str  # "backtrack" | "wait" | "abandon" | "grid"
    view: View
    goal: tuple[float, float] | None  # [m] where to drive (None for "abandon")


def _dist(a: tuple[float, float], b: tuple[float, float]) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


class ViewMemory:
    def __init__(self, opts: ExplorerOptions) -> None:
        self.opts = opts
        self.views: dict[int, View] = {}
        self._next = 1
        self._given_up: list[Points] = []  # frontier cells of the views given up
        self._tree: cKDTree | None = None  # over them, built when first needed
        self.given_up_again = 0  # new views given up at once: a given-up frontier come back

    def update(
        self,
        views: list[tuple[tuple[float, float], int]],
        robot: tuple[float, float],
        cells_xy: Sequence[Points] | None = None,
    ) -> list[View]:
        """The current views [(xy, cells)], matched to remembered ones; returns the live,
        not abandoned ones. Views no longer offered are forgotten unless abandoned (an
        abandoned view stays abandoned if its frontier comes back). ``cells_xy``: each view's
        frontier cells [m], in the same order (a new view on a given-up frontier is given up)."""
        live: list[View] = []
        used: set[int] = set()
        for n, (xy, cells) in enumerate(views):
            pts = cells_xy[n] if cells_xy is not None else None
            best, best_d = None, self.opts.match_distance
            for v in self.views.values():
                d = _dist(v.xy, xy)
                if v.id not in used and d <= best_d:
                    best, best_d = v, d
            if best is None:
                best = View(self._next, xy, robot, cells)
                self._next += 1
                self.views[best.id] = best
                if pts is not None and self._given_up_before(pts):
                    best.abandoned = True
                    self.given_up_again += 1
            else:
                best.xy, best.cells = xy, cells
            if pts is not None:
                best.cells_xy = pts
            used.add(best.id)
            if not best.abandoned:
                live.append(best)
        self.views = {k: v for k, v in self.views.items() if k in used or v.abandoned}
        return live

    def _given_up_before(self, pts: Points) -> bool:
        """Whether most of the frontier cells ``pts`` lie near those of a view given up."""
        if not self._given_up or len(pts) == 0:
            return False
        if self._tree is None:
            self._tree = cKDTree(np.concatenate(self._given_up))
        d, _ = self._tree.query(pts, distance_upper_bound=self.opts.match_distance)
        return bool(np.isfinite(d).mean() >= self.opts.given_up_overlap)

    def _give_up(self, view: View) -> None:
        view.abandoned = True
        if len(view.cells_xy):
            self._given_up.append(view.cells_xy)
            self._tree = None

    def candidates(self, live: list[View], robot: tuple[float, float], now: float) -> list[View]:
        """The views to ask the planner about: the nearest ``candidates`` in straight line,
        leaving out those waiting after a failure."""
        ready = [v for v in live if v.retry_at <= now]
        return sorted(ready, key=lambda v: _dist(v.xy, robot))[: self.opts.candidates]

    def reachable(self, path_points: int) -> bool:
        return 0 < path_points <= self.opts.max_path_points

    def visited(self, view: View, now: float) -> bool:
        """The robot reached ``view`` and its frontier is still there (cells no sensor ray
        reaches from it, say): wait ``retry_period`` before going again, and give it up after
        ``max_visits`` visits, so that exploration ends. True when it was given up."""
        view.attempts += 1
        view.retry_at = now + self.opts.retry_period
        if view.attempts >= self.opts.max_visits:
            self._give_up(view)
        return view.abandoned

    def refused(self, view: View, neural: bool, now: float) -> bool:
        """The planner refused ``view`` while the robot had another view to go to: it waits
        ``retry_period`` before it is asked again. A network's refusal (``neural``) counts
        towards the grid fallback as in :meth:`neural_failed`, without the backtrack; a refusal
        of the view itself does not count towards giving it up (from nearer it may be
        reachable; :meth:`failed` counts those once nothing else is left). True when the
        networks gave the view up now."""
        view.retry_at = now + self.opts.retry_period
        if not neural or view.grid:
            return False
        view.neural_attempts += 1
        view.grid = view.neural_attempts >= self.opts.max_attempts
        return view.grid

    def neural_failed(self, view: View, robot: tuple[float, float], now: float) -> Decision:
        """A neural-only plan to ``view`` did not arrive (a network's rollout failed the step
        budget or the check): backtrack to where it was observed, or wait there, as
        :meth:`failed`; after ``max_attempts`` the networks give it up and it is planned with the
        grid fallback ("grid"), so that a network still learning cannot end the exploration of
        a reachable frontier."""
        view.neural_attempts += 1
        view.retry_at = now + self.opts.retry_period
        if view.neural_attempts >= self.opts.max_attempts:
            view.grid = True
            return Decision("grid", view, None)
        return self._back_or_wait(view, robot)

    def failed(self, view: View, robot: tuple[float, float], now: float) -> Decision:
        """The view was unreachable from ``robot``: backtrack to where it was observed (when
        not there already), else wait ``retry_period`` (the map and the fields change); give
        it up after ``max_attempts``."""
        view.attempts += 1
        view.retry_at = now + self.opts.retry_period
        if view.attempts >= self.opts.max_attempts:
            self._give_up(view)
            return Decision("abandon", view, None)
        return self._back_or_wait(view, robot)

    def _back_or_wait(self, view: View, robot: tuple[float, float]) -> Decision:
        """Backtrack to where ``view`` was observed, unless the robot is there already."""
        if _dist(robot, view.observed_from) > self.opts.reached_tolerance:
            return Decision("backtrack", view, view.observed_from)
        return Decision("wait", view, None)
