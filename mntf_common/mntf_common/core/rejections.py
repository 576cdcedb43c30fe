"""Counting and logging rejected inputs, each cause on its own throttle.

A node skips a bad message with a log line that names the problem. One throttle shared by
every cause would hide a second problem behind the first for as long as the first repeats;
here each cause (a short key such as ``"frame"`` or ``"point_step"``) has its own, the line
says how many were rejected since the last one, and the totals per cause are kept for
diagnostics.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class Rejections:
    """Per-cause counts of rejected inputs and a throttled log line per cause."""

    def __init__(
        self,
        log: Callable[[str], object],
        period: float = 5.0,  # [s] least time between two lines of one cause
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._log = log
        self._period = period
        self._clock = clock
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._since: dict[str, int] = {}

    def reject(self, cause: str, detail: str) -> None:
        """Count one rejection of ``cause`` and log ``detail`` unless this cause logged lately."""
        self.counts[cause] = self.counts.get(cause, 0) + 1
        self._since[cause] = self._since.get(cause, 0) + 1
        now = self._clock()
        last = self._last.get(cause)
        if last is not None and now - last < self._period:
            return
        n = self._since.pop(cause)
        self._last[cause] = now
        self._log(detail if n == 1 else f"{detail} ({n} rejected for this reason since the last report)")

    @property
    def total(self) -> int:
        return sum(self.counts.values())
