"""Bundles trained by the local executor and by Ray tasks (a private instance on loopback)
have the same form; a Ray task whose worker is killed is run again and the bundle completes."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest
from conftest import generated_world

ray = pytest.importorskip("ray", reason="Ray is installed by scripts/setup.sh")


def _ray_workers_training() -> list[int]:
    """PIDs of Ray workers now running a training task (their process title names the task)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if cmd.startswith(b"ray::_train_shared"):
            pids.append(int(entry.name))
    return pids


def _form(bundle: Path) -> tuple[set[int], dict[int, tuple[int, ...]], int]:
    from mntf_planner.core.bundle import load_bundle

    b = load_bundle(bundle)
    rooms: dict[int, list[int]] = {}
    for rid, nid in b.room_subnet.items():
        rooms.setdefault(nid, []).append(rid)
    return set(b.checkpoints), {k: tuple(sorted(v)) for k, v in rooms.items()}, len(b.edges)


def test_ray_and_local_bundles_have_the_same_form_and_a_killed_task_is_retried(tmp_path: Path) -> None:
    from mntf_fields.core.checkpoint import load_checkpoint
    from mntf_planner.offline import build_bundle

    world = generated_world(tmp_path, "house", 6, 2)
    kw = {"time_budget": 1.0, "iterations": 200, "jobs": 2, "progress": False}
    local = build_bundle(world, tmp_path / "local", **kw)

    killed: list[int] = []
    stop = threading.Event()

    def kill_one_worker() -> None:
        # SIGKILL the first Ray worker seen training: Ray must run that task again.
        while not stop.is_set() and not killed:
            for pid in _ray_workers_training():
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                break
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one_worker, daemon=True)
    killer.start()
    try:
        remote = build_bundle(world, tmp_path / "ray", executor="ray", **kw)
    finally:
        stop.set()
        killer.join(timeout=5)
    assert killed, "no Ray worker was seen training"
    assert not ray.is_initialized()  # the private instance is shut down
    assert remote.failed == {} == local.failed
    assert remote.subnetworks == local.subnetworks and remote.rooms == local.rooms
    assert _form(remote.path) == _form(local.path)
    for ck in (remote.path / "subnetworks").glob("*.safetensors"):
        _model, _cfg, extra = load_checkpoint(ck)
        assert extra["iterations"] >= 1


def test_an_unknown_executor_is_refused_before_any_work(tmp_path: Path) -> None:
    from mntf_planner.offline import build_bundle

    with pytest.raises(ValueError, match="not one of local, ray"):
        build_bundle(tmp_path / "none.yaml", tmp_path / "out", executor="dask")
