"""The planner node serving a map bundle built from a shared world, called over DDS.

A bundle of ipa_Freiburg52_scan is built once (real segmentation, real training with a small
budget) with ``mntf bundle``'s code; the planner runs in its own process with it, and this
process calls PlanPath / GetPlan / LoadMap / SaveMap as a client.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import shared_world
from ros_helpers import call, wait_for_service
from ros_helpers import pose_stamped as _pose

from mntf_common.conversions import path_from_msg
from mntf_common.core.world import load_world
from mntf_planner.core.clearance import ClearanceMap, path_is_safe

pytestmark = pytest.mark.ros

WORLD = "ipa_Freiburg52_scan"


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from mntf_planner.offline import build_bundle

    out = tmp_path_factory.mktemp("bundle") / "freiburg"
    rep = build_bundle(shared_world(WORLD), out, time_budget=4.0, jobs=2, progress=False)
    assert rep.subnetworks >= 5 and not rep.failed
    # The roadmap's segments travel with it, so the planner rolls out nothing at load.
    from mntf_planner.core.bundle import load_bundle

    segments = load_bundle(rep.path).segments
    assert segments is not None and segments.pairs
    return rep.path


def _request(start, goal, frame: str = "map"):  # type: ignore[no-untyped-def]
    from mntf_msgs.srv import PlanPath

    req = PlanPath.Request()
    req.start, req.goal = _pose(*start, frame=frame), _pose(*goal)
    return req


def _pairs(cmap: ClearanceMap, n: int, seed: int) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    from mntf_eval.core.pairs import sample_pairs

    return [(tuple(a), tuple(b)) for a, b in sample_pairs(cmap, n, seed, 1.0)]  # type: ignore[misc]


def _check_ok(resp, cmap: ClearanceMap, start, goal) -> None:  # type: ignore[no-untyped-def]
    from mntf_msgs.srv import PlanPath

    assert resp.error_code == PlanPath.Response.NONE, resp.error_msg
    pts = path_from_msg(resp.path)
    assert np.allclose(pts[0], start, atol=1e-3) and np.allclose(pts[-1], goal, atol=1e-3)
    assert path_is_safe(cmap, pts)
    assert resp.path.header.frame_id == "map"
    assert resp.path_length > 0 and resp.segment_count >= 1


def test_bundle_plans_errors_concurrency_reload(launch_stack, ros_node, bundle, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import rclpy
    from nav_msgs.srv import GetPlan

    from mntf_msgs.srv import LoadMap, PlanPath, SaveMap
    from mntf_planner.core.bundle import load_bundle

    truth = load_world(shared_world(WORLD)).grid
    cmap = ClearanceMap(truth, 0.30)
    launch = launch_stack(("planner",), bundle=str(bundle))
    from mntf_common.qos import SERVICE

    client = ros_node.create_client(PlanPath, "/mntf/plan_path", qos_profile=SERVICE)
    wait_for_service(client, timeout=60, supervisor=launch.supervisor)

    # Valid paths for random pairs, planned by the networks (not the grid) almost always.
    pairs = _pairs(cmap, 25, 3)
    planners = []
    fallback = segments = 0
    for s, g in pairs:
        r = call(ros_node, client, _request(s, g))
        _check_ok(r, cmap, s, g)
        planners.append(r.planner)
        fallback += len(r.fallback_segments)
        segments += r.segment_count
        assert len(r.room_sequence) >= 1
    assert sum(p.startswith("mntf") for p in planners) >= 20, planners
    assert fallback <= 0.5 * segments  # a 4 s training budget; the benchmark measures quality

    # GetPlan for generic nav_msgs clients.
    gp = ros_node.create_client(GetPlan, "/mntf/get_plan")
    wait_for_service(gp, supervisor=launch.supervisor)
    req = GetPlan.Request()
    req.start, req.goal = _pose(*pairs[0][0]), _pose(*pairs[0][1])
    pts = path_from_msg(call(ros_node, gp, req).plan)
    assert len(pts) >= 2 and path_is_safe(cmap, pts)

    # The shipped example client, run as a user would (its own process, the stack's domain).
    (s, g), wall_cell = pairs[1], np.argwhere(truth.data >= 50)[0]
    wall_xy = truth.cell_to_world(*wall_cell)
    ex_env = {**os.environ, **{k: launch.env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}}
    cmd = ["plan_route", "--start", *map(str, s), "--goal", *map(str, g), "--poses"]
    ok = subprocess.run(cmd, env=ex_env, capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    head, *rows = ok.stdout.strip().splitlines()
    assert head.startswith("path:"), ok.stdout
    shown = np.array([[float(v) for v in row.split()] for row in rows])
    assert np.allclose(shown[0], s, atol=1e-3) and np.allclose(shown[-1], g, atol=1e-3)
    assert path_is_safe(cmap, shown)
    bad = subprocess.run(
        ["plan_route", "--start", str(wall_xy[0]), str(wall_xy[1]), "--goal", *map(str, g)],
        env=ex_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 1 and f"error {PlanPath.Response.START_OCCUPIED}" in bad.stdout, bad.stdout + bad.stderr

    # Each bad request has its code.
    free = pairs[0][0]
    wall = tuple(float(v) for v in truth.cell_to_world(*np.argwhere(truth.data >= 50)[0]))
    unknown_cells = np.argwhere(truth.data < 0)
    outside = (truth.origin_x - 5.0, truth.origin_y - 5.0)
    cases = [
        (_request(outside, free), PlanPath.Response.START_OUTSIDE_MAP),
        (_request(free, outside), PlanPath.Response.GOAL_OUTSIDE_MAP),
        (_request(wall, free), PlanPath.Response.START_OCCUPIED),
        (_request(free, wall), PlanPath.Response.GOAL_OCCUPIED),
        (_request((math.nan, 1.0), free), PlanPath.Response.INVALID_REQUEST),
        (_request(free, free, frame="odom"), PlanPath.Response.TF_ERROR),
    ]
    if len(unknown_cells):
        unk = tuple(float(v) for v in truth.cell_to_world(*unknown_cells[len(unknown_cells) // 2]))
        cases.append((_request(unk, free), PlanPath.Response.START_UNKNOWN))
    for req, code in cases:
        r = call(ros_node, client, req)
        assert r.error_code == code, (code, r.error_code, r.error_msg)
        assert r.error_msg and len(r.path.poses) == 0

    # 50 concurrent requests, all answered correctly.
    many = _pairs(cmap, 50, 11)
    futures = [client.call_async(_request(s, g)) for s, g in many]
    end = time.monotonic() + 120
    while not all(f.done() for f in futures) and time.monotonic() < end:
        rclpy.spin_once(ros_node, timeout_sec=0.05)
    assert all(f.done() for f in futures), "not every concurrent request was answered"
    for f, (s, g) in zip(futures, many, strict=True):
        _check_ok(f.result(), cmap, s, g)

    # Bundle reload while clients are calling: every answer stays correct.
    copy = tmp_path / "copy"
    shutil.copytree(bundle, copy)
    # The reloading client spins in its own thread with its own executor.
    from rclpy.executors import SingleThreadedExecutor

    other = rclpy.create_node("reload_client", context=ros_node.context)
    ex = SingleThreadedExecutor(context=ros_node.context)
    ex.add_node(other)

    def other_call(cli, req, timeout: float = 120.0):  # type: ignore[no-untyped-def]
        fut = cli.call_async(req)
        ex.spin_until_future_complete(fut, timeout_sec=timeout)
        assert fut.done(), f"{cli.srv_name} did not answer"
        return fut.result()

    loader = other.create_client(LoadMap, "/mntf/load_map")
    end = time.monotonic() + 20
    while not loader.service_is_ready() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)
    lreq = LoadMap.Request()
    lreq.bundle_path = str(copy)
    result: list[object] = []
    errors: list[BaseException] = []

    def reload() -> None:
        try:
            result.append(other_call(loader, lreq))
        except BaseException as exc:  # noqa: BLE001 - reported by the assertion below
            errors.append(exc)

    th = threading.Thread(target=reload)
    th.start()
    answered = 0
    while th.is_alive() or answered < 10:
        s, g = many[answered % len(many)]
        _check_ok(call(ros_node, client, _request(s, g)), cmap, s, g)
        answered += 1
    th.join()
    assert not errors, errors
    assert result and result[0].success, getattr(result[0], "error_msg", "")
    assert result[0].subnetwork_count >= 5

    # Bad bundles are refused with their codes; the served bundle stays in place.
    lreq.bundle_path = str(tmp_path / "missing")
    assert other_call(loader, lreq).error_code == LoadMap.Response.NOT_FOUND
    (tmp_path / "not_a_bundle").mkdir()
    lreq.bundle_path = str(tmp_path / "not_a_bundle")
    assert other_call(loader, lreq).error_code == LoadMap.Response.INVALID_BUNDLE
    _check_ok(call(ros_node, client, _request(*pairs[1])), cmap, *pairs[1])

    # SaveMap writes a bundle that loads back with the same rooms and networks.
    saver = other.create_client(SaveMap, "/mntf/save_map")
    end = time.monotonic() + 20
    while not saver.service_is_ready() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.1)
    sreq = SaveMap.Request()
    sreq.bundle_path = str(tmp_path / "saved")
    sres = other_call(saver, sreq, timeout=60)
    assert sres.success, sres.error_msg
    back, orig = load_bundle(sres.bundle_path), load_bundle(bundle)
    assert sorted(back.checkpoints) == sorted(orig.checkpoints)
    assert np.array_equal(back.labels, orig.labels)

    # Attacks over DDS (docs/reliability.md): a bundle whose checkpoint is a pickle that runs
    # a command, with a manifest that vouches for it, is refused and the command never runs.
    import hashlib
    import json
    import pickle

    marker = tmp_path / "pwned"

    class Payload:
        def __reduce__(self):  # type: ignore[no-untyped-def]
            return (os.system, (f"touch {marker}",))

    evil = tmp_path / "evil"
    shutil.copytree(bundle, evil)
    manifest = json.loads((evil / "manifest.json").read_text())
    victim = evil / manifest["subnetworks"][0]["checkpoint"]
    victim.write_bytes(pickle.dumps(Payload()))
    manifest["subnetworks"][0]["sha256"] = hashlib.sha256(victim.read_bytes()).hexdigest()
    (evil / "manifest.json").write_text(json.dumps(manifest))
    lreq.bundle_path = str(evil)
    r = other_call(loader, lreq)
    assert r.error_code == LoadMap.Response.INCOMPATIBLE_MODEL and "pickled" in r.error_msg, r.error_msg
    assert not marker.exists()
    manifest["subnetworks"][0]["checkpoint"] = "../../outside.safetensors"
    (evil / "manifest.json").write_text(json.dumps(manifest))
    r = other_call(loader, lreq)
    assert r.error_code == LoadMap.Response.INVALID_BUNDLE and "outside" in r.error_msg, r.error_msg
    # save_map never replaces what mntf did not write, nor the bundle being served (copy/).
    home = tmp_path / "home"
    home.mkdir()
    (home / "notes.txt").write_text("mine")
    for target in (home, copy / "subnetworks", copy):
        sreq.bundle_path = str(target)
        r = other_call(saver, sreq, timeout=60)
        assert r.error_code == SaveMap.Response.REFUSED and not r.success, (target, r.error_msg)
    assert (home / "notes.txt").read_text() == "mine" and sorted(p.name for p in home.iterdir()) == ["notes.txt"]
    assert load_bundle(copy).checkpoints.keys() == orig.checkpoints.keys()
    _check_ok(call(ros_node, client, _request(*pairs[1])), cmap, *pairs[1])
    launch.supervisor.check()
    ex.shutdown()
    other.destroy_node()


def test_empty_graph_code(launch_stack, ros_node) -> None:  # type: ignore[no-untyped-def]
    from nav_msgs.msg import OccupancyGrid

    from mntf_common.conversions import grid_to_msg
    from mntf_common.qos import LATCHED
    from mntf_msgs.srv import PlanPath

    truth = load_world(shared_world(WORLD)).grid
    launch = launch_stack(("planner",), namespace="solo", overrides={"planner": {"require_graph": "true"}})
    pub = ros_node.create_publisher(OccupancyGrid, "/solo/map", LATCHED)
    pub.publish(grid_to_msg(truth, ros_node.get_clock().now().to_msg()))
    client = ros_node.create_client(PlanPath, "/solo/mntf/plan_path")
    wait_for_service(client, supervisor=launch.supervisor)
    cmap = ClearanceMap(truth, 0.30)
    s, g = _pairs(cmap, 1, 5)[0]
    deadline = time.monotonic() + 30
    while True:
        r = call(ros_node, client, _request(s, g))
        if r.error_code != PlanPath.Response.INVALID_PLANNER or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert r.error_code == PlanPath.Response.EMPTY_GRAPH, (r.error_code, r.error_msg)
