"""mntf_client is what a user's node depends on: importing it loads rclpy and the messages,
never the stack (mntf_common, torch, OpenCV, SciPy)."""

from __future__ import annotations

import subprocess
import sys


def test_importing_the_client_loads_nothing_of_the_stack() -> None:
    code = (
        "import sys, mntf_client\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('torch', 'cv2', 'scipy', 'sklearn', 'mntf_common', 'mntf_planner', 'mntf_fields', 'mntf_bringup'))\n"
        "print(heavy)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_the_request_is_in_the_frame_and_radius_asked() -> None:
    from mntf_client import PlanClient

    req = PlanClient.request((1.0, 2.0), (3.5, -1.0), frame_id="map", robot_radius=0.4, timeout=2.0)
    assert (req.start.pose.position.x, req.start.pose.position.y) == (1.0, 2.0)
    assert (req.goal.pose.position.x, req.goal.pose.position.y) == (3.5, -1.0)
    assert req.start.header.frame_id == req.goal.header.frame_id == "map"
    assert req.goal.pose.orientation.w == 1.0 and (req.robot_radius, req.timeout) == (0.4, 2.0)
