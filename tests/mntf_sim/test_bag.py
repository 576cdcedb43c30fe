"""Bag writer and reader without ROS: round trip, killed recordings, bad bags."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import rewrite_mcap
from rosbags.typesys import Stores, get_typestore

from mntf_sim.core.bag import RECORDING_SUFFIX, BagReader, BagWriter, typestore_with
from mntf_sim.errors import BagError

ROOT = Path(__file__).resolve().parents[2]
STORE = get_typestore(Stores.ROS2_JAZZY)


def odom(i: int) -> bytes:
    Header = STORE.types["std_msgs/msg/Header"]
    Time = STORE.types["builtin_interfaces/msg/Time"]
    base = _default_odom()
    base.header = Header(stamp=Time(sec=i, nanosec=7), frame_id="odom")
    base.pose.pose.position.x = float(i) * 0.5
    return bytes(STORE.serialize_cdr(base, "nav_msgs/msg/Odometry"))


def _default_odom():  # type: ignore[no-untyped-def]
    import numpy as np
    from rosbags.typesys.stores.ros2_jazzy import builtin_interfaces__msg__Time as Time
    from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__Point as Point
    from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__Pose as Pose
    from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__PoseWithCovariance as PWC
    from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__Quaternion as Quat
    from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__Twist as Twist
    from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__TwistWithCovariance as TWC
    from rosbags.typesys.stores.ros2_jazzy import geometry_msgs__msg__Vector3 as V3
    from rosbags.typesys.stores.ros2_jazzy import nav_msgs__msg__Odometry as Odometry
    from rosbags.typesys.stores.ros2_jazzy import std_msgs__msg__Header as Header

    return Odometry(
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
        child_frame_id="base_link",
        pose=PWC(
            pose=Pose(position=Point(x=0.0, y=0.0, z=0.0), orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36),
        ),
        twist=TWC(
            twist=Twist(linear=V3(x=0.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)
        ),
    )


def test_round_trip(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / "bag", typestore_with())
    w.add_topic("/odom", "nav_msgs/msg/Odometry")
    payloads = [odom(i) for i in range(20)]
    for i, p in enumerate(payloads):
        w.write("/odom", 1_000_000_000 + i * 10_000_000, p)
    assert (tmp_path / ("bag" + RECORDING_SUFFIX)).is_dir() and not (tmp_path / "bag").exists()
    w.close()
    assert not (tmp_path / ("bag" + RECORDING_SUFFIX)).exists()
    assert (tmp_path / "bag" / "bag.mcap").exists()
    with BagReader(tmp_path / "bag") as r:
        assert not r.recovered
        assert [(t.name, t.msgtype, t.count) for t in r.topics] == [("/odom", "nav_msgs/msg/Odometry", 20)]
        msgs = list(r.messages())
    assert [m.data for m in msgs] == payloads
    assert msgs[3].timestamp == 1_030_000_000
    decoded = STORE.deserialize_cdr(msgs[5].data, "nav_msgs/msg/Odometry")
    assert decoded.pose.pose.position.x == 2.5


def test_custom_types_are_embedded(tmp_path: Path) -> None:
    msg_dir = ROOT / "mntf_msgs" / "msg"
    store = typestore_with([msg_dir])
    assert "mntf_msgs/msg/SimStatus" in store.fielddefs
    w = BagWriter(tmp_path / "b", store)
    w.add_topic("/sim/status", "mntf_msgs/msg/SimStatus")
    w.close()
    with BagReader(tmp_path / "b") as r:
        assert "collision_count" in r.msgdefs["mntf_msgs/msg/SimStatus"]


def test_unknown_type_and_existing_output(tmp_path: Path) -> None:
    w = BagWriter(tmp_path / "b", typestore_with())
    with pytest.raises(BagError, match="no known message definition"):
        w.add_topic("/x", "nope_msgs/msg/Nothing")
    w.close()
    with pytest.raises(BagError, match="already exists"):
        BagWriter(tmp_path / "b", typestore_with())


_KILLED = """
import sys, time
sys.path[:0] = {paths!r}
from mntf_sim.core.bag import BagWriter, typestore_with
from test_bag import odom
w = BagWriter({out!r}, typestore_with(), flush_period=0.05)
w.add_topic("/odom", "nav_msgs/msg/Odometry")
i = 0
while True:
    w.write("/odom", 1_000_000_000 + i * 1_000_000, odom(i))
    i += 1
    if i == 200:
        print("ready", flush=True)
    time.sleep(0.001)
