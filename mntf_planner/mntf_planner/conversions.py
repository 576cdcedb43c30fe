"""Conversions between planner messages and the planner core's types."""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped

from mntf_common.conversions import pose_xy
from mntf_planner.errors import WrongFrame


def request_xy(pose: PoseStamped, frame_id: str, which: str) -> tuple[float, float]:
    """(x, y) [m] of a request pose; refuses poses in a frame other than ``frame_id``.

    An empty frame id is taken as ``frame_id`` (Nav2 does the same for GetPlan clients).
    """
    frame = pose.header.frame_id.lstrip("/")
    if frame and frame != frame_id:
        raise WrongFrame(
            f"{which} is in frame '{pose.header.frame_id}', the planner plans in '{frame_id}' and has no transform"
        )
    return pose_xy(pose.pose)
