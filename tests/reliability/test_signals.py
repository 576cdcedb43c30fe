"""Reliability suite: every process a command started stops when the command goes.

``kill -TERM`` of ``mntf launch`` (what systemd and docker send) stops its nodes like Ctrl-C;
``kill -9`` of ``mntf record`` still closes the bag (the recorder gets SIGTERM from the kernel
when its parent dies); SIGTERM to ``mntf bundle`` ends its training workers.
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros


def _children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        parent[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out: set[int] = set()
    todo = [pid]
    while todo:
        p = todo.pop()
        for c, pp in parent.items():
            if pp == p and c not in out:
                out.add(c)
                todo.append(c)
    return out


def _alive(pids: set[int]) -> set[int]:
    live = set()
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            live.add(p)
    return live


def _wait_children(proc: subprocess.Popen[str], n: int, timeout: float = 60.0) -> set[int]:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        kids = _children(proc.pid)
        if len(kids) >= n:
            return kids
        assert proc.poll() is None, proc.communicate()[0]
        time.sleep(0.2)
    raise AssertionError(f"fewer than {n} children after {timeout} s")


def _gone(pids: set[int], timeout: float = 30.0) -> set[int]:
    end = time.monotonic() + timeout
    while time.monotonic() < end and _alive(pids):
        time.sleep(0.2)
    return _alive(pids)


def _mntf(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        ["mntf", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy()
    )


def test_sigterm_of_mntf_launch_stops_every_node(tmp_path: Path) -> None:
    world = generated_world(tmp_path, "w", rooms=3, seed=1)
    proc = _mntf("launch", "known_map", "--world", str(world), "--log-dir", str(tmp_path / "logs"))
    kids = _wait_children(proc, 2)
    end = time.monotonic() + 60
    log = tmp_path / "logs" / "planner.log"
    while time.monotonic() < end and "planner ready" not in (log.read_text() if log.exists() else ""):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=60)
    assert not _gone(kids), f"still running after SIGTERM of mntf launch: {_alive(kids)}\n{out}"
    assert "Traceback" not in out


def test_sigkill_of_mntf_record_still_closes_the_bag(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    proc = _mntf("record", "/odom", "--out", str(bag), "--log-dir", str(tmp_path / "logs"))
    kids = _wait_children(proc, 1)
    end = time.monotonic() + 30
    while not bag.with_name("bag.recording").exists() and time.monotonic() < end:
        time.sleep(0.2)
    proc.kill()
    proc.wait(timeout=10)
    assert not _gone(kids), f"recorder still running after kill -9 of mntf record: {_alive(kids)}"
    end = time.monotonic() + 15
    while not (bag / "metadata.yaml").exists() and time.monotonic() < end:
        time.sleep(0.2)
    assert (bag / "metadata.yaml").exists(), "the recorder did not close the bag"


def test_sigterm_of_mntf_bundle_ends_its_workers(tmp_path: Path) -> None:
    world = generated_world(tmp_path, "w", rooms=4, seed=2)
    proc = _mntf("bundle", str(world), "--out", str(tmp_path / "b"), "--jobs", "2", "--time-budget", "60", "--quiet")
    kids = _wait_children(proc, 2, timeout=120)
    proc.send_signal(signal.SIGTERM)
    out, _ = proc.communicate(timeout=60)
    assert not _gone(kids), f"workers still running after SIGTERM of mntf bundle: {_alive(kids)}\n{out}"
    assert not (tmp_path / "b").exists()  # never a half-written bundle
    assert "Traceback" not in out, out


def _flood(pub: Any, msg_type: Any, flooding: threading.Event) -> None:
    msg = msg_type()
    msg.header.frame_id = "odom"
    while flooding.is_set():
        pub.publish(msg)


@pytest.mark.parametrize("node", ["occupancy_mapper", "explorer"])
def test_sigint_while_messages_pour_in_stops_the_node_cleanly(launch_stack, ros_node, node: str) -> None:  # type: ignore[no-untyped-def]
    """A stop signal that arrives while rclpy builds a received message must not kill the node
    with a traceback: Python runs signal handlers inside the message's constructor, and an
    exception raised there leaves ``take_message`` as a RuntimeError instead of a clean stop.
    Each node is stopped several times while odometry floods it."""
    from nav_msgs.msg import Odometry

    pub = ros_node.create_publisher(Odometry, "/odom", 10)
    for attempt in range(6):
        launch = launch_stack((node,))
        end = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < end:
            time.sleep(0.05)
        assert pub.get_subscription_count() > 0, f"{node} never subscribed to /odom"
        flooding = threading.Event()
        flooding.set()

        t = threading.Thread(target=_flood, args=(pub, Odometry, flooding), daemon=True)
        t.start()
        time.sleep(1.0 + 0.3 * attempt)
        codes = launch.supervisor.stop()
        flooding.clear()
        t.join(timeout=5)
        log = Path(launch.options.log_dir) / f"{node}.log"
        text = log.read_text() if log.exists() else ""
        assert codes == {node: 0}, (attempt, codes, text[-3000:])
        assert "Traceback" not in text, (attempt, text[-3000:])
