"""Health meters and levels without ROS (mntf_common.core.health)."""

from __future__ import annotations

import pytest

from mntf_common.core.health import Health, Latencies, Level, RateMeter, stream_health, summary


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_rate_over_the_window_and_while_younger() -> None:
    clock = FakeClock()
    m = RateMeter(window=5.0, clock=clock)
    assert m.rate() == 0.0 and m.age() is None
    for _ in range(20):  # 10 Hz for 2 s
        clock.t += 0.1
        m.tick()
    assert m.rate() == pytest.approx(10.0)  # 20 events over the 2 s the meter has existed
    clock.t += 10.0
    assert m.rate() == 0.0 and m.total == 20 and m.age() == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("ticks_hz", "silence_after", "level", "text"),
    [
        (None, 0.0, Level.WARN, "waiting for odom"),
        (20.0, 0.0, Level.OK, ""),
        (2.0, 0.0, Level.WARN, "below 10/s"),
        (20.0, 3.0, Level.ERROR, "no odom for 3.0 s"),
    ],
)
def test_stream_levels(ticks_hz: float | None, silence_after: float, level: Level, text: str) -> None:
    clock = FakeClock()
    m = RateMeter(window=5.0, clock=clock)
    if ticks_hz is not None:
        for _ in range(int(ticks_hz * 5)):
            clock.t += 1.0 / ticks_hz
            m.tick()
    clock.t += silence_after
    got_level, got_text = stream_health("odom", m, min_rate=10.0, silence=1.0)
    assert got_level == level and text in got_text


def test_latency_quantiles_and_summary() -> None:
    lat = Latencies(size=100)
    assert lat.quantile(0.5) is None
    for i in range(1, 201):  # only the last 100 are kept: 101 .. 200
        lat.add(float(i))
    assert (lat.quantile(0.0), lat.quantile(0.5), lat.quantile(0.99), lat.quantile(1.0)) == (101.0, 150.0, 199.0, 200.0)
    assert summary([]) == (Level.OK, "ok")
    assert summary([(Level.OK, ""), (Level.WARN, "slow"), (Level.ERROR, "broken")]) == (Level.ERROR, "slow; broken")
    h = Health.of("x", Level.OK, "ok", {"a": 1, "b": 0.123456})
    assert h.values == (("a", "1"), ("b", "0.1235"))
