"""``mntf demo``: the main job on the bundled default world (or any map_server world).

Grows with the stack. Now: starts the map publisher and the planner as separate node
processes (logs to OUT/logs), plans a set of random example routes through the plan service,
checks each returned path with the stack's clearance rule, and writes OUT/report.md,
OUT/metrics.json and OUT/paths.png.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from mntf_bringup import paths
from mntf_bringup.errors import NodeDied
from mntf_bringup.launcher import Launch, LaunchOptions
from mntf_common.core.world import load_world


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "demo",
        help="run the stack on the default world and write a report",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--world", default="", help="map_server world YAML (default: the bundled world)")
    p.add_argument("--out", default="mntf_demo", help="output folder for the report, logs and metrics")
    p.add_argument("--pairs", type=int, default=20, help="example routes to plan")
    p.add_argument("--seed", type=int, default=0, help="seed of the example routes")
    p.add_argument("--robot-radius", type=float, default=0.30, help="[m] robot disc radius")
    p.add_argument("--time-budget", type=float, default=900.0, help="[s] give up after this long")
    p.add_argument("--keep-running", action="store_true", help="keep serving plans after the report (Ctrl-C stops)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: one picked for this run)")
    p.set_defaults(func=run)


def sample_pairs(
    world_yaml: str, n: int, seed: int, radius: float
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    from mntf_planner.core.clearance import ClearanceMap

    grid = load_world(world_yaml).grid
    cmap = ClearanceMap(grid, radius)
    cells = np.argwhere(cmap.safe)
    rng = np.random.default_rng(seed)
    pairs = []
    for _ in range(n):
        a, b = cells[rng.integers(len(cells), size=2)]
        xa, ya = grid.cell_to_world(a[0], a[1])
        xb, yb = grid.cell_to_world(b[0], b[1])
        pairs.append(((float(xa), float(ya)), (float(xb), float(yb))))
    return pairs


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    t_start = time.monotonic()
    world = args.world or str(paths.default_world())
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    opts = LaunchOptions(
        nodes=("known_map",),
        world=world,
        overrides={"planner": {"robot_radius": str(args.robot_radius)}},
        domain_id=args.domain_id,
        log_dir=str(out / "logs"),
        echo=False,
    )
    launch = Launch(opts)
    # This process is a ROS client of the stack: same confinement, same domain.
    os.environ.update({k: launch.env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    import rclpy

    from mntf_bringup.plan_client import PlanClient
    from mntf_common.conversions import path_from_msg
    from mntf_msgs.srv import PlanPath
    from mntf_planner.core.clearance import ClearanceMap, path_is_safe

    print(f"[mntf demo] world {world}; ROS_DOMAIN_ID={launch.domain_id}; logs in {out / 'logs'}", flush=True)
    results = []
    with launch:
        rclpy.init()
        node = rclpy.create_node("mntf_demo")
        try:
            client = PlanClient(node, "/mntf/plan_path")
            deadline = t_start + args.time_budget
            while not client.wait(1.0):
                launch.supervisor.check()
                if time.monotonic() > deadline:
                    print("[mntf demo] the planner never came up", file=sys.stderr)
                    return 1
            grid = load_world(world).grid
            cmap = ClearanceMap(grid, args.robot_radius)
            pairs = sample_pairs(world, args.pairs, args.seed, args.robot_radius)
            # The planner may still be waiting for the latched map: retry until it has one.
            while True:
                r = client.plan(*pairs[0])
                if r.error_code != PlanPath.Response.INVALID_PLANNER or time.monotonic() > deadline:
                    break
                time.sleep(0.2)
            for start, goal in tqdm(pairs, desc="planning example routes", unit="route"):
                launch.supervisor.check()
                t0 = time.perf_counter()
                r = client.plan(start, goal)
                rtt = time.perf_counter() - t0
                pts = path_from_msg(r.path)
                ok = r.error_code == 0 and path_is_safe(cmap, pts)
                results.append(
                    {
                        "start": start,
                        "goal": goal,
                        "error_code": int(r.error_code),
                        "error_msg": r.error_msg,
                        "valid": bool(ok),
                        "planning_time_s": float(r.planning_time),
                        "round_trip_s": rtt,
                        "length_m": float(r.path_length),
                        "planner": r.planner,
                        "path": pts.tolist(),
                    }
                )
            if args.keep_running:
                print(
                    f"[mntf demo] serving /mntf/plan_path on ROS_DOMAIN_ID={launch.domain_id}; Ctrl-C stops", flush=True
                )
                with contextlib.suppress(KeyboardInterrupt):
                    launch.supervisor.wait()
        except NodeDied as exc:
            print(f"[mntf demo] {exc}; see {out / 'logs'}", file=sys.stderr)
            return 1
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
    write_report(out, world, results, time.monotonic() - t_start)
    ok = sum(r["valid"] for r in results)
    print(f"[mntf demo] {ok}/{len(results)} routes planned and valid; report in {out / 'report.md'}", flush=True)
    return 0 if results and ok == len(results) else 1


def write_report(out: Path, world: str, results: list[dict], wall_s: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = load_world(world).grid
    valid = [r for r in results if r["valid"]]
    times = np.array([r["planning_time_s"] for r in valid]) if valid else np.zeros(0)
    metrics = {
        "world": world,
        "pairs": len(results),
        "success_rate": len(valid) / max(len(results), 1),
        "planning_time_median_s": float(np.median(times)) if len(times) else None,
        "planning_time_mean_s": float(times.mean()) if len(times) else None,
        "length_mean_m": float(np.mean([r["length_m"] for r in valid])) if valid else None,
        "wall_s": wall_s,
        "routes": [{k: v for k, v in r.items() if k != "path"} for r in results],
    }
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    fig, ax = plt.subplots(figsize=(10, 10 * grid.rows / max(grid.cols, 1) + 1))
    img = np.where(grid.data < 0, 0.75, np.where(grid.data >= 50, 0.0, 1.0))
    ext = (grid.origin_x, grid.origin_x + grid.width_m, grid.origin_y, grid.origin_y + grid.height_m)
    ax.imshow(img, cmap="gray", origin="lower", extent=ext, vmin=0, vmax=1)
    for i, r in enumerate(results[:10]):
        p = np.asarray(r["path"])
        if len(p):
            ax.plot(p[:, 0], p[:, 1], lw=1.5, label=f"route {i}: {r['length_m']:.1f} m")
            ax.plot(*p[0], "go", ms=4)
            ax.plot(*p[-1], "rs", ms=4)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Planned example routes (green: start, red: goal)")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "paths.png", dpi=110)
    plt.close(fig)
    lines = [
        "# mntf demo report",
        "",
        f"World: `{world}`  ",
        f"Wall time: {wall_s:.1f} s",
        "",
        "| metric | value |",
        "| --- | --- |",
        f"| routes planned | {len(results)} |",
        f"| valid (clearance-checked) | {len(valid)} ({metrics['success_rate'] * 100:.1f} %) |",
    ]
    if len(times):
        lines.append(f"| planning time median / mean | {np.median(times) * 1e3:.1f} / {times.mean() * 1e3:.1f} ms |")
        lines.append(f"| path length mean | {metrics['length_mean_m']:.2f} m |")
    lines += ["", "![example routes](paths.png)", ""]
    (out / "report.md").write_text("\n".join(lines))
