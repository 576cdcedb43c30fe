"""Pacer: updates spaced by their own cost so a node spends at most ``max_busy`` of wall time."""

from __future__ import annotations

import pytest

from mntf_common.core.pacing import Pacer


def test_first_update_starts_at_once() -> None:
    p = Pacer(period=1.0, max_busy=0.5)
    assert p.ready(0.0)
    assert p.wait(0.0) == 0.0


@pytest.mark.parametrize(
    ("period", "max_busy", "cost", "expected_next"),
    [
        (1.0, 0.5, 0.2, 1.0),  # cheap update: the period rules
        (1.0, 0.5, 4.0, 8.0),  # costly: as long again as it took
        (1.0, 0.25, 4.0, 16.0),  # a quarter of wall time: three times as long again
        (2.0, 1.0, 5.0, 5.0),  # no limit: back to back
    ],
)
def test_next_start(period: float, max_busy: float, cost: float, expected_next: float) -> None:
    p = Pacer(period, max_busy)
    p.done(0.0, cost)
    assert p.wait(0.0) == pytest.approx(expected_next)
    assert not p.ready(expected_next - 1e-6)
    assert p.ready(expected_next)


def test_busy_share_over_many_updates() -> None:
    """Updates of 3 s started whenever allowed fill at most max_busy of the time."""
    p, now, busy = Pacer(0.5, 0.4), 0.0, 0.0
    for _ in range(50):
        now += p.wait(now)
        p.done(now, now + 3.0)
        now, busy = now + 3.0, busy + 3.0
    assert busy / (now + p.wait(now)) == pytest.approx(0.4)


@pytest.mark.parametrize(("period", "max_busy"), [(-1.0, 0.5), (1.0, 0.0), (1.0, 1.5), (float("nan"), 0.5)])
def test_bad_options_refused(period: float, max_busy: float) -> None:
    with pytest.raises(ValueError):
        Pacer(period, max_busy)
