"""Node health for ``/diagnostics``: input rates, latency quantiles, levels by thresholds.

Each node reports a few :class:`Health` items once a second (REP 107's DiagnosticStatus levels:
OK, WARN, ERROR, STALE). The meters here are the node-independent parts: events per second over
a sliding window, the age of the last event, and latency quantiles over the last requests. The
thresholds each node applies are listed in docs/diagnostics.md.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum


class Level(IntEnum):
    """DiagnosticStatus levels (same byte values)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class Health:
    """One aspect of a node (its DiagnosticStatus ``name`` is ``"<node>: <name>"``)."""

    name: str
    level: Level
    message: str
    values: tuple[tuple[str, str], ...] = field(default=())

    @staticmethod
    def of(name: str, level: Level, message: str, values: Mapping[str, object]) -> Health:
        return Health(name, level, message, tuple((k, _text(v)) for k, v in values.items()))


def _text(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def worst(levels: Iterable[Level]) -> Level:
    return max(levels, default=Level.OK)


class RateMeter:
    """Events per second over the last ``window`` seconds, the total, and the last event's age.

    Thread-safe: a worker thread ticks while the diagnostics timer reads.
    """

    def __init__(self, window: float = 5.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.window = window  # [s]
        self._clock = clock
        self._started = clock()
        self._times: deque[float] = deque()
        self._last: float | None = None
        self._lock = threading.Lock()
        self.total = 0

    def tick(self) -> None:
        now = self._clock()
        with self._lock:
            self._times.append(now)
            self._last = now
            self.total += 1
            self._trim(now)

    def _trim(self, now: float) -> None:
        while self._times and now - self._times[0] > self.window:
            self._times.popleft()

    def rate(self) -> float:
        """[1/s] events in the last window over the window (over the meter's age while younger)."""
        now = self._clock()
        with self._lock:
            self._trim(now)
            n = len(self._times)
        return n / max(min(self.window, now - self._started), 1e-3)

    def age(self) -> float | None:
        """[s] since the last event; None before the first."""
        return None if self._last is None else self._clock() - self._last


class Latencies:
    """The last ``size`` latencies [s]; quantiles by nearest rank."""

    def __init__(self, size: int = 200) -> None:
        self._values: deque[float] = deque(maxlen=size)

    def add(self, seconds: float) -> None:
        self._values.append(seconds)

    def quantile(self, q: float) -> float | None:
        if not self._values:
            return None
        ordered = sorted(self._values)
        return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]

    def __len__(self) -> int:
        return len(self._values)


def stream_health(what: str, meter: RateMeter, min_rate: float, silence: float) -> tuple[Level, str]:
    """An input stream's level: WARN before its first message or below ``min_rate`` [1/s],
    ERROR when it was flowing and stopped for longer than ``silence`` [s]."""
    age = meter.age()
    if age is None:
        return Level.WARN, f"waiting for {what}"
    if age > silence:
        return Level.ERROR, f"no {what} for {age:.1f} s"
    rate = meter.rate()
    if rate < min_rate:
        return Level.WARN, f"{what} at {rate:.1f}/s, below {min_rate:g}/s"
    return Level.OK, ""


def summary(parts: Iterable[tuple[Level, str]]) -> tuple[Level, str]:
    """The worst level and the messages of every part that is not OK ("ok" if none)."""
    items = list(parts)
    level = worst(lv for lv, _ in items)
    text = "; ".join(m for lv, m in items if lv > Level.OK and m)
    return level, text or "ok"
