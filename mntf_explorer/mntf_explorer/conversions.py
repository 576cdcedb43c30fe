"""Conversions between explorer messages and the explorer core's types: plan answers, RViz markers."""

from __future__ import annotations

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from mntf_common.conversions import path_from_msg
from mntf_explorer.core.session import PlanAnswer
from mntf_msgs.msg import ExplorationStatus
from mntf_msgs.srv import PlanPath


def answer_from_msg(resp: PlanPath.Response | None) -> PlanAnswer | None:
    """A PlanPath response as the session's answer (None: no answer in time)."""
    if resp is None:
        return None
    code = int(resp.error_code)
    path = path_from_msg(resp.path) if code == 0 else None
    return PlanAnswer(code, str(resp.error_msg), path, float(resp.travel_time))


def exploration_markers(status: ExplorationStatus) -> MarkerArray:
    """Frontier cluster centres (orange spheres) and the current goal (green, red while
    backtracking) for RViz, in the status message's frame."""
    arr = MarkerArray()
    front = Marker()
    front.header = status.header
    front.ns, front.id, front.type, front.action = "frontiers", 0, Marker.SPHERE_LIST, Marker.ADD
    front.scale.x = front.scale.y = front.scale.z = 0.3
    front.color = ColorRGBA(r=1.0, g=0.55, b=0.0, a=0.9)
    front.pose.orientation.w = 1.0
    front.points = [Point(x=p.x, y=p.y, z=0.1) for p in status.frontier_centres]
    arr.markers.append(front)
    goal = Marker()
    goal.header = status.header
    goal.ns, goal.id, goal.type = "goal", 0, Marker.CYLINDER
    goal.action = Marker.ADD if status.has_goal else Marker.DELETE
    goal.pose = status.current_goal.pose
    goal.pose.orientation.w = 1.0
    goal.scale.x = goal.scale.y = 0.4
    goal.scale.z = 0.05
    goal.color = ColorRGBA(r=0.9, g=0.1, b=0.1, a=0.8) if status.backtracking else ColorRGBA(r=0.1, g=0.8, b=0.2, a=0.8)
    arr.markers.append(goal)
    return arr
