#!/usr/bin/env python3
"""Planner under load: answered / lost requests and round-trip latency over real DDS.

Starts ``map_publisher`` + ``planner`` (``mntf launch known_map``) on a world, then client
processes that each hold several PlanPath clients. Closed loop: every client sends its next
request when the last one is answered, ``--requests`` in all; a request unanswered after
``--give-up`` seconds counts as lost (no resend: the point is to see what the server drops).
Burst: ``--burst`` requests sent at once from one process's clients, then waited for.

Prints one row per scenario: clients, requests, answered, lost, p50 / p99 / max latency [ms],
the planner's resident memory before and after [MB]. With ``--out`` writes the rows as JSON.

    python benchmarks/plan_load.py [--world W.yaml] [--scenarios 1x20 16x20 100x10 burst2000]

A scenario ``NxR`` is N clients x R requests each, spread over ``--processes`` processes
(at most N); ``burstK`` is K requests at once. Run from a sourced workspace
(``source ros2_ws/install/setup.bash``); DDS stays on loopback with a fresh domain id.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from procstatus import memory_mb

CLIENT = r"""
import json, sys, time
import numpy as np
import rclpy
from mntf_msgs.srv import PlanPath
from mntf_client import PlanClient

n_clients, n_requests, give_up, burst, seed = (int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]),
                                               int(sys.argv[4]), int(sys.argv[5]))
qos_name = sys.argv[6] if len(sys.argv) > 6 else "default"
resend = float(sys.argv[7]) if len(sys.argv) > 7 else 0.0
pairs = json.loads(sys.stdin.readline())
rclpy.init()
node = rclpy.create_node(f"load_client_{seed}")
if qos_name == "default":
    clients = [node.create_client(PlanPath, "/mntf/plan_path") for _ in range(n_clients)]
else:
    from mntf_common.qos import SERVICE
    clients = [node.create_client(PlanPath, "/mntf/plan_path", qos_profile=SERVICE) for _ in range(n_clients)]
end = time.monotonic() + 60
while not all(c.service_is_ready() for c in clients) and time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print("ready", flush=True)
sys.stdin.readline()  # go
lat, server, errors = [], [], 0
rng = np.random.default_rng(seed)
def req():
    a, g = pairs[int(rng.integers(len(pairs)))]
    return PlanClient.request(tuple(a), tuple(g))
pending = {}  # future -> (client index, first sent, last sent, request, resends of it, all its copies)
sent = resends = 0
def send(i, r, first=None, k=0, copies=None):
    now = time.monotonic()
    copies = [] if copies is None else copies
    fut = clients[i].call_async(r)
    copies.append(fut)
    pending[fut] = (i, now if first is None else first, now, r, k, copies)
if burst:
    for i in range(burst):
        send(i % n_clients, req())
    sent = burst
else:
    for i in range(n_clients):
        send(i, req())
    sent = n_clients
left = {i: n_requests - 1 for i in range(n_clients)}
last_progress = time.monotonic()
while pending and time.monotonic() - last_progress < give_up:
    rclpy.spin_once(node, timeout_sec=0.01)
    if resend:
        now = time.monotonic()
        # As PlanClient: each resend of a request waits twice as long as the one before.
        # The copies sent before stay pending (as PlanClient): whichever answer comes first counts.
        latest = {id(v[5]): f for f, v in pending.items()}
        for fut in [f for f, v in pending.items() if latest[id(v[5])] is f and not any(c.done() for c in v[5])
                    and now - v[2] > resend * 2 ** v[4]]:
            i, first, _, r, k, copies = pending[fut]
            send(i, r, first, k + 1, copies)
            resends += 1
    for fut in [f for f in pending if f.done()]:
        if fut not in pending:
            continue  # another copy of its request was answered in this pass
        i, t0, _, _, _, copies = pending.pop(fut)
        for c in copies:
            if c is not fut and c in pending:
                pending.pop(c)
                clients[i].remove_pending_request(c)
        lat.append(time.monotonic() - t0)
        errors += fut.result().error_code != 0
        server.append(fut.result().planning_time)
        last_progress = time.monotonic()
        if not burst and left[i] > 0:
            left[i] -= 1
            send(i, req())
            sent += 1
