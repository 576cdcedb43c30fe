#!/usr/bin/env python3
"""The planner's resident memory over a growing map, with glibc's mmap threshold free or pinned.

A live planner receives a slightly larger map every second and answers grid requests on it
(the explorer's views asked at three radii, the margin ladder). This replays that through the
planner's core in a fresh process per case: the world's map cropped to a growing part of its
width (``--steps`` maps from half to all of it, each a few columns off the last so no two share
a shape), and on each map one random request per radius (0.40, 0.35, 0.30 m; seed ``--seed``).
Cases: ``default`` (glibc's own threshold, raised to the size of each large block freed) and
``pinned`` (``mntf_common.core.heap.map_large_allocations``, what the planner node's ``main``
calls). Prints per case the resident memory before the first map, its median and largest
sample after each request, at the end and its high-water mark [MB], the whole-map solves and
the requests the start's reach refused with no solve.

``--layout`` measures instead what converting the segmenter's RoomLabels message of the
world's map (``mntf segment``'s rooms) into the planner's room layout and its rooms' boxes
holds, at its peak and after, in a fresh process per case: ``int32`` (the labels copied as
int32, as the planner converted them until it kept the message's own uint16) and ``uint16``
(``layout_from_msgs`` as the planner node calls it).

``--near D`` draws each goal within D metres of its start (the explorer's views), not anywhere.
``--coarse-cells N`` sets ``PlannerOptions.grid_coarse_cells`` (0: every grid answer on the
grid's own cells; default: the planner's default); the table then also gives the coarse-grid
solves (and the goals they missed), the summed length of the answers and their median time.

    python benchmarks/planner_heap.py W.yaml [--steps 24] [--seed 0] [--near D] [--coarse-cells N] [--layout]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys

import numpy as np


def child(world: str, steps: int, seed: int, pinned: bool, near: float, coarse_cells: int | None) -> dict[str, object]:
    from mntf_common.core.heap import map_large_allocations, resident_memory

    if pinned and not map_large_allocations():
        raise SystemExit("this C library takes no mmap threshold")
    from mntf_common.core.grid import GridMap
    from mntf_common.core.world import load_world
    from mntf_planner.core.planner import Planner, PlannerOptions
    from mntf_planner.errors import PlanningError

    def mb() -> float:
        m = resident_memory()
        return 0.0 if m is None else m.rss / 2**20

    grid = load_world(world).grid
    options = PlannerOptions(robot_radius=0.3)
    if coarse_cells is not None:
        options = PlannerOptions(robot_radius=0.3, grid_coarse_cells=coarse_cells)
    planner = Planner(options)
    lengths: list[float] = []
    times: list[float] = []
    rng = np.random.default_rng(seed)
    width = grid.data.shape[1]
    base = mb()
    samples = []
    for k in range(steps):
        cols = int(width * (0.5 + 0.5 * k / max(steps - 1, 1))) - (k % 3)
        part = GridMap(np.ascontiguousarray(grid.data[:, :cols]), grid.resolution, grid.origin_x, grid.origin_y)
        planner.set_map(part)
        for radius in (0.40, 0.35, 0.30):
            cells = np.argwhere(planner.clearance(radius).safe)
            if not len(cells):
                continue
            a, b = cells[rng.integers(len(cells), size=2)]
            if near > 0:
                # A goal within ``near`` of the start, as the explorer's views are (the first
                # of a thousand drawn, so that no map-sized temporary is added here).
                cand = cells[rng.integers(len(cells), size=1000)]
                within = np.flatnonzero(np.hypot(*(cand - a).T) * part.resolution <= near)
                b = cand[within[0]] if len(within) else a
            start = tuple(float(v) for v in part.cell_to_world(a[0], a[1]))
            goal = tuple(float(v) for v in part.cell_to_world(b[0], b[1]))
            with contextlib.suppress(PlanningError):  # no path is an answer too
                out = planner.plan(start, goal, robot_radius=radius, timeout=600.0)  # type: ignore[arg-type]
                lengths.append(out.length)
                times.append(out.planning_time)
            samples.append(mb())
    mem = resident_memory()
    return {
        "base_mb": base,
        "median_mb": float(np.median(samples)),
        "max_sample_mb": float(max(samples)),
        "end_mb": mb(),
        "high_water_mb": 0.0 if mem is None else mem.peak / 2**20,
        "solves": planner.whole_map_solves[0],
        "refusals": planner.whole_map_refusals,
        "boxes": planner.box_solves,
        "coarse": planner.coarse_solves[0],
        "coarse_misses": planner.coarse_solves[1],
        "answered": len(lengths),
        "length_m": float(sum(lengths)),
        "time_p50_s": float(np.median(times)) if times else 0.0,
        "requests": len(samples),
    }


def layout_child(world: str, wide: bool) -> dict[str, object]:
    import gc
    from pathlib import Path

    from builtin_interfaces.msg import Time

    from mntf_common.core.heap import map_large_allocations, resident_memory
    from mntf_common.core.world import load_world
    from mntf_mapping.conversions import labels_from_msg, labels_msg
    from mntf_mapping.core.graph import GraphOptions
    from mntf_mapping.core.pipeline import RoomGraphBuilder
    from mntf_mapping.core.rooms import SegmentationOptions
    from mntf_msgs.msg import NavGraph, RoomArray
    from mntf_planner.conversions import layout_from_msgs
    from mntf_planner.core.hierarchical import RoomBoxes, RoomLayout

    map_large_allocations()  # as in the planner node
    grid = load_world(world).grid
    msg = labels_msg(RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid), Time())
    gc.collect()
    Path("/proc/self/clear_refs").write_text("5")  # the high-water mark restarts here
    before = resident_memory()
    # int32: the labels copied, as the planner converted them before it kept the message's.
    layout = RoomLayout(labels_from_msg(msg), (), {}) if wide else layout_from_msgs(msg, RoomArray(), NavGraph(), grid)
    boxes = RoomBoxes(layout.labels)
    after = resident_memory()
    assert before is not None and after is not None and boxes is not None
    return {
        "cells": int(grid.data.size),
        "peak_mb": (after.peak - before.rss) / 2**20,
        "kept_mb": (after.rss - before.rss) / 2**20,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("world", help="map_server world YAML")
    ap.add_argument("--steps", type=int, default=24, help="maps replayed, from half the width to all of it")
    ap.add_argument("--seed", type=int, default=0, help="seed of the requests")
    ap.add_argument("--near", type=float, default=0.0, help="goals within this of the start [m] (0: anywhere)")
    ap.add_argument("--coarse-cells", type=int, default=None, help="PlannerOptions.grid_coarse_cells [cells]")
    ap.add_argument("--layout", action="store_true", help="measure the room layout's conversion instead")
    ap.add_argument("--child", choices=["default", "pinned", "int32", "uint16"], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child in ("int32", "uint16"):
        print(json.dumps(layout_child(args.world, args.child == "int32")))
        return
    if args.child:
        print(
            json.dumps(child(args.world, args.steps, args.seed, args.child == "pinned", args.near, args.coarse_cells))
        )
        return
    if args.layout:
        print("| labels | cells | conversion + boxes at peak [MB] | kept after [MB] |")
        print("| --- | --- | --- | --- |")
        for case in ("int32", "uint16"):
            out = subprocess.run(
                [sys.executable, __file__, args.world, "--child", case], capture_output=True, text=True, check=True
            )
            r = json.loads(out.stdout.strip().splitlines()[-1])
            print(f"| {case} | {r['cells']} | {r['peak_mb']:.0f} | {r['kept_mb']:.0f} |", flush=True)
        return
    print(
        "| case | before [MB] | median / largest sample [MB] | end [MB] | high-water [MB] | whole-map solves "
        "| box solves | coarse solves (missed) | refused by reach | answers, length [m], median time [s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for case in ("default", "pinned"):
        cmd = [sys.executable, __file__, args.world, "--steps", str(args.steps), "--seed", str(args.seed)]
        cmd += ["--near", str(args.near)]
        if args.coarse_cells is not None:
            cmd += ["--coarse-cells", str(args.coarse_cells)]
        out = subprocess.run([*cmd, "--child", case], capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(
            f"| {case} | {r['base_mb']:.0f} | {r['median_mb']:.0f} / {r['max_sample_mb']:.0f} | {r['end_mb']:.0f} "
            f"| {r['high_water_mb']:.0f} | {r['solves']} | {r['boxes']} | {r['coarse']} ({r['coarse_misses']}) "
            f"| {r['refusals']} of {r['requests']} | {r['answered']}, {r['length_m']:.0f}, {r['time_p50_s']:.2f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
