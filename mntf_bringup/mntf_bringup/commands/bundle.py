"""``mntf bundle``: build a map bundle offline from a known map_server world.

Segments the world into rooms, trains one network per subnetwork (``--jobs`` in parallel on
this machine, or ``--executor ray`` as one Ray task each, on a Ray cluster with ``--address``),
precomputes the graph's segments and writes the bundle (temporary directory, then renamed;
:func:`mntf_planner.offline.build_bundle`). The planner serves it with
``mntf launch planner --bundle BUNDLE``.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from mntf_bringup.commands.argtypes import SubParsers, non_negative, non_negative_int, positive_int
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_fields.core.config import TrainConfig


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser(
        "bundle",
        help="build a map bundle (rooms + trained networks) from a known world",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("world", help="map_server world YAML")
    p.add_argument("--out", required=True, help="bundle directory to write (replaced if it exists)")
    p.add_argument(
        "--time-budget",
        type=float,
        default=20.0,
        help="[s] training time per subnetwork, times its area scale (TrainConfig.scale)",
    )
    p.add_argument("--iterations", type=positive_int, default=3000, help="training steps per subnetwork at most")
    p.add_argument(
        "--converge-validations",
        type=non_negative_int,
        default=TrainConfig.converge_validations,
        help="a subnetwork stops training after this many validations in a row without a failed rollout "
        "(0: always the whole budget)",
    )
    p.add_argument("--robot-radius", type=non_negative, default=ROBOT_RADIUS, help="[m]")
    p.add_argument("--seed", type=non_negative_int, default=0)
    p.add_argument(
        "--jobs", type=positive_int, default=min(2, os.cpu_count() or 1), help="subnetworks trained in parallel"
    )
    p.add_argument("--device", default="cpu", help="cpu or cuda (with ray: each task asks the cluster for a GPU)")
    p.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help="local: --jobs processes here; ray: one Ray task per subnetwork",
    )
    p.add_argument(
        "--address",
        default=None,
        help="with --executor ray: the Ray cluster to use (ray://HOST:10001 or HOST:6379); default: a private "
        "instance on this machine with --jobs CPUs, bound to loopback",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mntf_bringup.errors import UsageError
    from mntf_planner.offline import build_bundle

    if args.address and args.executor != "ray":
        raise UsageError("--address names a Ray cluster: it needs --executor ray")

    rep = build_bundle(
        args.world,
        args.out,
        time_budget=args.time_budget,
        iterations=args.iterations,
        robot_radius=args.robot_radius,
        seed=args.seed,
        jobs=args.jobs,
        device=args.device,
        progress=not args.quiet,
        executor=args.executor,
        address=args.address,
        converge_validations=args.converge_validations,
    )
    med = float(np.median(list(rep.train_s.values()))) if rep.train_s else 0.0
    print(
        f"bundle {rep.path}: {rep.rooms} rooms, {rep.subnetworks} subnetworks trained "
        f"({med:.1f} s median), {len(rep.failed)} failed, {rep.wall_s:.0f} s in all"
    )
    for nid, why in sorted(rep.failed.items()):
        print(f"  subnetwork {nid} failed: {why}")
    return 0
