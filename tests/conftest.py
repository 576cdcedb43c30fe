"""Test harness: real node processes over real DDS, confined to loopback.

At import, before anything can create a DDS participant, this sets
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and a ``ROS_DOMAIN_ID`` unique to this test run,
for this process (the in-process test clients) and every child it starts. ``launch_stack``
starts stack nodes as separate processes through the product's own launcher and always tears
them down; ``ros_node`` is an rclpy node in the test process for client calls.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from mntf_bringup.core.ros_env import DomainLease

ROOT = Path(__file__).resolve().parents[1]
SHARED_WORLDS = ROOT.parent / "shared" / "worlds"
SHARED_WORLD_NAMES = ("ipa_Freiburg52_scan", "ipa_lab_c_scan", "ipa_office_d", "kth_50052751")

# A domain per run, leased for the whole session (the product's rule: no other mntf run on
# this machine, a benchmark's `mntf explore` say, holds it); an explicit MNTF_TEST_DOMAIN_ID wins.
_LEASE = DomainLease.take(int(os.environ["MNTF_TEST_DOMAIN_ID"]) if os.environ.get("MNTF_TEST_DOMAIN_ID") else None)
_DOMAIN = _LEASE.domain_id
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN)
os.environ.pop("ROS_LOCALHOST_ONLY", None)

sys.path.insert(0, str(Path(__file__).resolve().parent))


def generated_world(folder: Path, name: str, rooms: int, seed: int) -> Path:
    """A procedural building written by ``mntf world generate`` (the product's own command)."""
    import subprocess

    path = folder / name / f"{name}.yaml"
    cmd = ["mntf", "world", "generate", "--out", str(path), "--rooms", str(rooms), "--seed", str(seed)]
    subprocess.run(cmd, check=True, capture_output=True, env=os.environ.copy())
    return path


# Buildings the product generates (``mntf world generate``, with ground-truth rooms and
# furniture heights) for every test that does not need a real scan: name -> (rooms, seed).
BUILDINGS = {"house": (6, 2), "office": (12, 5)}
_BUILT: dict[str, Path] = {}
_BUILT_ROOTS: list[Path] = []


def building(name: str) -> Path:
    """A generated building, made once per test session."""
    import tempfile

    if name not in _BUILT:
        rooms, seed = BUILDINGS[name]
        root = Path(tempfile.mkdtemp(prefix=f"mntf_building_{name}_"))
        _BUILT_ROOTS.append(root)
        _BUILT[name] = generated_world(root, name, rooms=rooms, seed=seed)
    return _BUILT[name]


def rewrite_mcap(bag: Path, schemaless: bool = False, chunked: bool = True) -> None:
    """Write the bag's MCAP again with the mcap library (another writer than rosbags')."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    mcap = next(bag.glob("*.mcap"))
    with open(mcap, "rb") as f:
        recs = list(make_reader(f).iter_messages())
    with open(mcap, "wb") as f:
        w = Writer(f, use_chunking=chunked)
        w.start(profile="ros2", library="another writer")
        ids: dict[int, int] = {}
        for schema, channel, msg in recs:
            if channel.id not in ids:
                sid = 0 if schemaless else w.register_schema(schema.name, schema.encoding, schema.data)
                ids[channel.id] = w.register_channel(channel.topic, channel.message_encoding, sid, channel.metadata)
            w.add_message(ids[channel.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        w.finish()


def solvable_pairs(world_yaml: Path, n: int) -> list[tuple[tuple[float, float], tuple[float, float], float]]:
    """``n`` start-goal pairs [m] the core planner solves on the world, longest route first."""
    from mntf_common.core.world import load_world
    from mntf_planner.core.planner import Planner, PlannerOptions
    from mntf_planner.errors import PlanningError

    g = load_world(world_yaml).grid
    planner = Planner(PlannerOptions())
    planner.set_map(g)
    free = np.argwhere(g.data == 0)
    rng = np.random.default_rng(7)

    def xy(c: np.ndarray) -> tuple[float, float]:
        return (g.origin_x + (c[1] + 0.5) * g.resolution, g.origin_y + (c[0] + 0.5) * g.resolution)

    out = []
    while len(out) < n:
        a, b = xy(free[rng.integers(len(free))]), xy(free[rng.integers(len(free))])
        try:
            outcome = planner.plan(a, b, 0.0, 0.0)
        except PlanningError:
            continue
        out.append((a, b, outcome.length))
    return sorted(out, key=lambda p: -p[2])


def shared_world(name: str) -> Path:
    """A real floor plan of ../shared/worlds, for the tests that need a real scan (accuracy of
    mapping and segmentation, planning on real plans); skips without it."""
    path = SHARED_WORLDS / f"{name}.yaml"
    if not path.exists():
        pytest.skip(f"shared world {path} not present")
    return path


@pytest.fixture(scope="session")
def domain_id() -> int:
    return _DOMAIN


@pytest.fixture
def ros_node() -> Iterator[object]:
    import rclpy

    rclpy.init()
    node = rclpy.create_node(f"test_client_{os.getpid()}")
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def launch_stack(tmp_path: Path) -> Iterator[Callable[..., object]]:
    """Factory: ``launch_stack(nodes, world=..., overrides=...)`` -> a started Launch."""
    from mntf_bringup.launcher import Launch, LaunchOptions

    started: list[Launch] = []

    def start(nodes: tuple[str, ...], **kw: object) -> Launch:
        kw.setdefault("log_dir", str(tmp_path / f"logs{len(started)}"))
        kw.setdefault("echo", False)
        launch = Launch(LaunchOptions(nodes=nodes, domain_id=_DOMAIN, **kw))  # type: ignore[arg-type]
        assert launch.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        launch.__enter__()
        started.append(launch)
        return launch

    try:
        yield start
    finally:
        for launch in started:
            launch.__exit__(None, None, None)


def pytest_sessionfinish(session, exitstatus) -> None:  # type: ignore[no-untyped-def]
    """Remove the generated buildings (only the directories this session made)."""
    import shutil

    for root in _BUILT_ROOTS:
        shutil.rmtree(root, ignore_errors=True)


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:  # type: ignore[no-untyped-def]
    """One line at the end: how many tests skipped, and why (grouped by reason)."""
    skipped = terminalreporter.stats.get("skipped", [])
    if not skipped:
        terminalreporter.write_line("skipped: none")
        return
    reasons: dict[str, int] = {}
    for rep in skipped:
        longrepr = rep.longrepr
        reason = str(longrepr[2]) if isinstance(longrepr, tuple) and len(longrepr) == 3 else str(longrepr)
        reason = reason.removeprefix("Skipped: ")
        if "shared world" in reason:
            reason = f"the shared floor plans are absent ({SHARED_WORLDS})"
        reasons[reason] = reasons.get(reason, 0) + 1
    detail = "; ".join(f"{n} because {r}" for r, n in sorted(reasons.items(), key=lambda kv: -kv[1]))
    terminalreporter.write_line(f"skipped: {len(skipped)} tests: {detail}")
