"""``mntf explore``: the paper's online loop (Table I) in a simulated building, end to end.

Starts the simulator in WORLD, the occupancy mapper, room segmenter, trainer, planner,
explorer and a bag recorder as separate node processes (node logs in OUT/logs), follows the
exploration on one status line until the explorer finishes, lets the trainer finish the
confirmed rooms, saves the map bundle through the planner's ``save_map`` service, stops the
stack, and evaluates:

The metrics and the baseline are mntf_eval's (``mntf_eval.core.exploration``, ``table1``); this
command only runs the stack and collects what it reports:

- coverage of the reachable free area (ground-truth free cells connected to the start,
  compared cell by cell with the final map; the simulator's odometry frame is the world's),
- collisions the simulator reported, distance travelled, mapping time (simulated and wall),
  FT (the networks' training time per incoming map frame while exploring), MT (simulated time
  until exploration finished and every network converged),
- planning success on ``--pairs`` random free start-goal pairs of the explored map with the
  saved bundle (as in Table I): any valid answer, and "neural" (no segment fell back to FMM),
- the offline non-modular comparison (TDM-style): one network for the whole explored map,
  trained on the final map for as long as all modular networks together, rolled out on the
  same pairs.

``--system antfields`` runs the online non-modular baseline instead: the room segmenter makes
one room of all free space (``single_room``), so one network learns the whole growing map
online and drives the same explorer (views, neural-only plans, backtracking).

Writes OUT/metrics.json, OUT/report.md, OUT/bundle/ and the MCAP bag OUT/bag/.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mntf_bringup.commands.argtypes import SubParsers, non_negative, non_negative_int, positive, positive_int
from mntf_bringup.commands.progress import StatusLine
from mntf_bringup.errors import NodeDied
from mntf_bringup.launcher import Launch, LaunchOptions, parse_assignments

RECORDED = (
    "/odom",
    "/sim/ground_truth",
    "/sim/status",
    "/map",
    "/cmd_vel",
    "/tf",
    "/tf_static",
    "/clock",
    "/mntf/rooms",
    "/mntf/nav_graph",
    "/mntf/subnetwork_status",
    "/mntf/exploration_status",
    "/mntf/plan",
    "/diagnostics",  # the nodes' cost per map update (benchmarks/update_costs.py)
)


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser(
        "explore",
        help="explore a simulated world with the whole stack and evaluate (Table I)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("world", help="map_server world YAML")
    add_explore_arguments(p)
    p.set_defaults(func=run)


def with_user_params(overrides: dict[str, dict[str, str]], params: list[str]) -> dict[str, dict[str, str]]:
    """The command's overrides with the user's ``--param NODE.NAME:=VALUE`` on top (theirs win;
    a malformed one is a UsageError, exit code 2)."""
    merged = {node: dict(values) for node, values in overrides.items()}
    for node, values in parse_assignments(params, "--param").items():
        merged.setdefault(node, {}).update(values)
    return merged


def add_explore_arguments(p: argparse.ArgumentParser, out_default: str | None = None) -> None:
    if out_default is None:
        p.add_argument("--out", required=True, help="output folder")
    else:
        p.add_argument("--out", default=out_default, help="output folder")
    p.add_argument("--pairs", type=positive_int, default=200, help="evaluation start-goal pairs")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the evaluation pairs and the training")
    p.add_argument(
        "--rtf", type=non_negative, default=2.0, help="simulated seconds per wall second (0: as fast as possible)"
    )
    p.add_argument("--azimuth-step", type=positive, default=1.0, help="[deg] LiDAR azimuth step (the sensor: 0.18)")
    p.add_argument("--time-limit", type=positive, default=1800.0, help="[s wall] stop exploring after this long")
    p.add_argument(
        "--train-budget", type=float, default=20.0, help="[s] training per subnetwork once its rooms are confirmed"
    )
    p.add_argument(
        "--train-wait", type=float, default=600.0, help="[s wall] wait at most this long for training after exploring"
    )
    p.add_argument(
        "--single-budget", type=float, default=0.0, help="[s] single-network training (0: as long as all modular nets)"
    )
    p.add_argument("--max-vx", type=positive, default=0.5, help="[m/s] explorer speed limit")
    p.add_argument("--record-lidar", action="store_true", help="also record /lidar_points in the bag (large)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: one picked for this run)")
    p.add_argument(
        "--system",
        choices=("modular", "antfields"),
        default="modular",
        help="modular: one network per subnetwork (mNTFields); antfields: one network over the whole map, online",
    )
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NODE.NAME:=VALUE",
        help="parameter override for one node of the run, after the command's own (e.g. explorer.rank_views:=length)",
    )


@dataclass
class Monitor:
    """What the command watches over DDS while the stack runs."""

    status: Any = None
    nets: Any = None
    sim: Any = None
    rooms: Any = None
    last_map: Any = None
    map_frames: int = 0
    timeline: list[dict[str, float]] = field(default_factory=list)
    trajectory: list[tuple[float, float, float]] = field(default_factory=list)
    net_history: dict[int, float] = field(default_factory=dict)


def _line(m: Monitor, t0: float) -> str:
    s, n = m.status, m.nets
    cov = f"{100 * s.coverage:5.1f} %" if s is not None and s.coverage >= 0 else "  -  "
    rooms = f"{s.rooms_confirmed}/{s.rooms_found}" if s is not None else "-"
    trained = training = 0
    loss = math.nan
    if n is not None:
        trained = sum(1 for x in n.subnetworks if x.state == 2)
        active = [x for x in n.subnetworks if x.state == 1]
        training = len(active)
        if active:
            loss = float(np.mean([x.loss for x in active]))
    state = {0: "idle", 1: "exploring", 2: "backtracking", 3: "paused", 4: "finished", 5: "failed"}.get(
        s.state if s is not None else 0, "?"
    )
    sim_t = s.elapsed if s is not None else 0.0
    dist = s.distance_travelled if s is not None else 0.0
    col = m.sim.collision_count if m.sim is not None else 0
    return (
        f"[{state:<12}] coverage {cov} | rooms confirmed {rooms} | nets trained {trained}, training {training}"
        f" (loss {loss:.3g}) | {dist:6.1f} m | collisions {col} | sim {sim_t:6.0f} s | wall {time.monotonic() - t0:5.0f} s"
    )


def run_exploration(args: argparse.Namespace, world_yaml: str) -> dict[str, Any]:
    """Explore, save the bundle, evaluate; returns the metrics (also written to OUT)."""
    from mntf_common.core.world import load_world
    from mntf_eval.core.exploration import coverage, reachable_free, start_pose
    from mntf_eval.core.table1 import evaluate_bundle, single_network_budget
    from mntf_sim.core.heights import load_heights

    t_start = time.monotonic()
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    world = load_world(world_yaml)
    truth = world.grid
    start = start_pose(truth, load_heights(truth, world.yaml_path, 2.5))
    reach = reachable_free(truth, start)
    reach_area = float(reach.sum()) * truth.resolution**2
    bag = out / "bag"
    if bag.exists():
        # An earlier run's bag is kept, never deleted: the recorder refuses an existing output.
        from mntf_common.core.files import move_aside

        aside = move_aside(bag, "earlier")
        print(f"[mntf explore] {bag} existed: kept as {aside}", flush=True)
    topics = list(RECORDED) + (["/lidar_points"] if args.record_lidar else [])
    overrides = {
        "simulator": {
            "use_sim_time": "false",
            "publish_clock": "true",
            "real_time_factor": str(args.rtf),
            "azimuth_step_deg": str(args.azimuth_step),
            "odom_origin_at_start": "false",
            # Stop the body quickly when commands stop coming (a starved controller).
            "cmd_timeout": "0.3",
            "start_x": str(start[0]),
            "start_y": str(start[1]),
        },
        "recorder": {"output": str(bag), "topics": "[" + ",".join(f"'{t}'" for t in topics) + "]"},
        "trainer": {"time_budget": str(args.train_budget), "seed": str(args.seed)},
        "explorer": {"reference_free_area": str(reach_area), "max_vx": str(args.max_vx)},
        "room_segmenter": {"single_room": "true" if args.system == "antfields" else "false"},
    }
    overrides = with_user_params(overrides, args.param)
    opts = LaunchOptions(
        nodes=("explore",),
        world=world_yaml,
        out=str(out / "models"),
        use_sim_time=True,
        overrides=overrides,
        domain_id=args.domain_id,
        log_dir=str(out / "logs"),
        echo=False,
    )
    launch = Launch(opts)
    os.environ.update({k: launch.env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    import rclpy
    from nav_msgs.msg import OccupancyGrid
    from rclpy.utilities import try_shutdown

    from mntf_common.conversions import grid_from_msg
    from mntf_common.qos import LATCHED, RELIABLE, SERVICE
    from mntf_msgs.msg import ExplorationStatus, RoomArray, SimStatus, SubnetworkStatusArray
    from mntf_msgs.srv import SaveMap

    status_line = StatusLine(quiet=args.quiet)
    say = status_line.show
    print(
        f"[mntf explore] {Path(world_yaml).name}: ROS_DOMAIN_ID={launch.domain_id}, node logs in {out / 'logs'}",
        flush=True,
    )
    m = Monitor()
    finished = converged = False
    explore_wall = explore_sim = explore_train = converged_sim = converged_wall = 0.0
    explore_frames = 0
    with launch:
        rclpy.init()
        node = rclpy.create_node("mntf_explore")
        try:

            def on_status(msg: ExplorationStatus) -> None:
                m.status = msg
                trained = sum(1 for x in m.nets.subnetworks if x.state == 2) if m.nets is not None else 0
                m.timeline.append(
                    {
                        "sim_s": msg.elapsed,
                        "wall_s": time.monotonic() - t_start,
                        "coverage": msg.coverage,
                        "rooms_found": msg.rooms_found,
                        "rooms_confirmed": msg.rooms_confirmed,
                        "nets_trained": trained,
                        "distance_m": msg.distance_travelled,
                        "collisions": int(m.sim.collision_count) if m.sim is not None else 0,
                    }
                )

            def on_sim(msg: SimStatus) -> None:
                # The status (one per LiDAR sweep) carries the true pose: the 50 Hz ground-truth
                # odometry would wake this process five times as often for the same trajectory.
                m.sim = msg
                t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                if not m.trajectory or t - m.trajectory[-1][0] >= 0.5:
                    m.trajectory.append((t, msg.ground_truth.position.x, msg.ground_truth.position.y))

            def on_map(msg: OccupancyGrid) -> None:
                m.last_map = msg
                m.map_frames += 1

            def on_nets(msg: SubnetworkStatusArray) -> None:
                m.nets = msg

            node.create_subscription(ExplorationStatus, "/mntf/exploration_status", on_status, RELIABLE)
            node.create_subscription(SubnetworkStatusArray, "/mntf/subnetwork_status", on_nets, RELIABLE)
            node.create_subscription(SimStatus, "/sim/status", on_sim, RELIABLE)
            node.create_subscription(RoomArray, "/mntf/rooms", lambda s: setattr(m, "rooms", s), LATCHED)
            node.create_subscription(OccupancyGrid, "/map", on_map, LATCHED)
            last_say = [0.0]

            def spin_until(end: float, done: Callable[[], bool]) -> bool:
                """Spin, watch the processes and refresh the status line until ``done()`` or ``end``."""
                while time.monotonic() < end:
                    rclpy.spin_once(node, timeout_sec=0.05)
                    launch.supervisor.check()
                    if time.monotonic() - last_say[0] > 0.5:
                        say(_line(m, t_start))
                        last_say[0] = time.monotonic()
                    if done():
                        return True
                return False

            ended = (ExplorationStatus.STATE_FINISHED, ExplorationStatus.STATE_FAILED)
            spin_until(t_start + args.time_limit, lambda: m.status is not None and m.status.state in ended)
            finished = m.status is not None and m.status.state == ExplorationStatus.STATE_FINISHED
            explore_wall = time.monotonic() - t_start
            explore_sim = float(m.status.elapsed) if m.status is not None else 0.0
            # FT counts the training done while exploring, over the map frames that came in.
            explore_train = float(sum(x.train_time for x in m.nets.subnetworks)) if m.nets is not None else 0.0
            explore_frames = m.map_frames
            # Let the trainer finish the confirmed rooms' networks (trained or failed: 2, 3).
            converged = spin_until(
                time.monotonic() + args.train_wait,
                lambda: (
                    m.nets is not None
                    and bool(m.nets.subnetworks)
                    and all(x.state in (2, 3) for x in m.nets.subnetworks)
                ),
            )
            # MT: until exploration finished and every network converged (the explorer's clock).
            converged_sim = float(m.status.elapsed) if m.status is not None else 0.0
            converged_wall = time.monotonic() - t_start
            # The planner rebuilds its roadmap from the trainer's status within its period.
            spin_until(time.monotonic() + 4.0, lambda: False)
            saver = node.create_client(SaveMap, "/mntf/save_map", qos_profile=SERVICE)
            saver.wait_for_service(timeout_sec=20.0)
            req = SaveMap.Request()
            req.bundle_path = str(out / "bundle")
            fut = saver.call_async(req)
            t_save = time.monotonic()
            while not fut.done() and time.monotonic() - t_save < 120.0:
                rclpy.spin_once(node, timeout_sec=0.1)
                say(f"[saving the bundle] {time.monotonic() - t_save:4.0f} s (at most 120 s)")
            saved = fut.result() if fut.done() else None
            status_line.end()
            if saved is None or not saved.success:
                raise RuntimeError(f"save_map failed: {saved.error_msg if saved else 'no answer'}")
        except NodeDied as exc:
            print(f"\n[mntf explore] {exc}; see {out / 'logs'}", file=sys.stderr)
            raise
        finally:
            node.destroy_node()
            try_shutdown()
    mapped = grid_from_msg(m.last_map) if m.last_map is not None else None
    nets = list(m.nets.subnetworks) if m.nets is not None else []
    total_train = float(sum(x.train_time for x in nets))
    metrics: dict[str, Any] = {
        "world": Path(world_yaml).stem,
        "finished": finished,
        "exploration_message": m.status.message if m.status is not None else "",
        "coverage": coverage(truth, reach, mapped) if mapped is not None else 0.0,
        "reachable_free_area_m2": reach_area,
        "collisions": int(m.sim.collision_count) if m.sim is not None else -1,
        "distance_m": float(m.status.distance_travelled) if m.status is not None else 0.0,
        "view_choices": int(m.status.view_choices) if m.status is not None else 0,
        "view_choices_time_not_length": int(m.status.view_choices_time_not_length) if m.status is not None else 0,
        "neural_only_plans": int(m.status.neural_only_plans) if m.status is not None else 0,
        "neural_failures": int(m.status.neural_failures) if m.status is not None else 0,
        "backtracks": int(m.status.backtracks) if m.status is not None else 0,
        "views_given_up": int(m.status.views_given_up) if m.status is not None else 0,
        "views_to_grid": int(m.status.views_to_grid) if m.status is not None else 0,
        "mapping_time_s": explore_sim,
        "mapping_wall_s": explore_wall,
        "system": args.system,
        "map_frames": m.map_frames,
        "map_frames_exploring": explore_frames,
        "train_time_exploring_s": explore_train,
        "ft_s": explore_train / max(explore_frames, 1),
        "converged": converged,
        # MT needs both: a run stopped by --time-limit has no MT, however soon its networks
        # converged after the stop.
        "mt_s": converged_sim if converged and finished else None,
        "mt_wall_s": converged_wall if converged and finished else None,
        "frame_train_s_mean": total_train / max(m.map_frames, 1),
        "train_time_total_s": total_train,
        "rooms_found": len(m.rooms.rooms) if m.rooms is not None else 0,
        "rooms_confirmed": sum(1 for r in m.rooms.rooms if r.confirmed) if m.rooms is not None else 0,
        "subnetworks": len(nets),
        "subnetworks_trained": sum(1 for x in nets if x.state == 2),
        "rtf": args.rtf,
        "azimuth_step_deg": args.azimuth_step,
        "seed": args.seed,
    }
    single = args.system == "modular"
    # The bundle's own planning success first (seconds), then the comparison network (minutes).
    status_line.show(f"[evaluating] the bundle on {args.pairs} start-goal pairs", force=True)
    status_line.end()
    budget = single_network_budget(total_train, args.single_budget)
    with status_line.phase("[evaluating] single-network comparison, training", budget if single else 0.0) as update:
        metrics.update(
            evaluate_bundle(
                out / "bundle",
                args.pairs,
                args.seed,
                total_train,
                args.single_budget,
                single=single,
                progress=lambda _phase, done, _total: update(done),
            )
        )
    metrics["wall_s"] = time.monotonic() - t_start
    (out / "timeline.json").write_text(json.dumps({"timeline": m.timeline, "trajectory": m.trajectory}))
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


def write_report(out: Path, metrics: dict[str, Any]) -> None:
    from mntf_eval.core.table1 import report_markdown

    (out / "report.md").write_text(report_markdown(metrics))


def run(args: argparse.Namespace) -> int:
    metrics = run_exploration(args, args.world)
    write_report(Path(args.out), metrics)
    print((Path(args.out) / "report.md").read_text())
    return 0 if metrics["finished"] else 1
