"""``mntf demo``: the main job in one command, on the bundled default world (or any world).

1. Explores the world with the whole stack as separate node processes (``mntf explore``'s
   code: simulator, mapping, rooms, trainer, planner, explorer, recorder), showing one live
   status line (coverage, rooms confirmed, networks training with their loss, time); node logs
   go to OUT/logs.
2. Starts the planner on the saved bundle and plans example routes through its PlanPath
   service (every path checked with the stack's clearance rule), beside FMM on the same pairs.
3. Writes OUT/report.md and OUT/report.html with the figures (rooms and graph, travel-time
   contours, routes, exploration over time), OUT/metrics.json, OUT/bundle and OUT/bag.

``--keep-running`` leaves the planner serving the bundle afterwards (Ctrl-C stops it).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from mntf_bringup import paths
from mntf_bringup.commands.argtypes import SubParsers, non_negative_int
from mntf_bringup.commands.explore import add_explore_arguments, run_exploration
from mntf_bringup.errors import NodeDied
from mntf_bringup.launcher import Launch, LaunchOptions


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser(
        "demo",
        help="explore, learn and plan on the default world and write a visual report",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--world", default="", help="map_server world YAML (default: the bundled world)")
    p.add_argument("--routes", type=non_negative_int, default=6, help="example routes planned through the service")
    p.add_argument("--keep-running", action="store_true", help="keep serving plans after the report (Ctrl-C stops)")
    add_explore_arguments(p, out_default="mntf_demo")
    # The explore command's training budget per subnetwork: with half of it the demo's largest
    # rooms stopped short of converging (78 % of random pairs planned by the networks alone,
    # 97 % with it). The wait leaves that training room on 2 cores within the 10 minutes.
    p.set_defaults(func=run, pairs=100, train_budget=20.0, time_limit=720.0, train_wait=360.0, single_budget=60.0)


def _routes(args: argparse.Namespace, out: Path, bundle: Path, domain_id: int | None) -> list[dict[str, Any]]:
    from mntf_eval.core.pairs import sample_pairs
    from mntf_planner.core.bundle import load_bundle
    from mntf_planner.core.clearance import ClearanceMap, path_is_safe
    from mntf_planner.core.fmm import plan_fmm

    b = load_bundle(bundle)
    cmap = ClearanceMap(b.grid, 0.30)
    pairs = sample_pairs(cmap, args.routes, args.seed + 1, 3.0)
    opts = LaunchOptions(
        nodes=("planner",), bundle=str(bundle), domain_id=domain_id, log_dir=str(out / "logs" / "serve"), echo=False
    )
    launch = Launch(opts)
    os.environ.update({k: launch.env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    import rclpy
    from rclpy.utilities import ok, try_shutdown

    from mntf_client import PlanClient
    from mntf_common.conversions import path_from_msg

    routes: list[dict[str, Any]] = []
    with launch:
        if not ok():
            rclpy.init()
        node = rclpy.create_node("mntf_demo")
        try:
            client = PlanClient(node, "/mntf/plan_path")
            end = time.monotonic() + 120
            while not client.wait(1.0):
                launch.supervisor.check()
                if time.monotonic() > end:
                    raise RuntimeError("the planner serving the bundle never came up")
            for a, g in pairs:
                t0 = time.perf_counter()
                r = client.plan(tuple(a), tuple(g))
                rtt = time.perf_counter() - t0
                pts = path_from_msg(r.path)
                t1 = time.perf_counter()
                try:
                    f = plan_fmm(cmap, tuple(a), tuple(g))
                    fmm_path, fmm_len = f.points.tolist(), f.length
                except Exception:  # noqa: BLE001 - FMM is only the comparison
                    fmm_path, fmm_len = None, None
                fmm_t = time.perf_counter() - t1
                routes.append(
                    {
                        "start": a.tolist(),
                        "goal": g.tolist(),
                        "error_code": int(r.error_code),
                        "valid": bool(r.error_code == 0 and path_is_safe(cmap, pts)),
                        "planner": r.planner,
                        "fallback_segments": list(r.fallback_segments),
                        "mntf_time_s": float(r.planning_time),
                        "round_trip_s": rtt,
                        "mntf_length_m": float(r.path_length),
                        "mntf_path": pts.tolist() if len(pts) else None,
                        "fmm_time_s": fmm_t,
                        "fmm_length_m": fmm_len,
                        "fmm_path": fmm_path,
                    }
                )
            if args.keep_running:
                print(
                    f"[mntf demo] serving /mntf/plan_path on ROS_DOMAIN_ID={launch.domain_id}; Ctrl-C stops", flush=True
                )
                with contextlib.suppress(KeyboardInterrupt):
                    launch.supervisor.wait()
        finally:
            node.destroy_node()
            try_shutdown()
    return routes


def run(args: argparse.Namespace) -> int:
    from mntf_eval import figures as report
    from mntf_planner.core.bundle import load_bundle
    from mntf_planner.core.models import planner_from_bundle
    from mntf_planner.core.planner import PlannerOptions

    t_start = time.monotonic()
    world = args.world or str(paths.default_world())
    out = Path(args.out).resolve()
    try:
        metrics = run_exploration(args, world)
        routes = _routes(args, out, out / "bundle", args.domain_id)
    except NodeDied as exc:
        print(f"[mntf demo] {exc}; see {out / 'logs'}", file=sys.stderr)
        return 1
    bundle = load_bundle(out / "bundle")
    planner, _ = planner_from_bundle(out / "bundle", PlannerOptions())
    tl = json.loads((out / "timeline.json").read_text())
    report.rooms_figure(out / "rooms.png", bundle)
    n_fields = report.fields_figure(out / "fields.png", bundle, planner)
    report.routes_figure(out / "routes.png", bundle.grid, routes)
    report.exploration_figure(out / "exploration.png", bundle.grid, tl["timeline"], tl["trajectory"])
    valid = [r for r in routes if r["valid"]]
    metrics.update(
        {
            "routes": [{k: v for k, v in r.items() if not k.endswith("_path")} for r in routes],
            "routes_valid": len(valid),
            "route_time_median_s": float(np.median([r["mntf_time_s"] for r in valid])) if valid else None,
            "fmm_time_median_s": float(np.median([r["fmm_time_s"] for r in routes])) if routes else None,
            "wall_s": time.monotonic() - t_start,
        }
    )
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    md = _markdown(metrics, world, n_fields)
    (out / "report.md").write_text(md)
    (out / "report.html").write_text(report.markdown_to_html(md, "mntf demo report"))
    print(
        f"\n[mntf demo] coverage {100 * metrics['coverage']:.1f} %, {metrics['collisions']} collisions, "
        f"{metrics['rooms_confirmed']} rooms confirmed, planning success {100 * metrics['success_rate']:.1f} % "
        f"(single network {100 * metrics['single_network']['success_rate']:.1f} %), {len(valid)}/{len(routes)} "
        f"example routes valid; {metrics['wall_s']:.0f} s; report in {out / 'report.md'}",
        flush=True,
    )
    return 0 if metrics["finished"] and routes and len(valid) == len(routes) else 1


def _markdown(m: dict[str, Any], world: str, n_fields: int) -> str:
    s = m["single_network"]
    rt = m.get("route_time_median_s")
    ft = m.get("fmm_time_median_s")
    lines = [
        "# mntf demo report",
        "",
        f"World `{Path(world).name}`; the whole run took {m['wall_s']:.0f} s on {os.cpu_count()} CPU cores.",
        "",
        "## Headline",
        "",
        "| | value |",
        "| --- | --- |",
        f"| exploration finished | {m['finished']} |",
        f"| coverage of the reachable free area | {100 * m['coverage']:.1f} % of {m['reachable_free_area_m2']:.0f} m² |",
        f"| collisions (simulator) | {m['collisions']} |",
        f"| distance travelled | {m['distance_m']:.1f} m |",
        f"| mapping time (MT) | {m['mapping_time_s']:.0f} s simulated, {m['mapping_wall_s']:.0f} s wall |",
        f"| rooms found / confirmed | {m['rooms_found']} / {m['rooms_confirmed']} |",
        f"| subnetworks / trained | {m['subnetworks']} / {m['subnetworks_trained']} |",
        f"| training time per map frame (FT) | {m['frame_train_s_mean']:.2f} s |",
        f"| planning success on {m['pairs']} random pairs (any valid answer) | {100 * m['success_rate']:.1f} % |",
        f"| ... neural only, no segment fell back | {100 * m['neural_success_rate']:.1f} % |",
        f"| single network for the whole map (same pairs, raw rollouts) | {100 * s['success_rate']:.1f} % |",
        f"| example routes valid | {m['routes_valid']} / {len(m['routes'])} |",
        f"| median planning time, service / whole-map FMM | {_ms(rt)} / {_ms(ft)} |",
        "",
        "## Rooms, entry points and the navigation graph",
        "",
        "Rooms coloured with their subnetwork; red dots are entry points; edge labels are travel times.",
        "",
        "![rooms](rooms.png)",
        "",
        "## Travel-time fields",
        "",
        f"Contour lines of the arrival time predicted by {n_fields} subnetworks, each from one of its entry points (star).",
        "",
        "![fields](fields.png)",
        "",
        "## Example routes",
        "",
        "| # | mNTFields length | time | planner | FMM length | FMM time |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for i, r in enumerate(m["routes"]):
        fl = "-" if r["fmm_length_m"] is None else f"{r['fmm_length_m']:.2f} m"
        lines.append(
            f"| {i} | {r['mntf_length_m']:.2f} m | {1e3 * r['mntf_time_s']:.1f} ms | {r['planner']} | {fl} | {1e3 * r['fmm_time_s']:.1f} ms |"
        )
    lines += [
        "",
        "![routes](routes.png)",
        "",
        "## Exploration over time",
        "",
        "![exploration](exploration.png)",
        "",
        "Files: `metrics.json` (every number), `bundle/` (serve it with `mntf launch planner --bundle bundle`), "
        "`bag/` (MCAP of the run), `logs/` (one log per node).",
        "",
    ]
    return "\n".join(lines)


def _ms(v: float | None) -> str:
    return "-" if v is None else f"{1e3 * v:.1f} ms"
