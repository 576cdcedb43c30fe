#!/usr/bin/env python3
"""Room segmentation against ground truth, and segmentation + graph timing.

For each world with a ``NAME_rooms.png`` (full map given; the pieces of a cut corridor scored as
the one room they are): precision and recall by best-overlap
matching (ipa_room_segmentation's benchmark: each predicted room's largest overlap with one
ground-truth room over its area, averaged, and vice versa), rooms under 1 m^2 ignored, and
predicted rooms lying mostly where the ground truth labels no room left out of precision (F1
all: counted, with precision 0); F1 per world and the mean; the number of predicted rooms that join two ground-truth rooms (a predicted
room with at least 20 % of its area, and 1 m^2, in a second ground-truth room); and the wall
time of one segmentation + doorways + graph + subnetworks, with grid (FMM) and Euclidean edge
estimates (median of 5 runs).

    python benchmarks/segmentation.py [WORLD.yaml ...] [--out results.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from mntf_common.core.world import labels_path_for, load_labels, load_world
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions

DEFAULT = ["ipa_Freiburg52_scan", "ipa_lab_c_scan", "ipa_office_d", "kth_50052751"]


def score(pred: np.ndarray, gt: np.ndarray, cell_area: float, min_area: float = 1.0) -> dict[str, float]:
    """Best-overlap precision, recall and F1. Predicted rooms with less than half their area in
    any ground-truth room lie where the ground truth labels nothing (free space left
    unlabelled, e.g. KTH plans' outdoor and service areas): ``f1`` leaves them out, as the
    ground truth cannot judge them, and ``f1_all`` counts them (precision 0 for them)."""
    amin = min_area / cell_area
    prec, prec_all, rec, merged, unjudged = [], [], [], 0, 0
    for p in np.unique(pred[pred > 0]):
        m = pred == p
        a = int(m.sum())
        if a < amin:
            continue
        v, c = np.unique(gt[m], return_counts=True)
        c = np.sort(c[v > 0])[::-1]
        best = (c[0] if len(c) else 0) / a
        prec_all.append(best)
        if c.sum() < 0.5 * a:
            unjudged += 1
            continue
        prec.append(best)
        if len(c) > 1 and c[1] >= max(0.2 * a, amin):
            merged += 1
    for g in np.unique(gt[gt > 0]):
        m = gt == g
        a = int(m.sum())
        if a < amin:
            continue
        v, c = np.unique(pred[m], return_counts=True)
        c = c[v > 0]
        rec.append((c.max() if len(c) else 0) / a)
    p, pa, r = float(np.mean(prec)), float(np.mean(prec_all)), float(np.mean(rec))
    return {
        "precision": p,
        "recall": r,
        "f1": 2 * p * r / (p + r),
        "f1_all": 2 * pa * r / (pa + r),
        "predicted": len(prec_all),
        "unjudged": unjudged,
        "ground_truth": len(rec),
        "merged_rooms": merged,
    }


def timing(grid, estimate: str, repeats: int = 5) -> float:  # type: ignore[no-untyped-def]
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        RoomGraphBuilder(SegmentationOptions(), GraphOptions(estimate=estimate)).update(grid)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("worlds", nargs="*", help="map_server worlds with NAME_rooms.png")
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    worlds = args.worlds or [
        str(Path(__file__).resolve().parents[2] / "shared" / "worlds" / f"{n}.yaml") for n in DEFAULT
    ]
    rows = []
    for w in worlds:
        world = load_world(w)
        gt = load_labels(labels_path_for(w), world.grid.data.shape)
        rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(world.grid)
        s = score(rg.segmentation.whole_room_labels(), gt, world.grid.resolution**2)
        s.update(
            world=world.name,
            free_m2=float((world.grid.data == 0).sum()) * world.grid.resolution**2,
            doorways=len(rg.doors),
            subnetworks=len(set(rg.subnetworks.values())),
            time_grid_s=timing(world.grid, "grid"),
            time_euclidean_s=timing(world.grid, "euclidean"),
        )
        rows.append(s)
    print(
        f"{'world':22s} {'m^2':>6s} {'P':>6s} {'R':>6s} {'F1':>6s} {'F1 all':>6s} {'pred':>5s} {'unjud':>5s} {'gt':>4s} {'merged':>6s} {'doors':>5s} {'nets':>5s} {'t grid':>7s} {'t eucl':>7s}"
    )
    for r in rows:
        print(
            f"{r['world']:22s} {r['free_m2']:6.0f} {r['precision']:6.3f} {r['recall']:6.3f} {r['f1']:6.3f} {r['f1_all']:6.3f} {r['predicted']:5d} {r['unjudged']:5d} "
            f"{r['ground_truth']:4d} {r['merged_rooms']:6d} {r['doorways']:5d} {r['subnetworks']:5d} {r['time_grid_s']:7.3f} {r['time_euclidean_s']:7.3f}"
        )
    print(f"mean F1 {np.mean([r['f1'] for r in rows]):.3f}")
    if args.out:
        Path(args.out).write_text(
            json.dumps({"worlds": rows, "mean_f1": float(np.mean([r["f1"] for r in rows]))}, indent=2)
        )


if __name__ == "__main__":
    main()
