#!/usr/bin/env python3
"""What taking in one map costs the online trainer and the planner, replayed from a recorded bag.

``mntf explore`` records ``/map`` but not the segmenter's labels, so this replays the bag's maps
through the same cores as the live stack (issue 21, item 5): the room segmenter's
(``RoomGraphBuilder``, paper Sec. IV.A) gives each map its rooms, subnetworks and entry points;
``SubnetTrainer.update`` (Sec. IV.B) checks every network's domain against the map, rebuilding
those that changed (no training runs, so only the intake is timed); the planner converts the
segmenter's messages into its room layout and rebuilds its roadmap (Sec. IV.D) as the node
does, with no networks (every room crossed on the grid, its segments kept between builds).
Maps are taken from a fraction ``--start`` of the bag's maps on, one in ``--every`` (the live
nodes, paced, see a map every one to two seconds: ``--every 3`` at the mapper's 0.5 s period),
``--maps`` of them.

Prints per map: cells, the trainer's networks looked at and rebuilt of all, its intake [s]
and the largest memory its numpy arrays held above what they held before [MB]
(``tracemalloc``), the planner's rebuild [s]; then the medians and worst over all maps but
the first two (which build every domain and march every room).

    python benchmarks/replay_updates.py OUT/bag [--start 0.6] [--maps 12] [--every 3]

Run from a sourced workspace.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Time
from rosbags.highlevel import AnyReader

from mntf_common.conversions import grid_from_msg
from mntf_common.core.grid import GridMap
from mntf_fields.core.config import FieldConfig
from mntf_fields.core.trainer import SubnetTrainer
from mntf_mapping.conversions import graph_msg, labels_msg, rooms_msg
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions
from mntf_planner.conversions import layout_from_msgs
from mntf_planner.core.hierarchical import RoomBoxes
from mntf_planner.core.planner import Planner, PlannerOptions


def read_maps(bag: Path, start: float, every: int, count: int) -> list[GridMap]:
    maps: list[GridMap] = []
    with AnyReader([bag]) as reader:
        con = [c for c in reader.connections if c.topic == "/map"]
        if not con:
            raise SystemExit(f"{bag}: no /map in the bag")
        first = int(sum(c.msgcount for c in con) * start)
        for i, (c, _t, raw) in enumerate(reader.messages(connections=con)):
            if i >= first and (i - first) % every == 0:
                maps.append(grid_from_msg(reader.deserialize(raw, c.msgtype)))
                if len(maps) >= count:
                    break
    return maps


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--start", type=float, default=0.6, help="fraction of the bag's maps to skip")
    ap.add_argument("--maps", type=int, default=12)
    ap.add_argument("--every", type=int, default=3)
    a = ap.parse_args()
    maps = read_maps(a.bag, a.start, max(a.every, 1), max(a.maps, 3))
    builder = RoomGraphBuilder(SegmentationOptions(), GraphOptions())
    trainer = SubnetTrainer(FieldConfig())
    planner = Planner(PlannerOptions())
    print(
        "| map | cells [M] | looked at | rebuilt | networks | trainer intake [s] | arrays held [MB] | planner rebuild [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    seconds, held, rebuilds = [], [], []
    tracemalloc.start()
    for i, grid in enumerate(maps):
        rg = builder.update(grid)
        seg = rg.segmentation
        rooms = {rid: (rg.subnetworks.get(rid, -1), room.confirmed) for rid, room in seg.rooms.items()}
        domains = {nid: net.domain for nid, net in trainer.nets.items()}
        base, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        t0 = time.perf_counter()
        trainer.update(grid, seg.labels, rooms, {})
        dt = time.perf_counter() - t0
        peak = (tracemalloc.get_traced_memory()[1] - base) / 2**20
        rebuilt = sum(1 for nid, net in trainer.nets.items() if net.domain is not domains.get(nid))
        stamp = Time(sec=i)
        msgs = labels_msg(rg, stamp), rooms_msg(rg, stamp), graph_msg(rg, stamp)
        planner.set_map(grid)
        t0 = time.perf_counter()
        layout = layout_from_msgs(*msgs, grid)
        boxes = RoomBoxes(layout.labels)
        try:
            planner.set_roadmap(grid, layout, [], keep_map=True, boxes=boxes)
        except TypeError:  # commits before the planner took the layout's boxes
            planner.set_roadmap(grid, layout, [], keep_map=True)
        rebuild = time.perf_counter() - t0
        print(
            f"| {i} | {grid.data.size / 1e6:.1f} | {trainer.looked_at} | {rebuilt} | {len(trainer.nets)} "
            f"| {dt:.3f} | {peak:.0f} | {rebuild:.3f} |",
            flush=True,
        )
        if i >= 2:
            seconds.append(dt)
            held.append(peak)
            rebuilds.append(rebuild)
    print(
        f"\nafter the first two maps ({len(seconds)}): trainer intake median {np.median(seconds):.3f} s, "
        f"worst {max(seconds):.3f} s; arrays held median {np.median(held):.0f} MB, worst {max(held):.0f} MB; "
        f"planner rebuild median {np.median(rebuilds):.3f} s, worst {max(rebuilds):.3f} s"
    )


if __name__ == "__main__":
    main()
