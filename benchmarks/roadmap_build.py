#!/usr/bin/env python3
"""What one roadmap build costs the planner on a map with no networks yet (paper Sec. IV.D).

While exploring, most rooms wait for a network and their entry-to-entry segments are FMM paths
inside the room. A build from an empty store marches every pair of a room's entries; with
fields kept per goal (``build_roadmap`` with a store, what the planner node does) a room of n
entries needs n - 1 marches. Segments the world's offline segmentation (``mntf segment``'s)
and times, per world: the build without a store (one march per pair), the build with an empty
store, and a second build from the kept store (what a rebuild on an unchanged map costs);
prints rooms, entries, pairs and the most entries of one room, and checks that the two first
builds give the same edges.

    python benchmarks/roadmap_build.py W.yaml [W.yaml ...] [--radius 0.35]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mntf_common.core.world import load_world
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions
from mntf_planner.core.clearance import ClearanceMap
from mntf_planner.core.hierarchical import DoorNode, RoadmapOptions, RoomLayout, SegmentStore, build_roadmap


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("worlds", nargs="+", help="map_server world YAMLs")
    ap.add_argument("--radius", type=float, default=0.35, help="[m] robot radius of the clearance map")
    args = ap.parse_args()
    print(
        "| world | rooms | entries | pairs | most entries in a room | no store [s] | empty store [s] | kept store [s] | same edges |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for path in args.worlds:
        world = load_world(path)
        grid = world.grid
        rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid)
        layout = RoomLayout(
            rg.segmentation.labels.astype(np.int32),
            tuple(DoorNode(d.id, d.x, d.y, d.rooms) for d in rg.doors),
            {r: -1 for r in rg.segmentation.rooms},
        )
        cmap = ClearanceMap(grid, args.radius)
        t0 = time.perf_counter()
        plain = build_roadmap(grid, cmap, layout, [], RoadmapOptions())
        t1 = time.perf_counter()
        store = SegmentStore()
        kept = build_roadmap(grid, cmap, layout, [], RoadmapOptions(), store)
        t2 = time.perf_counter()
        build_roadmap(grid, cmap, layout, [], RoadmapOptions(), store)
        t3 = time.perf_counter()
        same = plain.edge.keys() == kept.edge.keys() and all(
            np.array_equal(s.points, kept.edge[k].points) for k, s in plain.edge.items()
        )
        n = [len(v) for v in kept.room_doors.values()]
        pairs = sum(k * (k - 1) // 2 for k in n)
        print(
            f"| {world.name} | {len(n)} | {len(layout.doors)} | {pairs} | {max(n, default=0)} "
            f"| {t1 - t0:.1f} | {t2 - t1:.1f} | {t3 - t2:.1f} | {'yes' if same else '**no**'} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
