"""Explorer messages <-> the session's types, without rclpy.init."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import PoseStamped

from mntf_explorer.conversions import answer_from_msg
from mntf_explorer.core.session import Phase
from mntf_msgs.msg import ExplorationStatus
from mntf_msgs.srv import PlanPath


def test_phases_mirror_the_status_message() -> None:
    states = {
        k[len("STATE_") :]: getattr(ExplorationStatus, k) for k in dir(ExplorationStatus) if k.startswith("STATE_")
    }
    assert states == {p.name: p.value for p in Phase}


def test_a_plan_response_becomes_an_answer() -> None:
    resp = PlanPath.Response()
    for x in (0.0, 1.0, 2.5):
        ps = PoseStamped()
        ps.pose.position.x = x
        resp.path.poses.append(ps)
    resp.travel_time = 4.5
    ans = answer_from_msg(resp)
    assert ans is not None and ans.ok and ans.travel_time == 4.5
    assert ans.path is not None and np.allclose(ans.path[:, 0], [0.0, 1.0, 2.5])
    resp.error_code, resp.error_msg = PlanPath.Response.NO_VALID_PATH, "walled in"
    refused = answer_from_msg(resp)
    assert refused is not None and not refused.ok and refused.path is None and refused.message == "walled in"
    assert answer_from_msg(None) is None
