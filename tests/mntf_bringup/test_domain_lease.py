"""Domain leases: concurrent mntf runs on one machine never share a ROS_DOMAIN_ID."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from mntf_bringup.core.ros_env import DomainLease

HOLD = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDONLY | os.O_CREAT, 0o644)
fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
print("held", flush=True)
time.sleep(60)
"""


def test_two_runs_get_two_ids_and_a_released_id_is_free_again(tmp_path: Path) -> None:
    a = DomainLease.take(lock_dir=tmp_path, ids=[7, 8], seed=0)
    b = DomainLease.take(lock_dir=tmp_path, ids=[7, 8], seed=0)  # same draw order
    assert a.exclusive and b.exclusive and {a.domain_id, b.domain_id} == {7, 8}
    a.release()
    c = DomainLease.take(lock_dir=tmp_path, ids=[7, 8], seed=0)
    assert c.exclusive and c.domain_id == a.domain_id


def test_an_id_held_by_another_process_is_skipped(tmp_path: Path) -> None:
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "3.lock")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        for seed in range(5):
            lease = DomainLease.take(lock_dir=tmp_path, ids=[3, 4], seed=seed)
            assert lease.exclusive and lease.domain_id == 4
            lease.release()
    finally:
        holder.kill()
        holder.wait()
    # The kernel dropped the dead holder's lock: no stale lease.
    lease = DomainLease.take(3, lock_dir=tmp_path)
    assert lease.exclusive


def test_every_id_held_falls_back_to_an_unlocked_id(tmp_path: Path) -> None:
    held = DomainLease.take(lock_dir=tmp_path, ids=[5])
    other = DomainLease.take(lock_dir=tmp_path, ids=[5])
    assert held.exclusive and not other.exclusive and other.domain_id == 5


def test_an_explicit_id_is_kept_even_when_another_run_holds_it(tmp_path: Path) -> None:
    first = DomainLease.take(42, lock_dir=tmp_path)
    again = DomainLease.take(42, lock_dir=tmp_path)
    assert first.exclusive and again.domain_id == 42 and not again.exclusive
    with pytest.raises(ValueError):
        DomainLease.take(300, lock_dir=tmp_path)


def test_a_lock_file_or_folder_that_is_a_symbolic_link_is_not_followed(tmp_path: Path) -> None:
    target = tmp_path / "elsewhere"
    target.write_text("not ours")
    folder = tmp_path / "locks"
    folder.mkdir()
    (folder / "9.lock").symlink_to(target)
    lease = DomainLease.take(lock_dir=folder, ids=[9])
    assert not lease.exclusive and target.read_text() == "not ours"
    linked = tmp_path / "linked"
    linked.symlink_to(folder)
    assert not DomainLease.take(lock_dir=linked, ids=[10]).exclusive
    assert not (folder / "10.lock").exists()


def test_the_folder_is_shared_by_every_user(tmp_path: Path) -> None:
    folder = tmp_path / "locks"
    DomainLease.take(lock_dir=folder, ids=[11])
    assert os.stat(folder).st_mode & 0o7777 == 0o1777


def test_launches_without_an_id_hold_different_ones(monkeypatch: pytest.MonkeyPatch, domain_id: int) -> None:
    from mntf_bringup.launcher import Launch, LaunchOptions

    monkeypatch.delenv("ROS_DOMAIN_ID")
    a, b = (Launch(LaunchOptions(nodes=("planner",), echo=False)) for _ in range(2))
    try:
        # The test session's own id is leased too (tests/conftest.py).
        assert len({a.domain_id, b.domain_id, domain_id}) == 3 and a.lease.exclusive and b.lease.exclusive
        a.__exit__(None, None, None)  # nothing started: the exit only gives the id back
        assert not a.lease.exclusive
    finally:
        b.__exit__(None, None, None)
    chosen = Launch(LaunchOptions(nodes=("planner",), echo=False, domain_id=domain_id))
    assert chosen.domain_id == domain_id and not chosen.lease.exclusive
