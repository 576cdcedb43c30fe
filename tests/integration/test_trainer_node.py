"""map_publisher -> room_segmenter -> trainer over DDS: every subnetwork trains, checkpoints and
predicted edge weights come back, and the graph's edges turn from estimated to predicted."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros


def test_trainer_trains_every_subnetwork(launch_stack, ros_node, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import rclpy

    from mntf_bringup import paths
    from mntf_common.qos import LATCHED, RELIABLE
    from mntf_fields.core.checkpoint import load_checkpoint
    from mntf_msgs.msg import EdgeWeights, GraphEdge, NavGraph, SubnetworkStatus, SubnetworkStatusArray

    models = tmp_path / "models"
    stack = launch_stack(
        ("map_publisher", "room_segmenter", "trainer"),
        world=str(paths.default_world()),
        out=str(models),
        overrides={"trainer": {"iterations": "120", "time_budget": "3.0", "slice_seconds": "0.5"}},
    )
    statuses: list = []
    weights: list = []
    graphs: list = []
    ros_node.create_subscription(SubnetworkStatusArray, "/mntf/subnetwork_status", statuses.append, RELIABLE)
    ros_node.create_subscription(EdgeWeights, "/mntf/edge_weights", weights.append, RELIABLE)
    ros_node.create_subscription(NavGraph, "/mntf/nav_graph", graphs.append, LATCHED)
    deadline = time.monotonic() + 240
    done = False
    while time.monotonic() < deadline and not done:
        rclpy.spin_once(ros_node, timeout_sec=0.1)
        stack.supervisor.check()
        if statuses and statuses[-1].subnetworks:
            done = all(s.state == SubnetworkStatus.STATE_TRAINED for s in statuses[-1].subnetworks)
    assert done, [(s.id, s.state, s.iterations) for s in statuses[-1].subnetworks] if statuses else "no status"
    last = statuses[-1].subnetworks
    assert len(last) >= 3
    for s in last:
        assert s.iterations >= 1 and s.checkpoint
        model, cfg, extra = load_checkpoint(s.checkpoint)
        assert extra["subnetwork"] == s.id and cfg.train.iterations == 120
    assert weights and all(
        e.cost_source == GraphEdge.COST_PREDICTED and e.travel_time > 0 for w in weights for e in w.edges
    )
    # The segmenter folds the predictions into the graph it publishes.
    end = time.monotonic() + 10
    while time.monotonic() < end and not any(e.cost_source == GraphEdge.COST_PREDICTED for e in graphs[-1].edges):
        rclpy.spin_once(ros_node, timeout_sec=0.1)
    predicted = [e for e in graphs[-1].edges if e.cost_source == GraphEdge.COST_PREDICTED]
    assert predicted, "no predicted edge in the navigation graph"
    assert not list(models.glob("*.tmp"))
    # A crashed trainer, started again on the same model_dir, resumes every finished network
    # from its checkpoint instead of training from zero and overwriting them.
    import os
    import signal

    before = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in models.glob("*.safetensors")}
    iterations = {s.id: s.iterations for s in last}
    os.killpg(stack.supervisor.pid("trainer"), signal.SIGKILL)
    again = launch_stack(
        ("trainer",), out=str(models), overrides={"trainer": {"iterations": "120", "time_budget": "3.0"}}
    )
    statuses.clear()
    # A new participant's writer is matched after discovery, which a loaded machine slows.
    deadline = time.monotonic() + 120
    resumed = False
    while time.monotonic() < deadline and not resumed:
        rclpy.spin_once(ros_node, timeout_sec=0.1)
        again.supervisor.check()
        if statuses and len(statuses[-1].subnetworks) == len(last):
            resumed = all(
                s.state == SubnetworkStatus.STATE_TRAINED and "resumed" in s.message and s.checkpoint
                for s in statuses[-1].subnetworks
            )
    assert resumed, [(s.id, s.state, s.message) for s in statuses[-1].subnetworks] if statuses else "no status"
    assert {s.id: s.iterations for s in statuses[-1].subnetworks} == iterations
    assert {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in models.glob("*.safetensors")} == before
