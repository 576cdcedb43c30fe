"""Example client: plan one route with the planner's PlanPath service and print it.

The shortest useful program that uses mntf from another node (copy it into your own package)::

    source ros2_ws/install/setup.bash
    export ROS_DOMAIN_ID=<the id mntf launch printed>
    plan_route --start 1.0 2.0 --goal 8.5 3.0          # [m] in frame map
    plan_route --start 1.0 2.0 --goal 8.5 3.0 --poses  # also print every pose of the path

Exit status: 0 a valid path came back; 1 the planner answered with an error (its Nav2-style
code and message are printed); 2 no planner answered in time. DDS stays on this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the caller's environment says otherwise.
"""

from __future__ import annotations

import argparse
import os
import sys

EXIT_OK, EXIT_PLAN_ERROR, EXIT_NO_PLANNER = 0, 1, 2


def _parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="plan_route", description=__doc__.split("\n", 1)[0])
    p.add_argument("--start", nargs=2, type=float, required=True, metavar=("X", "Y"), help="[m] in frame map")
    p.add_argument("--goal", nargs=2, type=float, required=True, metavar=("X", "Y"), help="[m] in frame map")
    p.add_argument("--service", default="/mntf/plan_path", help="PlanPath service name")
    p.add_argument("--radius", type=float, default=0.0, help="[m] robot radius (0: the planner's)")
    p.add_argument("--wait", type=float, default=10.0, help="[s] wait this long for the service")
    p.add_argument("--poses", action="store_true", help="print every pose of the path")
    return p.parse_args(argv)


def main(args: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args, try_shutdown

    from mntf_client import PlanClient

    argv = sys.argv if args is None else ["plan_route", *args]
    ns = _parse(remove_ros_args(argv)[1:])
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    rclpy.init(args=argv)
    node = rclpy.create_node("plan_route")
    try:
        client = PlanClient(node, ns.service)
        if not client.wait(ns.wait):
            print(f"no planner serves {ns.service} (waited {ns.wait:.0f} s)", file=sys.stderr)
            return EXIT_NO_PLANNER
        try:
            r = client.plan(tuple(ns.start), tuple(ns.goal), robot_radius=ns.radius)
        except TimeoutError as exc:
            print(str(exc), file=sys.stderr)
            return EXIT_NO_PLANNER
        if r.error_code != 0:
            print(f"planning failed: error {r.error_code}: {r.error_msg}")
            return EXIT_PLAN_ERROR
        print(
            f"path: {len(r.path.poses)} poses, {r.path_length:.2f} m, planned in "
            f"{1000 * r.planning_time:.1f} ms by {r.planner}, fallback segments {list(r.fallback_segments)}"
        )
        if ns.poses:
            for ps in r.path.poses:
                print(f"{ps.pose.position.x:.3f} {ps.pose.position.y:.3f}")
        return EXIT_OK
    except (KeyboardInterrupt, ExternalShutdownException):
        return 130
    finally:
        node.destroy_node()
        try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