"""


def test_killed_recorder_leaves_a_readable_bag(tmp_path: Path) -> None:
    out = tmp_path / "killed"
    code = _KILLED.format(paths=[str(Path(__file__).parent), *sys.path], out=str(out))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.3)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = tmp_path / ("killed" + RECORDING_SUFFIX)
    assert partial.is_dir() and not out.exists()
    with BagReader(partial) as r:
        assert r.recovered
        msgs = list(r.messages())
    assert len(msgs) >= 200
    ts = [m.timestamp for m in msgs]
    assert ts == sorted(ts) and ts[0] == 1_000_000_000
    assert STORE.deserialize_cdr(msgs[150].data, "nav_msgs/msg/Odometry").pose.pose.position.x == 75.0


def test_bad_bags_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="bag not found"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="no MCAP file"):
        BagReader(tmp_path / "empty")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"definitely not mcap" * 10)
    with pytest.raises(BagError, match="junk.mcap"):
        BagReader(junk)


def closed_bag(path: Path, n: int = 50) -> Path:
    """A closed bag of ``n`` odometry messages stamped 1000, 1001, ... ns; returns its MCAP."""
    w = BagWriter(path, typestore_with(), flush_period=0.0)
    w.add_topic("/odom", "nav_msgs/msg/Odometry")
    for i in range(n):
        w.write("/odom", 1_000 + i, odom(i))
    w.close()
    return path / f"{path.name}.mcap"


def test_truncated_closed_bag_is_read_up_to_the_cut(tmp_path: Path) -> None:
    data = closed_bag(tmp_path / "t").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with BagReader(cut) as r:
        assert r.recovered
        n = len(list(r.messages()))
    assert 0 < n < 50


def test_a_recording_without_index_streams_in_receive_order(tmp_path: Path) -> None:
    import tracemalloc

    import numpy as np

    # Receive times as threads writing to one recorder leave them: mostly rising, some a
    # second behind the message before; one 20 s behind (later than the reorder window).
    stamps = []
    for i in range(400):
        t = i * 250_000_000  # 4 Hz over 100 s
        stamps.append(t - 900_000_000 if i % 7 == 3 else t)
    stamps[40] = stamps[39] - 20 * 10**9
    Array = STORE.types["std_msgs/msg/UInt8MultiArray"]
    Layout = STORE.types["std_msgs/msg/MultiArrayLayout"]
    w = BagWriter(tmp_path / "r", typestore_with(), flush_period=0.0)
    w.add_topic("/blob", "std_msgs/msg/UInt8MultiArray")
    for i, t in enumerate(stamps):
        blob = Array(layout=Layout(dim=[], data_offset=0), data=np.full(50_000, i % 256, np.uint8))
        w.write("/blob", 10**12 + t, bytes(STORE.serialize_cdr(blob, "std_msgs/msg/UInt8MultiArray")))
    w.close()
    data = (tmp_path / "r" / "r.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.9)])  # no summary, no index: record by record
    del data
    got = []
    with BagReader(cut) as r:
        assert r.recovered
        tracemalloc.start()
        try:
            for m in r.messages(["/blob"]):
                got.append(m.timestamp - 10**12)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    # 18 MB of messages read, a window of them held: not the whole bag in memory at once.
    assert peak < 8e6, peak
    assert 300 < len(got) < 400
    late = stamps[40]
    rest = [t for t in got if t != late]
    assert rest == sorted(rest)  # within the window: in order
    assert late in got  # beyond it: played, not lost
    assert sorted(got) == sorted(stamps[: len(got)])


@pytest.mark.skipif(not (ROOT / "bags" / "sample_default" / "metadata.yaml").exists(), reason="sample bag absent")
def test_sample_bag_is_readable() -> None:
    with BagReader(ROOT / "bags" / "sample_default") as r:
        topics = {t.name: t for t in r.topics}
        assert topics["/lidar_points"].count > 300
        assert topics["/lidar_points"].msgtype == "sensor_msgs/msg/PointCloud2"
        assert {"/odom", "/tf", "/tf_static", "/sim/ground_truth", "/clock"} <= set(topics)


@pytest.mark.parametrize(("schemaless", "chunked"), [(False, True), (False, False), (True, True), (True, False)])
def test_an_mcap_from_another_writer_plays_every_message(tmp_path: Path, schemaless: bool, chunked: bool) -> None:
    """Channels without a schema are legal MCAP; rosbags alone yields none of their messages."""
    closed_bag(tmp_path / "b", n=30)
    rewrite_mcap(tmp_path / "b", schemaless=schemaless, chunked=chunked)
    with BagReader(tmp_path / "b") as r:
        msgs = list(r.messages())
        assert r.info().reader == ("mcap" if schemaless else "rosbags")
    assert [m.timestamp for m in msgs] == [1_000 + i for i in range(30)]
    assert {m.msgtype for m in msgs} == {"nav_msgs/msg/Odometry"}
    assert msgs[3].data == odom(3)


def test_a_topic_shorter_than_its_count_is_an_error_naming_it(tmp_path: Path) -> None:
    closed_bag(tmp_path / "b", n=30)
    meta = tmp_path / "b" / "metadata.yaml"
    meta.write_text(meta.read_text().replace("message_count: 30", "message_count: 40"))
    with BagReader(tmp_path / "b") as r, pytest.raises(BagError, match=r"/odom \(30 of 40\)"):
        list(r.messages())


def test_storage_files_outside_the_bag_are_refused(tmp_path: Path) -> None:
    closed_bag(tmp_path / "b", n=5)
    meta = tmp_path / "b" / "metadata.yaml"
    meta.write_text(meta.read_text().replace("- b.mcap", "- ../../elsewhere.mcap"))
    with pytest.raises(BagError, match="outside the bag directory"):
        BagReader(tmp_path / "b")


def test_info_reports_what_ros2_bag_info_shows(tmp_path: Path) -> None:
    mcap = closed_bag(tmp_path / "b", n=12)
    with BagReader(tmp_path / "b") as r:
        info = r.info()
    assert info.files == (mcap.resolve(),) and info.size == mcap.stat().st_size
    assert (info.storage, info.start, info.end, info.message_count) == ("mcap", 1_000, 1_011, 12)
    assert [(t.name, t.count) for t in info.topics] == [("/odom", 12)]
    with BagReader(mcap) as r:  # a bare MCAP file, read record by record
        info = r.info()
    assert (info.reader, info.start, info.end, info.message_count) == ("recovery", 1_000, 1_011, 12)
