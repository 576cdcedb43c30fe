"""``mntf bench``: the paper's Table II on a map_server world.

Plans ``--pairs`` random start-goal pairs with this planner, FMM, A*, RRTConnect and LazyPRM
(:mod:`mntf_eval.core.table2`: every path checked by the same validator) and writes
``OUT/results.json``, ``OUT/results.md`` and ``OUT/paths.png``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from mntf_bringup.commands.argtypes import SubParsers, non_negative, non_negative_int, positive, positive_int
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_eval.core.table2 import PLANNERS


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser(
        "bench",
        help="Table II: this planner against FMM, A*, RRTConnect and LazyPRM",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("world", help="map_server world YAML")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--bundle", default="", help="map bundle of this world (default: build one into OUT/bundle)")
    p.add_argument("--pairs", type=positive_int, default=200, help="start-goal pairs")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the pairs (and of a bundle built here)")
    p.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS, help="planners to run")
    p.add_argument(
        "--robot-radius", type=non_negative, default=ROBOT_RADIUS, help="[m] used by every planner and the checker"
    )
    p.add_argument("--min-distance", type=non_negative, default=1.0, help="[m] least straight-line start-goal distance")
    p.add_argument("--ompl-timeout", type=positive, default=10.0, help="[s] per OMPL query; over it counts as failure")
    p.add_argument(
        "--time-budget", type=positive, default=20.0, help="[s] training per subnetwork, if a bundle is built"
    )
    p.add_argument(
        "--jobs", type=positive_int, default=min(2, os.cpu_count() or 1), help="parallel training, if building"
    )
    p.add_argument("--examples", type=non_negative_int, default=4, help="pairs drawn in paths.png")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mntf_common.core.world import load_world
    from mntf_eval.core.table2 import Table2Options, markdown, run_table2
    from mntf_eval.figures import paths_figure

    opts = Table2Options(
        pairs=args.pairs,
        seed=args.seed,
        planners=tuple(args.planners),
        robot_radius=args.robot_radius,
        min_distance=args.min_distance,
        ompl_timeout=args.ompl_timeout,
        time_budget=args.time_budget,
        jobs=args.jobs,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = run_table2(args.world, out, opts, bundle=args.bundle)
    (out / "results.json").write_text(json.dumps(res.doc, indent=1, default=float))
    (out / "results.md").write_text(markdown(res.doc, res.planners))
    grid = load_world(args.world).grid
    paths_figure(out / "paths.png", grid, res.pairs, res.paths, res.planners, args.examples, args.seed)
    print((out / "results.md").read_text())
    return 0