lost = len({id(v[5]) for v in pending.values()}) + (0 if burst else sum(left.values()))
print(json.dumps({"sent": sent, "answered": len(lat), "lost": lost, "errors": errors, "latency": lat,
                  "server": server, "resends": resends}), flush=True)
node.destroy_node()
rclpy.try_shutdown()
"""


def free_pairs(world: str, n: int, seed: int) -> list[list[list[float]]]:
    import numpy as np

    from mntf_common.core.world import load_world
    from mntf_planner.core.clearance import ClearanceMap

    grid = load_world(world).grid
    cmap = ClearanceMap(grid, 0.30)
    cells = np.argwhere(cmap.fits(0.35))
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        a, g = cells[rng.integers(len(cells), size=2)]
        out.append([[float(v) for v in grid.cell_to_world(*a)], [float(v) for v in grid.cell_to_world(*g)]])
    return out


def run_scenario(
    name: str, pairs: list, processes: int, give_up: float, env: dict, planner_pid: int, client_qos: str, resend: float
) -> dict:
    burst = int(name[5:]) if name.startswith("burst") else 0
    if burst:
        n_clients, n_requests, procs = min(100, burst), 0, 1
    else:
        n_clients, n_requests = (int(v) for v in name.split("x"))
        procs = max(1, min(processes, n_clients))
    per = [n_clients // procs + (1 if i < n_clients % procs else 0) for i in range(procs)]
    children = []
    for i, k in enumerate(per):
        p = subprocess.Popen(
            [
                sys.executable,
                "-c",
                CLIENT,
                str(k),
                str(n_requests),
                str(give_up),
                str(burst),
                str(i),
                client_qos,
                str(resend),
            ],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
        )
        assert p.stdin is not None
        p.stdin.write(json.dumps(pairs) + "\n")
        p.stdin.flush()
        children.append(p)
    for p in children:
        assert p.stdout is not None
        if p.stdout.readline().strip() != "ready":
            raise RuntimeError("a client process did not become ready")
    rss0 = memory_mb("VmRSS", planner_pid)
    t0 = time.monotonic()
    for p in children:
        assert p.stdin is not None
        p.stdin.write("go\n")
        p.stdin.flush()
    results = []
    for p in children:
        assert p.stdout is not None
        results.append(json.loads(p.stdout.readline()))
        p.wait(timeout=60)
    wall = time.monotonic() - t0
    lat = sorted(x for r in results for x in r["latency"])
    srv = sorted(x for r in results for x in r["server"])

    def q(f: float, xs: list[float] = lat) -> float:
        return 1000.0 * xs[min(len(xs) - 1, int(f * len(xs)))] if xs else float("nan")

    total = burst or n_clients * n_requests
    return {
        "scenario": name,
        "clients": n_clients,
        "processes": procs,
        "requests": total,
        "answered": sum(r["answered"] for r in results),
        "lost": sum(r["lost"] for r in results),
        "errors": sum(r["errors"] for r in results),
        "resends": sum(r["resends"] for r in results),
        "p50_ms": round(q(0.50), 1),
        "p99_ms": round(q(0.99), 1),
        "max_ms": round(1000.0 * lat[-1], 1) if lat else float("nan"),
        # PlanPath's planning_time: the planner's own time per request, without DDS and queueing.
        "planning_p50_ms": round(q(0.50, srv), 2),
        "planning_p99_ms": round(q(0.99, srv), 2),
        "wall_s": round(wall, 2),
        "rss_before_mb": round(rss0, 1),
        "rss_after_mb": round(memory_mb("VmRSS", planner_pid), 1),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--world", default="", help="map_server world (default: a generated 8-room building)")
    ap.add_argument(
        "--bundle", default="", help="serve this bundle (mntf bundle) instead of planning on the bare world"
    )
    ap.add_argument("--scenarios", nargs="+", default=["1x20", "16x20", "100x10", "burst2000"])
    ap.add_argument("--processes", type=int, default=10, help="client processes per scenario (at most its clients)")
    ap.add_argument("--give-up", type=float, default=20.0, help="[s] without any answer: the rest is lost")
    ap.add_argument("--param", action="append", default=[], help="planner.KEY:=VALUE for the planner")
    ap.add_argument(
        "--client-qos",
        choices=("default", "mntf"),
        default="default",
        help="clients' QoS: rclpy's default for services (depth 10) or mntf_common.qos.SERVICE",
    )
    ap.add_argument(
        "--resend",
        type=float,
        default=0.0,
        help="[s] send a request again that stayed unanswered this long, as PlanClient does (0: never, "
        "to count what the server drops); resends are reported",
    )
    ap.add_argument("--out", default="", help="write the rows as JSON here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="mntf_load_") as tmp_dir:
        return _run(args, Path(tmp_dir))


def _run(args: argparse.Namespace, tmp: Path) -> int:
    """The benchmark, with its generated world and the nodes' logs under ``tmp``."""
    from mntf_bringup.launcher import Launch, LaunchOptions, parse_assignments

    world = args.world
    if args.bundle and not world:
        world = str(Path(args.bundle) / "map.yaml")
    if not world:
        world = str(tmp / "w" / "w.yaml")
        subprocess.run(["mntf", "world", "generate", "--rooms", "8", "--seed", "0", "--out", world], check=True)
    pairs = free_pairs(world, 200, 0)
    domain = random.Random(os.getpid()).randint(1, 101)
    opts = LaunchOptions(
        nodes=("planner",) if args.bundle else ("known_map",),
        world=world,
        bundle=args.bundle,
        domain_id=domain,
        log_dir=str(tmp / "logs"),
        echo=False,
        overrides=parse_assignments(args.param, "--param"),
    )
    rows = []
    with Launch(opts) as launch:
        env = dict(launch.env)
        os.environ.update(env)
        pid = launch.supervisor.pid("planner")
        # Wait until the planner answers (its map arrived). Resent every 5 s: right after
        # discovery Fast DDS can drop the response to a client not yet matched (PlanClient's
        # reason to resend); the probe is not what is measured.
        probe = subprocess.run(
            [sys.executable, "-c", CLIENT, "1", "1", "30", "0", "999", "mntf", "5"],
            input=json.dumps(pairs) + "\ngo\n",
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
        )
        if '"answered": 1' not in probe.stdout:
            print(f"planner did not answer a first request: {probe.stdout[-500:]} {probe.stderr[-2000:]}")
            log = tmp / "logs" / "planner.log"  # removed with ``tmp``: its tail is shown here
            print(log.read_text(errors="replace")[-3000:] if log.exists() else "(no planner log)")
            return 1
        print(f"world {world}; planner pid {pid}; ROS_DOMAIN_ID={domain} (LOCALHOST)")
        print(
            "scenario   clients procs requests answered lost  p50[ms]  p99[ms]  max[ms]  wall[s]  "
            "planning p50/p99[ms]  rss MB"
        )
        for name in args.scenarios:
            r = run_scenario(name, pairs, args.processes, args.give_up, env, pid, args.client_qos, args.resend)
            launch.supervisor.check()
            rows.append(r)
            print(
                f"{r['scenario']:10s} {r['clients']:7d} {r['processes']:5d} {r['requests']:8d} {r['answered']:8d} "
                f"{r['lost']:4d} {r['p50_ms']:8.1f} {r['p99_ms']:8.1f} {r['max_ms']:8.1f} {r['wall_s']:8.2f}  "
                f"{r['planning_p50_ms']:9.2f}/{r['planning_p99_ms']:<9.2f}  resends {r['resends']:<3d} "
                f"{r['rss_before_mb']:.0f} -> {r['rss_after_mb']:.0f}",
                flush=True,
            )
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))
    return 0 if all(r["lost"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
