"""Every node reports on /diagnostics at 1 Hz, with the figures docs/diagnostics.md names.

The exploring stack (simulator, mapper, segmenter, trainer, planner, explorer), a recorder and
a map publisher in another namespace run as separate processes over DDS; a test node reads
/diagnostics, calls plan_path once, and checks each node's items, levels and values.
"""

from __future__ import annotations

import time
from typing import Any

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros

EXPECTED = {
    "simulator": "simulation",
    "occupancy_mapper": "inputs",
    "room_segmenter": "segmentation",
    "trainer": "training",
    "planner": "planning",
    "explorer": "exploration",
    "recorder": "recording",
    "map_publisher": "map",
}


def test_every_node_publishes_diagnostics(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from ros_helpers import call, pose_stamped, wait_for_service

    from mntf_common.qos import RELIABLE, SERVICE
    from mntf_msgs.srv import PlanPath

    world = generated_world(tmp_path, "house", 3, 1)
    launch_stack(
        ("simulator", "occupancy_mapper", "room_segmenter", "trainer", "planner", "explorer", "recorder"),
        world=str(world),
        use_sim_time=True,
        overrides={
            "simulator": {"use_sim_time": "false", "publish_clock": "true"},
            "planner": {"mode": "fmm"},
            "trainer": {"time_budget": "5.0"},
            "recorder": {"output": str(tmp_path / "bag"), "topics": "['/odom']", "use_sim_time": "false"},
        },
    )
    launch_stack(("map_publisher",), world=str(world), namespace="other")
    arrivals: dict[str, list[float]] = {}
    latest: dict[str, Any] = {}

    def take(msg: DiagnosticArray) -> None:
        for st in msg.status:
            node = st.name.split(":")[0]
            arrivals.setdefault(st.name, []).append(time.monotonic())
            latest[st.name] = st
            assert st.hardware_id.endswith("/" + node), st.hardware_id

    ros_node.create_subscription(DiagnosticArray, "/diagnostics", take, RELIABLE)

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(ros_node, timeout_sec=0.05)

    names = [f"{node}: {item}" for node, item in EXPECTED.items()]
    end = time.monotonic() + 90
    while time.monotonic() < end and not all(len(arrivals.get(n, [])) >= 2 for n in names):
        spin(0.5)
    client = ros_node.create_client(PlanPath, "/mntf/plan_path", qos_profile=SERVICE)
    request = PlanPath.Request(start=pose_stamped(0.0, 0.0), goal=pose_stamped(0.0, 0.0))
    wait_for_service(client)
    call(ros_node, client, request)  # an answer of any kind counts as one request
    first = {n: len(arrivals.get(n, [])) for n in names}
    spin(6.0)
    for n in names:
        got = arrivals.get(n, [])
        assert len(got) >= 2, f"no /diagnostics from {n}: {sorted(arrivals)}"
        # 1 Hz: about six more in six seconds (a loaded machine delays some).
        assert 3 <= len(got) - first[n] <= 9, (n, len(got) - first[n])
    values = {n: {kv.key: kv.value for kv in latest[n].values} for n in names}
    for n in names:
        assert latest[n].level in (b"\x00", b"\x01", b"\x02"), (n, latest[n].level, latest[n].message)
        assert latest[n].message
    mapper = values["occupancy_mapper: inputs"]
    assert float(mapper["clouds_per_s"]) > 1.0 and float(mapper["odometry_per_s"]) > 5.0, mapper
    assert int(mapper["clouds_integrated"]) > 0 and int(mapper["clouds_deskewed"]) > 0, mapper
    planner = values["planner: planning"]
    assert int(planner["requests"]) >= 1 and float(planner["latency_p50_s"]) >= 0.0, planner
    assert float(values["simulator: simulation"]["sim_time_s"]) > 0.0
    assert int(values["recorder: recording"]["messages_written"]) > 0, values["recorder: recording"]
    assert "house" in values["map_publisher: map"]["world"]
    assert values["explorer: exploration"]["phase"] in {"idle", "exploring", "backtracking", "finished"}
    assert int(values["room_segmenter: segmentation"]["maps"]) >= 1
    # The cost per map update (benchmarks/update_costs.py reads these from a run's bag).
    assert int(values["trainer: training"]["map_updates"]) >= 0, values["trainer: training"]
