"""``mntf fields-bench``: train every subnetwork of a known world and score its raw rollouts.

For each subnetwork of the segmented world (full map known): training wall time on this
machine, then on ``--pairs`` random start-goal pairs inside it (cells where the robot fits):
success (the two halves meet within the step cap and the polyline, densified, passes the
stack's clearance check), path length over the FMM geodesic through the same domain with the
robot radius (scikit-fmm, 0.05 m), and the predicted travel time against FMM's under the same
speed field. ``--ablation`` repeats it with Eikonal only, + TD, + normals, + causality.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from mntf_bringup.commands.argtypes import non_negative, non_negative_int, positive, positive_int
from mntf_common.core.robot import ROBOT_RADIUS


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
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


def evaluate(grid, mask, cfg, time_budget, pairs, seed, entries, cm, transform):  # type: ignore[no-untyped-def]
    """Train one subnetwork and score it; ``cm`` and ``transform`` are per map, shared by all."""
    import skfmm

    from mntf_fields.core.domain import build_domain
    from mntf_fields.core.rollout import rollout
    from mntf_fields.core.training import new_state, train
    from mntf_planner.core.clearance import path_is_safe, polyline_length
    from mntf_planner.core.fmm import geodesic_field

    dom = build_domain(grid, mask, cfg.speed, entries, transform=transform)
    state = new_state(cfg)
    t0 = time.perf_counter()
    train(state, dom, cfg, time_budget=time_budget)
    train_s = time.perf_counter() - t0
    cells = np.argwhere(cm.safe & mask)
    rng = np.random.default_rng(seed)
    idx = rng.integers(len(cells), size=(pairs, 2))
    a = np.column_stack(grid.cell_to_world(cells[idx[:, 0], 0], cells[idx[:, 0], 1]))
    b = np.column_stack(grid.cell_to_world(cells[idx[:, 1], 0], cells[idx[:, 1], 1]))
    t1 = time.perf_counter()
    ro = rollout(state.model, dom, a, b, cfg.rollout)
    rollout_s = time.perf_counter() - t1
    allowed = cm.safe & mask
    speed = (
        np.clip(cm.edt - 0.5 * grid.resolution - cfg.speed.robot_radius, cfg.speed.d_min, cfg.speed.d_max)
        / cfg.speed.d_max
    )
    ok, ratios, terr, failures = 0, [], [], {"no_meet": 0, "collision": 0}
    for i in range(pairs):
        path = ro.paths[i].copy()
        path[0], path[-1] = a[i], b[i]
        safe = path_is_safe(cm, path)
        if not ro.met[i]:
            failures["no_meet"] += 1
        elif not safe:
            failures["collision"] += 1
        if not (ro.met[i] and safe):
            continue
        ok += 1
        gr, gc = (int(v) for v in grid.world_to_cell(b[i, 0], b[i, 1]))
        sr, sc = (int(v) for v in grid.world_to_cell(a[i, 0], a[i, 1]))
        try:
            geo = geodesic_field(cm, (gr, gc), mask).distance[sr, sc]
        except Exception:  # noqa: BLE001 - goal not reachable in the domain: skip the ratio
            continue
        if np.isfinite(geo) and geo > 0.3:
            ratios.append(polyline_length(path) / geo)
            phi = np.ones(allowed.shape)
            phi[gr, gc] = -1
            tt = np.ma.filled(
                skfmm.travel_time(np.ma.MaskedArray(phi, mask=~allowed), speed, dx=grid.resolution), np.inf
            )
            if np.isfinite(tt[sr, sc]) and tt[sr, sc] > 0:
                terr.append(abs(ro.times[i] - tt[sr, sc]) / tt[sr, sc])
    return {
        "train_s": train_s,
        "iterations": state.iterations,
        "final_loss": state.loss,
        "rollbacks": state.rollbacks,
        "success_rate": ok / pairs,
        "failures": failures,
        "length_ratio_median": float(np.median(ratios)) if ratios else None,
        "time_error_median": float(np.median(terr)) if terr else None,
        "rollout_ms_per_query": rollout_s / pairs * 1e3,
        "area_m2": float(mask.sum()) * grid.resolution**2,
    }


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from mntf_common.core.world import load_world
    from mntf_fields.core.config import FieldConfig, LossConfig, SpeedConfig, TrainConfig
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
    variants = {"full": base}
    if args.ablation:
        variants = {
            "eikonal": replace(base, loss=LossConfig(use_td=False, use_normal=False, causality=0.0)),
            "+td": replace(base, loss=LossConfig(use_normal=False, causality=0.0)),
            "+normal": replace(base, loss=LossConfig(causality=0.0)),
            "full": base,
        }
    from mntf_fields.core.domain import obstacle_transform
    from mntf_planner.core.clearance import ClearanceMap

    # Per map, not per subnetwork: one EDT for the domains, one clearance map for scoring.
    transform = obstacle_transform(grid)
    cm = ClearanceMap(grid, args.robot_radius)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict]] = {k: [] for k in variants}
    for nid in tqdm(order, desc=f"{world.name}: subnetworks", unit="net"):
        mask = np.isin(rg.segmentation.labels, nets[nid])
        entries = np.array([[d.x, d.y] for d in rg.doors if set(d.rooms) & set(nets[nid])]).reshape(-1, 2)
        for name, cfg in variants.items():
            try:
                r = evaluate(grid, mask, cfg, args.time_budget, args.pairs, args.seed + nid, entries, cm, transform)
            except Exception as exc:  # noqa: BLE001 - report the subnetwork, keep benchmarking
                r = {"error": f"{type(exc).__name__}: {exc}"}
            r.update(subnetwork=nid, rooms=nets[nid])
            results[name].append(r)

    def summary(rows: list[dict]) -> dict:
        good = [r for r in rows if "error" not in r]
        med = lambda k: float(np.median([r[k] for r in good if r.get(k) is not None])) if good else None  # noqa: E731
        pairs = sum(args.pairs for _ in good)
        succ = sum(r["success_rate"] * args.pairs for r in good)
        return {
            "subnetworks": len(rows),
            "errors": len(rows) - len(good),
            "train_s_median": med("train_s"),
            "success_rate": succ / pairs if pairs else None,
            "length_ratio_median": med("length_ratio_median"),
            "time_error_median": med("time_error_median"),
            "rollout_ms_per_query_median": med("rollout_ms_per_query"),
        }

    doc = {
        "world": world.name,
        "pairs": args.pairs,
        "seed": args.seed,
        "config": base.to_dict(),
        "subnetworks": results["full"],
        "summary": summary(results["full"]),
    }
    if args.ablation:
        doc["ablation"] = {k: summary(v) for k, v in results.items()}
    (out / "results.json").write_text(json.dumps(doc, indent=2))
    s = doc["summary"]
    print(
        f"{world.name}: {s['subnetworks']} subnetworks, train {s['train_s_median']:.1f} s median, "
        f"success {100 * (s['success_rate'] or 0):.1f} %, length ratio {s['length_ratio_median']}, "
        f"time error {s['time_error_median']}"
    )
    return 0
