"""``mntf fields-bench``: train every subnetwork of a known world and score its raw rollouts.

For each subnetwork of the segmented world (full map known): training wall time on this
machine, then rollout success, path length over the FMM geodesic and travel-time error on
``--pairs`` random start-goal pairs inside it (:mod:`mntf_eval.core.fields`). ``--ablation``
repeats it with Eikonal only, + TD, + normals, + causality.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from mntf_bringup.commands.argtypes import SubParsers, non_negative, non_negative_int, positive, positive_int
from mntf_common.core.robot import ROBOT_RADIUS


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser(
        "fields-bench",
        help="train and score the neural time fields of a world",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("world", help="map_server world YAML")
    p.add_argument("--out", required=True, help="output folder (results.json)")
    p.add_argument("--pairs", type=positive_int, default=200, help="evaluation pairs per subnetwork")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of training and pairs")
    p.add_argument("--iterations", type=positive_int, default=3000, help="optimiser steps per subnetwork at most")
    p.add_argument("--time-budget", type=positive, default=20.0, help="[s] training time per subnetwork")
    p.add_argument("--max-subnetworks", type=non_negative_int, default=0, help="score only the first N (0: all)")
    p.add_argument("--robot-radius", type=non_negative, default=ROBOT_RADIUS, help="[m]")
    p.add_argument("--ablation", action="store_true", help="also train the loss ablations")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mntf_common.core.world import load_world
    from mntf_eval.core.fields import ablations, evaluate_subnetwork, summarise
    from mntf_fields.core.config import FieldConfig, SpeedConfig, TrainConfig
    from mntf_mapping.core.graph import GraphOptions
    from mntf_mapping.core.pipeline import RoomGraphBuilder
    from mntf_mapping.core.rooms import SegmentationOptions

    world = load_world(args.world)
    grid = world.grid
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid)
    nets: dict[int, list[int]] = {}
    for rid, nid in rg.subnetworks.items():
        nets.setdefault(nid, []).append(rid)
    order = sorted(nets)
    if args.max_subnetworks:
        order = order[: args.max_subnetworks]
    base = FieldConfig(
        speed=SpeedConfig(robot_radius=args.robot_radius),
        seed=args.seed,
        train=TrainConfig(time_budget=args.time_budget, iterations=args.iterations, device=args.device),
    )
    variants = ablations(base) if args.ablation else {"full": base}
    from mntf_fields.core.domain import obstacle_transform
    from mntf_planner.core.clearance import ClearanceMap

    # Per map, not per subnetwork: one EDT for the domains, one clearance map for scoring.
    transform = obstacle_transform(grid)
    cm = ClearanceMap(grid, args.robot_radius)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict[str, Any]]] = {k: [] for k in variants}
    for nid in tqdm(order, desc=f"{world.name}: subnetworks", unit="net"):
        mask = np.isin(rg.segmentation.labels, nets[nid])
        entries = np.array([[d.x, d.y] for d in rg.doors if set(d.rooms) & set(nets[nid])]).reshape(-1, 2)
        for name, cfg in variants.items():
            try:
                r = evaluate_subnetwork(
                    grid, mask, cfg, args.time_budget, args.pairs, args.seed + nid, entries, cm, transform
                )
            except Exception as exc:  # noqa: BLE001 - report the subnetwork, keep benchmarking
                r = {"error": f"{type(exc).__name__}: {exc}"}
            r.update(subnetwork=nid, rooms=nets[nid])
            results[name].append(r)

    doc = {
        "world": world.name,
        "pairs": args.pairs,
        "seed": args.seed,
        "config": base.to_dict(),
        "subnetworks": results["full"],
        "summary": summarise(results["full"], args.pairs),
    }
    if args.ablation:
        doc["ablation"] = {k: summarise(v, args.pairs) for k, v in results.items()}
    (out / "results.json").write_text(json.dumps(doc, indent=2))
    s = doc["summary"]
    print(
        f"{world.name}: {s['subnetworks']} subnetworks, train {s['train_s_median']:.1f} s median, "
        f"success {100 * (s['success_rate'] or 0):.1f} %, length ratio {s['length_ratio_median']}, "
        f"time error {s['time_error_median']}"
    )
    return 0
