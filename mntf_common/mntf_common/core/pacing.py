"""Pacing of a node's costly updates: at most a share of wall time spent in them.

The room segmenter re-segments on every map change and the planner rebuilds its roadmap
(paper Sec. IV.A, IV.D); on a large building one update takes seconds, so a node that starts
the next one as soon as the last ends keeps a core busy for good, and on a robot computer of
two cores the simulator, the controller and the trainer are what is left without. A
:class:`Pacer` spaces updates so that a share ``max_busy`` of wall time at most goes to them:
after an update of t seconds the next starts no sooner than t (1 - max_busy) / max_busy
seconds later, nor sooner than ``period`` after the last one started. Small maps, whose
updates are cheap, keep the period; a large map's updates come as often as the share allows,
so the staleness of rooms and roadmap grows with their cost instead of the machine's load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Pacer:
    """When the next update may start (monotonic seconds; the caller's clock)."""

    period: float  # [s] least time between the starts of two updates
    max_busy: float  # [1] most share of wall time spent in updates, in (0, 1]
    _next: float = field(default=-math.inf, init=False)

    def __post_init__(self) -> None:
        if not self.period >= 0.0:
            raise ValueError(f"period must be >= 0 s, got {self.period}")
        if not 0.0 < self.max_busy <= 1.0:
            raise ValueError(f"max_busy must be in (0, 1], got {self.max_busy}")

    def wait(self, now: float) -> float:
        """Seconds until the next update may start [s] (0: now)."""
        return max(self._next - now, 0.0)

    def ready(self, now: float) -> bool:
        return now >= self._next

    def done(self, started: float, ended: float) -> None:
        """An update ran from ``started`` to ``ended`` [s]."""
        cost = max(ended - started, 0.0)
        self._next = max(started + self.period, ended + cost * (1.0 - self.max_busy) / self.max_busy)
