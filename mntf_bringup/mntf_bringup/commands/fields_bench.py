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
from mntf_fields.core.config import TrainConfig


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser(
        "fields-bench",
        help="train and score the neural time fields of a world",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("world", nargs="?", help="map_server world YAML (not with --bundle)")
    p.add_argument(
        "--bundle",
        help="score this bundle's trained networks on its own map and rooms instead of training (what a "
        "planner serving it starts from); the training times are the manifest's",
    )
    p.add_argument("--out", required=True, help="output folder (results.json)")
    p.add_argument("--pairs", type=positive_int, default=200, help="evaluation pairs per subnetwork")
    p.add_argument(
        "--reference-pairs",
        type=non_negative_int,
        default=None,
        help="length and time error against FMM on the first N pairs only (default: all; two fast marches per pair)",
    )
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of training and pairs")
    p.add_argument("--iterations", type=positive_int, default=3000, help="optimiser steps per subnetwork at most")
    p.add_argument(
        "--time-budget",
        type=positive,
        default=20.0,
        help="[s] training time per subnetwork, times its area scale (as mntf bundle trains)",
    )
    p.add_argument(
        "--converge-validations",
        type=non_negative_int,
        default=TrainConfig.converge_validations,
        help="stop a subnetwork after this many validations in a row without a failed rollout (0: whole budget)",
    )
    p.add_argument("--max-subnetworks", type=non_negative_int, default=0, help="score only the first N (0: all)")
    p.add_argument("--robot-radius", type=non_negative, default=ROBOT_RADIUS, help="[m]")
    p.add_argument("--ablation", action="store_true", help="also train the loss ablations")
    p.add_argument("--device", default="cpu", help="cpu or cuda")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mntf_bringup.errors import UsageError

    if bool(args.world) == bool(args.bundle):
        raise UsageError("give a world YAML or --bundle B, not both")
    if args.bundle:
        return score_bundle(args)
    from tqdm import tqdm

    from mntf_common.core.world import load_world
    from mntf_eval.core.fields import ablations, evaluate_subnetwork, summarise
    from mntf_fields.core.config import FieldConfig, SpeedConfig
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
        train=TrainConfig(
            time_budget=args.time_budget,
            iterations=args.iterations,
            device=args.device,
            converge_validations=args.converge_validations,
        ),
    )
    variants = ablations(base) if args.ablation else {"full": base}
    from mntf_fields.core.domain import obstacle_transform
    from mntf_planner.core.clearance import ClearanceMap

    # Per map, not per subnetwork: one EDT for the domains, one clearance map for scoring.
    transform = obstacle_transform(grid)
    cm = ClearanceMap(grid, args.robot_radius)
    results: dict[str, list[dict[str, Any]]] = {k: [] for k in variants}
    for nid in tqdm(order, desc=f"{world.name}: subnetworks", unit="net"):
        mask = np.isin(rg.segmentation.labels, nets[nid])
        entries = np.array([[d.x, d.y] for d in rg.doors if set(d.rooms) & set(nets[nid])]).reshape(-1, 2)
        for name, cfg in variants.items():
            try:
                r = evaluate_subnetwork(
                    grid, mask, cfg, None, args.pairs, args.seed + nid, entries, cm, transform, args.reference_pairs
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
    return _report(doc, Path(args.out))


def score_bundle(args: argparse.Namespace) -> int:
    """``--bundle``: every network of the bundle scored as it was written, no training."""
    from dataclasses import replace

    from tqdm import tqdm

    from mntf_eval.core.fields import score_subnetwork, summarise
    from mntf_fields.core.checkpoint import load_checkpoint
    from mntf_fields.core.domain import build_domain, obstacle_transform
    from mntf_planner.core.bundle import load_bundle
    from mntf_planner.core.clearance import ClearanceMap

    content = load_bundle(args.bundle)
    grid = content.grid
    radius = float(content.info.get("robot_radius", args.robot_radius))
    cm = ClearanceMap(grid, radius)
    transform = obstacle_transform(grid)
    train_s = {int(k): float(v) for k, v in dict(content.info.get("train_s", {})).items()}
    order = sorted(content.checkpoints)
    if args.max_subnetworks:
        order = order[: args.max_subnetworks]
    rows: list[dict[str, Any]] = []
    for nid in tqdm(order, desc=f"{Path(args.bundle).name}: subnetworks", unit="net"):
        rooms = sorted(r for r, n in content.room_subnet.items() if n == nid)
        try:
            model, cfg, extra = load_checkpoint(content.checkpoints[nid])
            mask = np.isin(content.labels, rooms)
            entries = np.array([[d.x, d.y] for d in content.doors if set(d.rooms) & set(rooms)]).reshape(-1, 2)
            dom = build_domain(grid, mask, cfg.speed, entries, transform=transform)
            # The normalisation the network was trained in, whatever this map's box gives.
            cx, cy = (float(v) for v in extra["centre"])
            dom = replace(dom, centre=(cx, cy), extent=float(extra["extent"]))
            r = {
                "train_s": train_s.get(nid),
                "iterations": extra.get("iterations"),
                **score_subnetwork(model, dom, cfg, args.pairs, args.seed + nid, cm, args.reference_pairs),
            }
        except Exception as exc:  # noqa: BLE001 - report the subnetwork, keep scoring
            r = {"error": f"{type(exc).__name__}: {exc}"}
        r.update(subnetwork=nid, rooms=rooms)
        rows.append(r)
    doc = {
        "bundle": str(args.bundle),
        "world": str(content.info.get("world", "")),
        "pairs": args.pairs,
        "seed": args.seed,
        "config": content.info.get("field_config"),
        "subnetworks": rows,
        "summary": summarise(rows, args.pairs),
    }
    return _report(doc, Path(args.out))


def _report(doc: dict[str, Any], out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(doc, indent=2))
    s = doc["summary"]
    print(
        f"{doc['world']}: {s['subnetworks']} subnetworks, train {s['train_s_median']:.1f} s median "
        f"({s['train_s_total']:.0f} s in all), "
        f"success {100 * (s['success_rate'] or 0):.1f} %, length ratio {s['length_ratio_median']}, "
        f"time error {s['time_error_median']}"
    )
    return 0
