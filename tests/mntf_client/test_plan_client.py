"""PlanClient sends a request again when its answer does not come (a response Fast DDS dropped)."""

from __future__ import annotations

import threading
import time

import pytest

pytestmark = pytest.mark.ros


def test_an_unanswered_request_is_sent_again(ros_node) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from mntf_client import PlanClient
    from mntf_msgs.srv import PlanPath

    calls: list[float] = []

    def serve(_req: PlanPath.Request, resp: PlanPath.Response) -> PlanPath.Response:
        calls.append(time.monotonic())
        if len(calls) == 1:
            time.sleep(2.5)  # the first answer comes after the client sent the request again
        resp.error_msg = f"answer {len(calls)}"
        return resp

    server = rclpy.create_node("fake_planner", context=ros_node.context)
    server.create_service(PlanPath, "/test_plan_client/plan_path", serve)
    ex = SingleThreadedExecutor(context=ros_node.context)
    ex.add_node(server)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.1) for _ in iter(stop.is_set, True)])
    spinner.start()
    try:
        client = PlanClient(ros_node, "/test_plan_client/plan_path")
        assert client.wait(10.0)
        resp = client.call(client.request((0.0, 0.0), (1.0, 1.0)), timeout=10.0, resend_after=1.5)
        # The original stays pending: its late answer is taken, the copy's is not waited for.
        assert resp.error_msg == "answer 1"
        end = time.monotonic() + 5.0
        while len(calls) < 2 and time.monotonic() < end:
            time.sleep(0.05)
        assert len(calls) == 2 and calls[1] - calls[0] >= 2.0  # it was sent again, served behind the first
    finally:
        stop.set()
        spinner.join(timeout=5.0)
        ex.shutdown()
        server.destroy_node()
