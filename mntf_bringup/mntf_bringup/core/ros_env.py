"""The DDS environment every ROS process started by mntf runs with.

Default DDS discovery multicasts on every network interface; this stack's launcher, its test
harness, its benchmarks and CI confine discovery to the loopback interface with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and give each run its own ``ROS_DOMAIN_ID`` so
that concurrent runs on one machine never see each other. Only an explicit
``discovery_range`` argument (``mntf launch --discovery-range SUBNET`` on the robot) widens it.
"""

from __future__ import annotations

import os
import random
from collections.abc import Mapping

DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF")
MAX_DOMAIN_ID = 101  # highest id that is safe on every platform (ROS 2 docs, domain ids)


def pick_domain_id(seed: int | None = None) -> int:
    """A domain id for one run, drawn in 1..101 (0 is left to hand-started tools)."""
    return random.Random(seed).randint(1, MAX_DOMAIN_ID)


def ros_environment(
    base: Mapping[str, str] | None = None,
    domain_id: int | None = None,
    discovery_range: str = "LOCALHOST",
) -> dict[str, str]:
    """A copy of ``base`` (default: os.environ) with the DDS confinement applied.

    ``domain_id`` None keeps an explicit ROS_DOMAIN_ID of ``base`` (a deliberate choice of the
    caller, e.g. to reach the stack from another shell) and otherwise picks one for this run.
    """
    env = dict(os.environ if base is None else base)
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f"discovery range must be one of {DISCOVERY_RANGES}, got {discovery_range!r}")
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; never let it contradict the range
    if domain_id is None:
        existing = env.get("ROS_DOMAIN_ID", "")
        domain_id = int(existing) if existing.isdigit() and 0 <= int(existing) <= MAX_DOMAIN_ID else pick_domain_id()
    if not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env
