"""The REP-105 tree over DDS: the mapper publishes map -> odom and takes the LiDAR mount from
/tf_static; with ``publish_map_to_odom`` false it waits for a localization node's map -> odom.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros


def _spin(node: Any, seconds: float) -> None:
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)


def _diag_values(diags: list[Any]) -> dict[str, str]:
    for msg in reversed(diags):
        for st in msg.status:
            if st.name == "occupancy_mapper: inputs":
                return {kv.key: kv.value for kv in st.values}
    return {}


def test_the_mapper_publishes_map_to_odom_and_reads_the_mount_from_tf(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from tf2_msgs.msg import TFMessage

    from mntf_common.tf import TF_QOS

    world = generated_world(tmp_path, "w", rooms=2, seed=3)
    launch = launch_stack(("simulator", "occupancy_mapper"), world=str(world))
    edges: dict[tuple[str, str], list[float]] = {}

    def take(msg: TFMessage) -> None:
        for t in msg.transforms:
            edges.setdefault((t.header.frame_id, t.child_frame_id), []).append(time.monotonic())
            if (t.header.frame_id, t.child_frame_id) == ("map", "odom"):
                v, q = t.transform.translation, t.transform.rotation
                assert (v.x, v.y, v.z, q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)

    ros_node.create_subscription(TFMessage, "/tf", take, TF_QOS)
    end = time.monotonic() + 30
    while time.monotonic() < end and (len(edges.get(("map", "odom"), [])) < 40 or ("odom", "base_link") not in edges):
        _spin(ros_node, 0.2)
    stamps = edges.get(("map", "odom"), [])
    assert len(stamps) >= 40, sorted(edges)
    assert (stamps[-1] - stamps[-40]) < 4.0  # about 20 Hz
    assert ("odom", "base_link") in edges  # the simulator's odometry, the rest of the chain
    end = time.monotonic() + 20
    log = Path(launch.options.log_dir) / "occupancy_mapper.log"
    while time.monotonic() < end and "LiDAR mount from tf" not in (log.read_text() if log.exists() else ""):
        time.sleep(0.2)
    assert "LiDAR mount from tf: (0.250, 0.000, 0.550) m" in log.read_text()


def test_without_map_to_odom_the_mapper_waits_for_localization(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from diagnostic_msgs.msg import DiagnosticArray
    from tf2_msgs.msg import TFMessage

    from mntf_common.conversions import transform_to_msg
    from mntf_common.core.transforms import Planar
    from mntf_common.qos import RELIABLE
    from mntf_common.tf import TF_QOS

    world = generated_world(tmp_path, "w", rooms=2, seed=3)
    launch_stack(
        ("simulator", "occupancy_mapper"),
        world=str(world),
        overrides={"occupancy_mapper": {"publish_map_to_odom": "false"}},
    )
    diags: list[Any] = []
    ros_node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, RELIABLE)
    end = time.monotonic() + 40
    while time.monotonic() < end and int(_diag_values(diags).get("rejected_tf", "0")) < 3:
        _spin(ros_node, 0.2)
    before = _diag_values(diags)
    assert int(before.get("rejected_tf", "0")) >= 3, before  # no localization: clouds wait, counted
    assert int(before["clouds_integrated"]) == 0
    # A localization node appears: map -> odom at 20 Hz, and the clouds are mapped.
    pub = ros_node.create_publisher(TFMessage, "/tf", TF_QOS)
    end = time.monotonic() + 40
    while time.monotonic() < end and int(_diag_values(diags).get("clouds_integrated", "0")) < 3:
        stamp = ros_node.get_clock().now().to_msg()
        pub.publish(TFMessage(transforms=[transform_to_msg("map", "odom", stamp, Planar(2.0, 0.0, 0.0, 0.0))]))
        _spin(ros_node, 0.05)
    assert int(_diag_values(diags).get("clouds_integrated", "0")) >= 3, _diag_values(diags)


def test_without_the_lidar_mount_on_tf_clouds_are_skipped_and_counted(launch_stack, ros_node, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from diagnostic_msgs.msg import DiagnosticArray

    from mntf_common.qos import RELIABLE

    world = generated_world(tmp_path, "w", rooms=2, seed=3)
    # The simulator latches base_link -> hesai_lidar; a mapper told the body is base_footprint
    # finds no mount for its clouds.
    launch = launch_stack(
        ("simulator", "occupancy_mapper"),
        world=str(world),
        overrides={"occupancy_mapper": {"base_frame": "base_footprint"}},
    )
    diags: list[Any] = []
    ros_node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, RELIABLE)
    end = time.monotonic() + 40
    while time.monotonic() < end and int(_diag_values(diags).get("rejected_tf", "0")) < 3:
        _spin(ros_node, 0.2)
    values = _diag_values(diags)
    assert int(values.get("rejected_tf", "0")) >= 3 and int(values["clouds_integrated"]) == 0, values
    log = (Path(launch.options.log_dir) / "occupancy_mapper.log").read_text()
    assert "cloud skipped: no LiDAR mount on tf" in log and "base_footprint" in log
