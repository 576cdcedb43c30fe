"""``mntf launch`` as a user runs it: starts nodes, stops on Ctrl-C, names a node that dies."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import building

pytestmark = pytest.mark.ros


def _mntf(*args: str, **kw) -> subprocess.Popen:  # type: ignore[no-untyped-def]
    return subprocess.Popen(
        ["mntf", *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy(), **kw
    )


def test_ctrl_c_stops_every_node(tmp_path: Path) -> None:
    world = building("house")
    proc = _mntf("launch", "known_map", "--world", str(world), "--log-dir", str(tmp_path), start_new_session=True)
    # Wait until both nodes have logged their start-up lines.
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        logs = {p.stem: p.read_text() for p in tmp_path.glob("*.log")}
        if "published" in logs.get("map_publisher", "") and "map received" in logs.get("planner", ""):
            break
        assert proc.poll() is None, proc.communicate()[0]
        time.sleep(0.2)
    else:
        pytest.fail(f"nodes did not come up: {logs}")
    os.killpg(proc.pid, signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "[planner]" in out and "[map_publisher]" in out
    assert f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" in out
    assert "all nodes stopped" in out
    ps = subprocess.run(["pgrep", "-f", f"lib/mntf_planner/planner.*{tmp_path.name}"], capture_output=True)
    assert ps.returncode == 1  # no planner left behind


def test_nodes_on_sim_time_stop_at_the_first_ctrl_c(launch_stack, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """The simulator waits for cmd_vel that never comes and the recorder's clock stops with the
    simulator: both used to sleep through SIGINT until the supervisor's SIGTERM (10 s), and a
    recorder killed that way leaves its bag unclosed."""
    world = building("house")
    bag = tmp_path / "bag"
    launch = launch_stack(
        ("simulator", "recorder"),
        world=str(world),
        use_sim_time=True,
        overrides={
            "simulator": {"use_sim_time": "false", "publish_clock": "true", "real_time_factor": "2.0"},
            "recorder": {"output": str(bag), "topics": "['/odom','/clock']"},
        },
    )
    # Until the recorder has flushed messages (it records both topics, so both nodes are up).
    deadline = time.monotonic() + 30
    partial = tmp_path / "bag.recording"
    while not (partial.exists() and sum(f.stat().st_size for f in partial.glob("*.mcap")) > 4096):
        assert time.monotonic() < deadline, "the recorder did not start recording"
        time.sleep(0.2)
    procs = launch.supervisor._procs
    t0 = time.monotonic()
    for p in procs.values():
        os.killpg(p.popen.pid, signal.SIGINT)
    codes = {name: p.popen.wait(timeout=30) for name, p in procs.items()}
    took = time.monotonic() - t0
    assert codes == {"simulator": 0, "recorder": 0}
    assert took < 5.0, f"stopping took {took:.1f} s"
    assert (bag / "metadata.yaml").exists()


def test_a_dying_node_stops_the_run_and_is_named(tmp_path: Path) -> None:
    world = building("house")
    # A parameter outside its declared range makes the planner refuse to start.
    proc = _mntf("launch", "known_map", "--world", str(world), "--param", "planner.worker_threads:=1000")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 1, out
    assert "node 'planner' exited unexpectedly" in out


def test_unknown_node_is_a_clear_error() -> None:
    proc = _mntf("launch", "warp_drive")
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert "unknown node or preset 'warp_drive'" in out
    assert "Traceback" not in out


def test_every_subcommand_has_help() -> None:
    from mntf_bringup.cli import build_parser

    out = subprocess.run(["mntf", "--help"], capture_output=True, text=True, check=True).stdout
    subs = list(build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]
    assert {"launch", "sim", "record", "replay", "segment", "fields-bench", "demo"} <= set(subs)
    for sub in subs:
        assert sub in out
        text = subprocess.run(["mntf", sub, "--help"], capture_output=True, text=True, check=True).stdout
        assert "usage: mntf " + sub in text
