"""An example SROS2 access-control policy for the mntf stack (``python -m mntf_bringup.sros2``).

Without DDS security every participant of the domain can call every service and publish on
every topic: ``load_map``/``save_map`` of the planner, ``subnetwork_status`` that tells the
planner which weights to fetch, ``get_weights`` that serves them. SROS2 (``ros2 security``) signs each node's participant with
a certificate from its enclave and enforces a permissions file per enclave. This module writes
the policy XML that ``ros2 security create_permission`` / ``generate_artifacts -p`` read: one
enclave per node, each allowed only the topics and services the node uses. Names are relative
to the node's namespace, as SROS2 resolves them (``/map`` is absolute).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr


@dataclass(frozen=True)
class Access:
    node: str
    ns: str  # "/" or "/mntf"
    publish: tuple[str, ...] = ()
    subscribe: tuple[str, ...] = ()
    reply: tuple[str, ...] = ()  # services it serves
    request: tuple[str, ...] = ()  # services it calls


# Who may do what: the README's node table. Only the trainer publishes subnetwork_status and
# serves get_weights, only the planner serves load_map/save_map; only the CLI enclave (``mntf_cli``) may call those two.
STACK: tuple[Access, ...] = (
    Access(
        "simulator",
        "/",
        ("lidar_points", "odom", "/tf", "/tf_static", "sim/ground_truth", "sim/status", "/clock"),
        ("cmd_vel",),
    ),
    Access("occupancy_mapper", "/", ("map",), ("lidar_points", "odom")),
    Access("map_publisher", "/", ("map",), (), ("load_map",)),
    Access(
        "room_segmenter",
        "/mntf",
        ("rooms", "nav_graph", "room_labels", "room_markers"),
        ("/map", "edge_weights", "exploration_status"),
    ),
    Access(
        "trainer",
        "/mntf",
        ("subnetwork_status", "edge_weights", "subnetwork_markers"),
        ("/map", "rooms", "room_labels", "nav_graph"),
        ("get_weights",),
    ),
    Access(
        "planner",
        "/mntf",
        ("plan",),
        ("/map", "room_labels", "rooms", "nav_graph", "subnetwork_status"),
        ("plan_path", "get_plan", "save_map", "load_map"),
        ("get_weights",),
    ),
    Access(
        "explorer",
        "/mntf",
        ("/cmd_vel", "exploration_status", "exploration_markers"),
        ("/map", "/odom", "rooms"),
        ("pause", "resume"),
        ("plan_path",),
    ),
    Access(
        "mntf_cli",
        "/mntf",
        (),
        ("exploration_status", "subnetwork_status"),
        (),
        ("plan_path", "get_plan", "save_map", "load_map"),
    ),
)


def _names(tag: str, names: tuple[str, ...]) -> list[str]:
    return [f"            <{tag}>{n}</{tag}>" for n in names]


def policy_xml(stack: tuple[Access, ...] = STACK) -> str:
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', '<policy version="0.2.0">', "  <enclaves>"]
    for a in stack:
        path = f"{a.ns.rstrip('/')}/{a.node}"
        lines += [f"    <enclave path={quoteattr(path)}>", "      <profiles>"]
        lines.append(f"        <profile ns={quoteattr(a.ns)} node={quoteattr(a.node)}>")
        if a.publish:
            lines += ['          <topics publish="ALLOW">', *_names("topic", a.publish), "          </topics>"]
        if a.subscribe:
            lines += ['          <topics subscribe="ALLOW">', *_names("topic", a.subscribe), "          </topics>"]
        if a.reply:
            lines += ['          <services reply="ALLOW">', *_names("service", a.reply), "          </services>"]
        if a.request:
            lines += ['          <services request="ALLOW">', *_names("service", a.request), "          </services>"]
        # Every node serves its own parameter services and reports on /rosout and /diagnostics.
        lines += [
            '          <topics publish="ALLOW">',
            "            <topic>/rosout</topic>",
            "            <topic>/diagnostics</topic>",
            "            <topic>/parameter_events</topic>",
            "          </topics>",
            '          <services reply="ALLOW">',
            *(f"            <service>~/{s}</service>" for s in _PARAMETER_SERVICES),
            "          </services>",
            "        </profile>",
            "      </profiles>",
            "    </enclave>",
        ]
    lines += ["  </enclaves>", "</policy>", ""]
    return "\n".join(lines)


_PARAMETER_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
)


def main() -> int:
    sys.stdout.write(policy_xml())
    return 0


if __name__ == "__main__":
    sys.exit(main())
