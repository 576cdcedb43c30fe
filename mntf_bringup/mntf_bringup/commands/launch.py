"""``mntf launch``: start stack nodes as separate processes with their YAML."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mntf_bringup.commands.argtypes import SubParsers, non_negative
from mntf_bringup.core.ros_env import DISCOVERY_RANGES
from mntf_bringup.errors import NodeDied
from mntf_bringup.launcher import Launch, LaunchOptions, parse_assignments, parse_remaps


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser(
        "launch",
        help="start stack nodes as separate processes",
        description="Start nodes (or presets) of config/stack.yaml, each in its own process with "
        "its YAML; stream their logs with a node prefix; stop all on Ctrl-C or when one dies "
        "(exit 1, naming it). DDS stays on loopback unless --discovery-range says otherwise.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("nodes", nargs="+", metavar="NODE", help="node or preset names from stack.yaml")
    add_launch_arguments(p)
    p.add_argument(
        "--duration", type=non_negative, default=0.0, help="stop after this many seconds (0: run until Ctrl-C)"
    )
    p.set_defaults(func=run)


def add_launch_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", default="", help="map_server world YAML (simulator, map_publisher)")
    p.add_argument("--bundle", default="", help="map bundle directory for the planner")
    p.add_argument("--ns", default="", help="namespace pushed in front of every node")
    p.add_argument("--param", action="append", default=[], metavar="NODE.NAME:=VALUE", help="parameter override")
    p.add_argument(
        "--params-file",
        action="append",
        default=[],
        metavar="FILE",
        help="ROS parameter file given to every node after its own config/<node>.yaml (sections "
        "'/**/<node>:' reach a node in any namespace; repeatable)",
    )
    p.add_argument("--remap", action="append", default=[], metavar="NODE:FROM:=TO", help="topic or service remap")
    p.add_argument("--use-sim-time", action="store_true", help="every node follows /clock")
    p.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else one picked for this run)",
    )
    p.add_argument(
        "--discovery-range", default="LOCALHOST", choices=DISCOVERY_RANGES, help="ROS_AUTOMATIC_DISCOVERY_RANGE"
    )
    p.add_argument("--log-dir", default="", help="also write each node's output to LOG_DIR/NODE.log")
    p.add_argument("--quiet", action="store_true", help="do not echo node output on the console")
    p.add_argument("--stack", default="", help="stack definition YAML (default: the installed one)")


def options_from_args(args: argparse.Namespace, nodes: tuple[str, ...]) -> LaunchOptions:
    return LaunchOptions(
        nodes=nodes,
        world=args.world,
        bundle=args.bundle,
        namespace=args.ns,
        use_sim_time=args.use_sim_time,
        overrides=parse_assignments(args.param, "parameter"),
        params_files=tuple(str(Path(f).resolve()) for f in args.params_file),
        remaps=parse_remaps(args.remap),
        domain_id=args.domain_id,
        discovery_range=args.discovery_range,
        log_dir=args.log_dir,
        echo=not args.quiet,
        stack_file=args.stack,
    )


def run(args: argparse.Namespace) -> int:
    opts = options_from_args(args, tuple(args.nodes))
    launch = Launch(opts)
    names = ", ".join(launch_.name for launch_ in launch.launches)
    print(
        f"[mntf launch] starting {names} with ROS_DOMAIN_ID={launch.domain_id} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={launch.env['ROS_AUTOMATIC_DISCOVERY_RANGE']}",
        flush=True,
    )
    until = time.monotonic() + args.duration if args.duration > 0 else None
    code = 0
    with launch:
        try:
            launch.supervisor.wait(until=until)
        except NodeDied as exc:
            print(f"[mntf launch] {exc}; stopping the others", file=sys.stderr, flush=True)
            code = 1
        except KeyboardInterrupt:
            print("[mntf launch] Ctrl-C: stopping all nodes", flush=True)
    print("[mntf launch] all nodes stopped", flush=True)
    return code
