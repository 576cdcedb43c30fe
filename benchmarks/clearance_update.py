#!/usr/bin/env python3
"""What a clearance map costs per incoming map, built fresh or updated from the last one.

The explorer and the planner build a clearance map (EDT and safe cells, the one collision
rule) for every map the mapper publishes, twice a second. ``ClearanceMap.updated`` recomputes
the EDT only around the cells that changed since the last map when both are placed alike.
This replays consecutive ``/map`` messages of a run's bag (``mntf explore``'s OUT/bag), from
every ``--every``-th on, times both ways and checks that they give the same arrays; prints by
known free area the median times and how often the map's placement changed (then the update
is a fresh build).

    python benchmarks/clearance_update.py OUT/bag [--every 20] [--radius 0.40] [--bands 6]

Needs a sourced workspace (the bag reader and message types are the product's).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rclpy.serialization import deserialize_message

from mntf_common.conversions import grid_from_msg
from mntf_planner.core.clearance import ClearanceMap
from mntf_sim.core.bag import BagReader


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bag")
    ap.add_argument("--every", type=int, default=20, help="time the map after every N-th (and that one as the last)")
    ap.add_argument("--radius", type=float, default=0.40, help="[m] robot radius plus margin (the explorer's)")
    ap.add_argument("--bands", type=int, default=6, help="rows: equal bands of known free area")
    args = ap.parse_args()
    if args.every < 2:
        ap.error("--every must be at least 2 (a map and the one after it)")
    rows: list[tuple[float, float, float, bool]] = []  # (free m2, fresh s, updated s, placed alike)
    prev_grid = None
    with BagReader(args.bag) as reader:
        for i, m in enumerate(reader.messages(["/map"])):
            if i % args.every not in (0, 1):
                continue
            grid = grid_from_msg(deserialize_message(m.data, OccupancyGrid))
            if i % args.every == 0:
                prev_grid = grid
                continue
            if prev_grid is None:
                continue
            prev = ClearanceMap(prev_grid, args.radius)
            t0 = time.perf_counter()
            fresh = ClearanceMap(grid, args.radius)
            t1 = time.perf_counter()
            got = ClearanceMap.updated(prev, grid, args.radius)
            t2 = time.perf_counter()
            if not (np.array_equal(got.edt, fresh.edt) and np.array_equal(got.safe, fresh.safe)):
                raise SystemExit(f"map {i}: the updated clearance map differs from a fresh one")
            alike = prev_grid.data.shape == grid.data.shape and (prev_grid.origin_x, prev_grid.origin_y) == (
                grid.origin_x,
                grid.origin_y,
            )
            rows.append((float(np.count_nonzero(grid.data == 0)) * grid.resolution**2, t1 - t0, t2 - t1, alike))
            prev_grid = None
    if not rows:
        raise SystemExit("no consecutive maps in this bag")
    top = max(r[0] for r in rows)
    print("| known free [m²] | maps | placed alike | fresh [s] | updated [s] |")
    print("| --- | --- | --- | --- | --- |")
    for b in range(args.bands):
        lo, hi = top * b / args.bands, top * (b + 1) / args.bands
        band = [r for r in rows if lo < r[0] <= hi or (b == 0 and r[0] <= hi)]
        if not band:
            continue
        print(
            f"| ~{lo:,.0f}-{hi:,.0f} | {len(band)} | {sum(r[3] for r in band)} "
            f"| {np.median([r[1] for r in band]):.3f} | {np.median([r[2] for r in band]):.3f} |"
        )
    print(
        f"all {len(rows)} pairs: fresh {sum(r[1] for r in rows):.1f} s, updated {sum(r[2] for r in rows):.1f} s, "
        "same arrays every time"
    )


if __name__ == "__main__":
    main()
