"""Process supervision: log prefixes, clean stop, and unexpected deaths named."""

from __future__ import annotations

import io
import sys
import time
from pathlib import Path

import pytest

from mntf_bringup.core.ros_env import ros_environment
from mntf_bringup.core.supervisor import Supervisor
from mntf_bringup.errors import NodeDied

PY = sys.executable


def test_logs_are_prefixed_and_copied(tmp_path: Path) -> None:
    console = io.StringIO()
    sup = Supervisor(ros_environment(domain_id=5), log_dir=tmp_path, console=console)
    sup.start("talker", [PY, "-c", "import time; print('hello'); time.sleep(30)"])
    deadline = time.monotonic() + 10
    while "hello" not in console.getvalue() and time.monotonic() < deadline:
        time.sleep(0.05)
    codes = sup.stop(timeout=5)
    assert "[talker] hello" in console.getvalue()
    assert "hello" in (tmp_path / "talker.log").read_text()
    assert set(codes) == {"talker"}
    assert sup.poll_dead()  # nothing left running


def test_unexpected_death_is_named() -> None:
    sup = Supervisor(ros_environment(domain_id=5), echo=False)
    sup.start("steady", [PY, "-c", "import time; time.sleep(30)"])
    sup.start("crasher", [PY, "-c", "import sys; sys.exit(3)"])
    try:
        with pytest.raises(NodeDied, match="'crasher' exited unexpectedly with code 3"):
            sup.wait(poll=0.05, until=time.monotonic() + 10)
    finally:
        codes = sup.stop(timeout=5)
    assert codes["crasher"] == 3


def test_stop_escalates_for_processes_ignoring_sigint() -> None:
    sup = Supervisor(ros_environment(domain_id=5), echo=False)
    sup.start(
        "stubborn", [PY, "-c", "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); time.sleep(60)"]
    )
    time.sleep(0.5)
    t0 = time.monotonic()
    codes = sup.stop(timeout=1.0)
    assert time.monotonic() - t0 < 8
    assert codes["stubborn"] < 0  # killed by a signal


def test_children_get_loopback_discovery(tmp_path: Path) -> None:
    env = ros_environment({"PATH": "/usr/bin", "ROS_LOCALHOST_ONLY": "1"}, domain_id=42)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "42"
    assert "ROS_LOCALHOST_ONLY" not in env
    assert ros_environment({"ROS_DOMAIN_ID": "17"})["ROS_DOMAIN_ID"] == "17"
    picked = int(ros_environment({})["ROS_DOMAIN_ID"])
    assert 1 <= picked <= 101
    with pytest.raises(ValueError):
        ros_environment({}, domain_id=300)
