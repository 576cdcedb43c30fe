"""Record the simulator, replay the bag, and compare the replayed messages field by field."""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest
from conftest import building, rewrite_mcap

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]


def test_record_replay_round_trip(launch_stack, ros_node, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import PointCloud2

    from mntf_common.qos import SENSOR
    from mntf_sim.core.bag import BagReader

    world = building("house")
    bag = tmp_path / "rec"
    sim = launch_stack(("simulator",), world=str(world), overrides={"simulator": {"azimuth_step_deg": "1.0"}})
    rec = launch_stack(
        ("recorder",), overrides={"recorder": {"output": str(bag), "topics": "['/lidar_points','/odom']"}}
    )
    # Until the recording holds what the checks below need: at 1 deg a cloud is 5,760 points of
    # 26 bytes, so 20 flushed clouds make more than 3 MB of MCAP (flushed every second).
    partial = bag.parent / "rec.recording"
    deadline = time.monotonic() + 60

    def recorded_bytes() -> int:
        return sum(f.stat().st_size for f in partial.glob("*.mcap")) if partial.exists() else 0

    while recorded_bytes() < 20 * 5760 * 26:
        assert time.monotonic() < deadline, f"recording holds {recorded_bytes()} bytes after 60 s"
        rec.supervisor.check()
        time.sleep(0.2)
    rec.__exit__(None, None, None)  # SIGINT: the recorder closes and renames the bag
    sim.__exit__(None, None, None)
    assert (bag / "metadata.yaml").exists(), list(tmp_path.iterdir())

    with BagReader(bag) as reader:
        recorded = {"/lidar_points": {}, "/odom": {}}
        types = {"/lidar_points": PointCloud2, "/odom": Odometry}
        for m in reader.messages():
            msg = deserialize_message(m.data, types[m.topic])
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            recorded[m.topic][stamp] = msg
    assert len(recorded["/lidar_points"]) >= 15 and len(recorded["/odom"]) >= 80

    got: dict[str, dict] = {"/lidar_points": {}, "/odom": {}}
    clocks: list[Clock] = []

    def keep(topic: str):  # type: ignore[no-untyped-def]
        return lambda msg: got[topic].__setitem__((msg.header.stamp.sec, msg.header.stamp.nanosec), msg)

    ros_node.create_subscription(PointCloud2, "/replayed/lidar_points", keep("/lidar_points"), SENSOR)
    # KEEP_ALL: with a depth-10 reader cache a slow spin loop (a loaded CI machine, /clock at
    # 100 Hz) overwrites reliable samples before they are taken; that is the reader's loss, not
    # the player's.
    every = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    ros_node.create_subscription(Odometry, "/odom", keep("/odom"), every)
    ros_node.create_subscription(Clock, "/clock", clocks.append, SENSOR)
    play = launch_stack(
        ("player",),
        overrides={
            "player": {
                "bag": str(bag),
                "rate": "1.0",
                "remap": "['/lidar_points:=/replayed/lidar_points']",
                # Until both readers matched (discovery of the many endpoints can take seconds
                # on a loaded machine): a reliable volatile sample sent before is not delivered.
                "wait_for_subscribers": "20.0",
            }
        },
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        rclpy.spin_once(ros_node, timeout_sec=0.05)
        dead = play.supervisor.poll_dead()
        if dead:
            assert dead[0][1] == 0, "player failed"
            break
    for _ in range(20):
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    assert got["/odom"].keys() == recorded["/odom"].keys()  # reliable: every message
    assert len(got["/lidar_points"]) >= 0.9 * len(recorded["/lidar_points"])  # best effort
    for topic in got:
        for stamp, msg in got[topic].items():
            assert msg == recorded[topic][stamp], f"{topic} at {stamp} differs"  # field by field
    assert clocks and clocks[-1].clock.sec >= min(recorded["/odom"])[0]


def test_replay_skips_unknown_types_and_reads_unfinished_bags(tmp_path: Path) -> None:
    from rosbags.typesys import get_types_from_msg

    from mntf_sim.core.bag import BagWriter, typestore_with

    store = typestore_with()
    store.register(get_types_from_msg("int32 value", "alien_msgs/msg/Probe"))
    w = BagWriter(tmp_path / "mixed", store, flush_period=0.0)
    w.add_topic("/probe", "alien_msgs/msg/Probe")
    w.add_topic("/chatter", "std_msgs/msg/String")
    String = store.types["std_msgs/msg/String"]
    Probe = store.types["alien_msgs/msg/Probe"]
    for i in range(5):
        w.write("/probe", 1_000_000 * i, bytes(store.serialize_cdr(Probe(value=i), "alien_msgs/msg/Probe")))
        w.write(
            "/chatter", 1_000_000 * i + 1, bytes(store.serialize_cdr(String(data=f"hi {i}"), "std_msgs/msg/String"))
        )
    w.flush()  # leave it unfinished: no metadata.yaml, no MCAP summary
    out = subprocess.run(
        ["mntf", "replay", str(tmp_path / "mixed.recording"), "--rate", "10"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "skipping /probe: type alien_msgs/msg/Probe is not available" in out.stdout
    assert "unfinished or cut recording" in out.stdout
    assert "published 5 messages" in out.stdout
    bad = subprocess.run(["mntf", "replay", str(tmp_path / "nothing_here")], capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0
    assert "nothing_here: bag not found" in bad.stdout + bad.stderr


def _chatter_bag(path: Path, n: int) -> None:
    from mntf_sim.core.bag import BagWriter, typestore_with

    store = typestore_with()
    String = store.types["std_msgs/msg/String"]
    w = BagWriter(path, store, flush_period=0.0)
    w.add_topic("/chatter", "std_msgs/msg/String")
    for i in range(n):
        w.write("/chatter", 1_000_000 * i, bytes(store.serialize_cdr(String(data=f"hi {i}"), "std_msgs/msg/String")))
    w.close()


def test_replay_plays_an_mcap_without_schemas_and_refuses_a_short_bag(tmp_path: Path) -> None:
    """Another writer's MCAP (channels without schemas) plays in full; a bag whose metadata counts
    more messages than its storage holds ends with an error naming the topic, not exit 0."""
    _chatter_bag(tmp_path / "other", 8)
    rewrite_mcap(tmp_path / "other", schemaless=True)
    info = subprocess.run(
        ["mntf", "replay", "--info", str(tmp_path / "other")], capture_output=True, text=True, timeout=60
    )
    assert info.returncode == 0, info.stdout + info.stderr
    assert "Topic: /chatter | Type: std_msgs/msg/String | Count: 8" in info.stdout
    assert "Read with:         mcap" in info.stdout
    out = subprocess.run(
        ["mntf", "replay", str(tmp_path / "other"), "--rate", "10"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "published 8 messages" in out.stdout

    _chatter_bag(tmp_path / "short", 8)
    meta = tmp_path / "short" / "metadata.yaml"
    meta.write_text(meta.read_text().replace("message_count: 8", "message_count: 11"))
    out = subprocess.run(
        ["mntf", "replay", str(tmp_path / "short"), "--rate", "10"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode != 0, out.stdout + out.stderr
    assert "/chatter (8 of 11)" in out.stdout + out.stderr
