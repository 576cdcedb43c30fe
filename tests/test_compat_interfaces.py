"""The compatibility interface packages (compat/) hash like the real ones.

nav2_msgs and tf2_msgs have no PyPI wheel; scripts/setup.sh builds their definitions from
compat/ where they are missing. RIHS01 type hashes (REP 2011) cover names, field types and
nested types, so equal definitions give equal hashes and a real Nav2 or tf2 interoperates. The
test checks the hashes the build computed for the types we share with the wheels (PoseStamped,
Path, ...) against the wheels' own, and pins ComputePathToPose's, so an edit of the copied
definition fails here; on an apt install it checks the real nav2_msgs against the same pins.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

# Computed by rosidl from nav2_msgs 1.3.11's (Jazzy) ComputePathToPose.action.
PINNED = {
    "nav2_msgs/action/ComputePathToPose_Goal": "RIHS01_9b2a136db06950716ad4a46b9d01bb628703cad155650c0b8233fb6a2f2783fa",
    "nav2_msgs/action/ComputePathToPose_Result": "RIHS01_7178b0d4da2f4d4243f3b95db1051384e4fdd2226a14518f04547b13cdfa0253",
    "nav2_msgs/action/ComputePathToPose_Feedback": "RIHS01_65f211af92621424a97b9f54224f75c04e748d9b998115a39f6f03a684e01f1b",
}


def _hashes(package: str, kind: str, name: str) -> dict[str, str]:
    """The type hashes rosidl wrote for an interface: workspace first, then the ROS install
    (the wheels put theirs under the virtual environment's share/)."""
    prefixes = [*os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep), sys.prefix]
    for prefix in filter(None, prefixes):
        f = Path(prefix) / "share" / package / kind / f"{name}.json"
        if f.is_file():
            doc = json.loads(f.read_text())
            return {h["type_name"]: h["hash_string"] for h in doc["type_hashes"]}
    raise AssertionError(f"{package}/{kind}/{name}.json not found under {prefixes}")


def test_compute_path_to_pose_hashes_match_nav2_and_the_wheels() -> None:
    ours = _hashes("nav2_msgs", "action", "ComputePathToPose")
    for name, value in PINNED.items():
        assert ours[name] == value, name
    shared = {
        "geometry_msgs/msg/PoseStamped": ("geometry_msgs", "msg", "PoseStamped"),
        "nav_msgs/msg/Path": ("nav_msgs", "msg", "Path"),
        "builtin_interfaces/msg/Duration": ("builtin_interfaces", "msg", "Duration"),
        "unique_identifier_msgs/msg/UUID": ("unique_identifier_msgs", "msg", "UUID"),
    }
    for type_name, (pkg, kind, name) in shared.items():
        assert ours[type_name] == _hashes(pkg, kind, name)[type_name], type_name


def test_tf_message_hash_matches_the_wheels_types() -> None:
    ours = _hashes("tf2_msgs", "msg", "TFMessage")
    stamped = _hashes("geometry_msgs", "msg", "TransformStamped")
    assert ours["geometry_msgs/msg/TransformStamped"] == stamped["geometry_msgs/msg/TransformStamped"]
