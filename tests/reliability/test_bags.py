"""Reliability suite: recordings are never deleted, cut bags still play.

- a new recording over an unfinished ``X.recording/`` (a crash's leftovers, still playable)
  keeps it under another name instead of deleting it;
- a bag whose metadata.yaml survived but whose MCAP was cut is read up to the cut, the same
  way as the same file without metadata.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "mntf_sim"))

from test_bag import closed_bag, odom  # noqa: E402 - the bag tests' helpers

from mntf_sim.core.bag import RECORDING_SUFFIX, BagReader, BagWriter, typestore_with  # noqa: E402


def _unfinished(path: Path, n: int) -> Path:
    w = BagWriter(path, typestore_with(), flush_period=0.0)
    w.add_topic("/odom", "nav_msgs/msg/Odometry")
    for i in range(n):
        w.write("/odom", 1_000 + i, odom(i))
    w.flush()  # left open: what a killed recorder leaves
    return path.with_name(path.name + RECORDING_SUFFIX)


def test_a_new_recording_keeps_an_unfinished_one(tmp_path: Path) -> None:
    partial = _unfinished(tmp_path / "run", 30)
    w = BagWriter(tmp_path / "run", typestore_with())
    assert w.moved_aside is not None and w.moved_aside.name.startswith("run.recording.stale-")
    w.add_topic("/odom", "nav_msgs/msg/Odometry")
    w.write("/odom", 5, odom(1))
    w.close()
    with BagReader(w.moved_aside) as r:
        assert r.recovered and len(list(r.messages())) == 30
    with BagReader(tmp_path / "run") as r:
        assert len(list(r.messages())) == 1
    assert not partial.exists()


def test_two_leftovers_in_one_second_get_two_names(tmp_path: Path) -> None:
    _unfinished(tmp_path / "run", 3)
    first = BagWriter(tmp_path / "run", typestore_with()).moved_aside
    second = BagWriter(tmp_path / "run", typestore_with()).moved_aside
    assert first is not None and second is not None and first != second
    assert first.exists() and second.exists()


def test_a_cut_mcap_with_its_metadata_plays_up_to_the_cut(tmp_path: Path) -> None:
    mcap = closed_bag(tmp_path / "t")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    assert (tmp_path / "t" / "metadata.yaml").exists()
    with BagReader(tmp_path / "t") as r:
        assert r.recovered and "magic" in r.recovery_reason.lower()
        msgs = list(r.messages())
        assert {t.name for t in r.topics} == {"/odom"}
    assert 0 < len(msgs) < 50
    assert [m.timestamp for m in msgs] == [1_000 + i for i in range(len(msgs))]
