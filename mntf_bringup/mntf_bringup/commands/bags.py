"""``mntf sim``, ``mntf record`` and ``mntf replay``: the simulator and MCAP bags."""

from __future__ import annotations

import argparse
import sys
import time

from mntf_bringup.commands.argtypes import SubParsers, non_negative, positive
from mntf_bringup.commands.launch import add_launch_arguments, options_from_args
from mntf_bringup.launcher import Launch


def _yaml_list(items: list[str]) -> str:
    return "[" + ",".join(f"'{i}'" for i in items) + "]" if items else "['']"


def add_parser(sub: SubParsers) -> None:
    fmt = argparse.ArgumentDefaultsHelpFormatter
    s = sub.add_parser(
        "sim",
        help="start the simulated B1 + PandarXT-16 on a world",
        formatter_class=fmt,
        description="Start the simulator node (a separate process) on a map_server world, default the "
        "bundled one. It publishes /lidar_points, /odom, /tf, /sim/ground_truth, /sim/status and follows /cmd_vel.",
    )
    s.add_argument("sim_world", nargs="?", default="", metavar="WORLD", help="map_server world YAML")
    s.add_argument(
        "--rtf", type=non_negative, default=1.0, help="real-time factor (0: as fast as possible; sets --clock)"
    )
    s.add_argument("--clock", action="store_true", help="publish /clock (other nodes need use_sim_time)")
    s.add_argument("--azimuth-step", type=positive, default=0.18, help="[deg] LiDAR azimuth step")
    s.add_argument("--duration", type=non_negative, default=0.0, help="stop after this many wall seconds (0: Ctrl-C)")
    add_launch_arguments(s)
    s.set_defaults(func=run_sim)

    r = sub.add_parser(
        "record",
        help="record topics to a rosbag2 MCAP bag",
        formatter_class=fmt,
        description="Record topics into OUT/ (a rosbag2 directory: metadata.yaml + MCAP with message "
        "definitions and QoS). The bag is written as OUT.recording/ and renamed when recording stops; "
        "a killed recorder leaves OUT.recording/ readable up to its last flushed chunk.",
    )
    r.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record")
    r.add_argument("--all", action="store_true", help="record every topic")
    r.add_argument("--out", required=True, help="bag directory to create")
    r.add_argument("--duration", type=non_negative, default=0.0, help="stop after this many seconds (0: Ctrl-C)")
    r.add_argument("--flush-period", type=positive, default=1.0, help="[s] flush the open chunk this often")
    r.add_argument("--compress", action="store_true", help="zstd-compress the MCAP chunks")
    add_launch_arguments(r)
    r.set_defaults(func=run_record)

    p = sub.add_parser(
        "replay",
        help="play a bag with its original timing",
        formatter_class=fmt,
        description="Publish a bag's topics (rosbag2 directory from ros2 bag record or mntf record, "
        "a .mcap file, or an unfinished OUT.recording/) with the original timing and /clock.",
    )
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--rate", type=positive, default=1.0, help="playback speed factor")
    p.add_argument("--loop", action="store_true", help="start over at the end (Ctrl-C stops)")
    p.add_argument("--start-offset", type=non_negative, default=0.0, help="[s] skip the bag's beginning")
    p.add_argument("--topic-remap", action="append", default=[], metavar="FROM:=TO", help="publish FROM on TO")
    p.add_argument("--topics", nargs="*", default=[], help="only these topics")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.add_argument(
        "--info",
        action="store_true",
        help="print the bag's files, size, duration, counts and QoS (like ros2 bag info) and exit",
    )
    add_launch_arguments(p)
    p.set_defaults(func=run_replay)


def _run(args: argparse.Namespace, node: str, overrides: dict[str, str], duration: float, finishes: bool) -> int:
    opts = options_from_args(args, (node,))
    merged = {k: dict(v) for k, v in opts.overrides.items()}
    merged.setdefault(node, {}).update(overrides)
    from dataclasses import replace

    launch = Launch(replace(opts, overrides=merged))
    print(
        f"[mntf {args.command}] ROS_DOMAIN_ID={launch.domain_id} ROS_AUTOMATIC_DISCOVERY_RANGE="
        f"{launch.env['ROS_AUTOMATIC_DISCOVERY_RANGE']}",
        flush=True,
    )
    until = time.monotonic() + duration if duration > 0 else None
    with launch:
        try:
            while until is None or time.monotonic() < until:
                dead = launch.supervisor.poll_dead()
                if dead:
                    name, rc = dead[0]
                    if finishes and rc == 0:
                        return 0
                    print(f"[mntf {args.command}] node '{name}' exited with code {rc}", file=sys.stderr)
                    return 1
                time.sleep(0.1)
        except KeyboardInterrupt:
            pass
    return 0


def run_sim(args: argparse.Namespace) -> int:
    args.world = args.sim_world or args.world
    clock = args.clock or args.rtf != 1.0
    overrides = {
        "real_time_factor": str(args.rtf),
        "publish_clock": str(clock).lower(),
        "azimuth_step_deg": str(args.azimuth_step),
    }
    return _run(args, "simulator", overrides, args.duration, finishes=False)


def run_record(args: argparse.Namespace) -> int:
    if not args.topics and not args.all:
        print("mntf record: error: name topics or pass --all", file=sys.stderr)
        return 2
    overrides = {
        "output": args.out,
        "topics": _yaml_list(args.topics),
        "all_topics": str(args.all).lower(),
        "flush_period": str(args.flush_period),
        "compress": str(args.compress).lower(),
    }
    return _run(args, "recorder", overrides, args.duration, finishes=True)


def run_replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    if args.info:
        from mntf_sim.core.bag import BagReader, format_info

        # A BagError reaches the command's error handler: one line naming the bag, exit code 1.
        with BagReader(args.bag) as reader:
            if reader.recovered:
                print(
                    f"{args.bag}: unfinished or cut recording ({reader.recovery_reason}); "
                    "read up to its last complete chunk"
                )
            print(format_info(reader.info()))
        return 0
    bag = str(Path(args.bag).resolve())
    overrides = {
        "bag": bag,
        "rate": str(args.rate),
        "loop": str(args.loop).lower(),
        "start_offset": str(args.start_offset),
        "remap": _yaml_list(args.topic_remap),
        "topics": _yaml_list(args.topics),
        "publish_clock": str(not args.no_clock).lower(),
    }
    return _run(args, "player", overrides, 0.0, finishes=True)
