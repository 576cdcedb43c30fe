#!/usr/bin/env python3
"""Cost of the online room segmenter per map update while a map grows (paper Sec. IV.A).

The map is revealed the way a robot sweeping outward from a start reveals it: at step k every
free cell within a geodesic distance of k x ``--step`` metres of the start is known, with the
walls next to it (``--wall-depth`` cells deep); everything else is unknown. Each step is handed
to one ``RoomGraphBuilder`` (the room_segmenter node's code: segmentation with frozen confirmed
rooms, doorways, edges, subnetworks) and timed; the last step is the full map with
``complete=True``, as when exploration finishes. Printed per step: known free area, rooms
(confirmed), subnetworks, seconds; then the median, the 90th percentile and the worst.

``--bag BAG`` takes the maps instead from the ``/map`` of a run's bag (``mntf explore``'s
OUT/bag, or OUT/bag.recording while it runs), every ``--every``-th, as the live mapper built
them: frozen rooms then meet the slivers of free space a real sensor adds along their edges,
which a map revealed by distance alone never has.

``--trainer`` also hands each step to one ``SubnetTrainer`` (the trainer node's core, default
config, no training step) and times its update (domain checks and rebuilds), and prints the
bytes its training domains hold (arrays shared between domains counted once) and the process's
resident memory: what the trainer's map handling costs as the map grows.

``--planner`` also hands each step's rooms and doorways to one ``Planner`` (the planner node's
core, default options, no networks: every room crossed on the grid, as while networks wait)
and times its roadmap rebuild, kept segments carried from build to build as the node does;
After each rebuild the process's resident memory is read, then freed heap memory is handed
back to the OS as the planner node does (``mntf_common.core.heap``) and it is read again: what
the trim saves (the segmenter's code runs in the same process).
``--profile N`` prints the N functions with the most cumulative time over all rebuilds;
``--memory`` traces the rebuilds' allocations (tracemalloc, numpy's arrays included): the peak
of each rebuild above what was allocated before it [MB], and at the end what the planner's code
holds, by the lines that allocated the most of it (tracing makes the rebuilds several times
slower: time them without it).

    python benchmarks/segmentation_online.py WORLD.yaml [--step 10] [--start X Y] [--trainer] [--planner] [--out R.json]
    python benchmarks/segmentation_online.py --bag OUT/bag [--every 5] [--first 0.6 --count 12] [--trainer] [--planner]

The last step's rooms are scored against ground truth (``benchmarks/segmentation.py``'s
best-overlap precision, recall and F1, the pieces of a cut corridor as one room) when the
world has a ``NAME_rooms.png``, or ``--truth WORLD.yaml`` names the world a bag was recorded
in; printed with them: how many rooms are under 4 m^2 and the median room area, which show
how much a growing map fragments the rooms (frozen slivers and pieces of half-seen halls).

    python benchmarks/segmentation_online.py --bag OUT/bag --every 5 --truth WORLD.yaml

``--bag`` needs a sourced workspace (the bag reader and message types are the product's).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import skfmm
from procstatus import memory_mb
from scipy import ndimage
from segmentation import score

from mntf_common.core.grid import UNKNOWN, GridMap
from mntf_common.core.world import labels_path_for, load_labels, load_world
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions


def _domain_bytes(trainer) -> int:  # type: ignore[no-untyped-def]
    """Bytes of the arrays the trainer's domains hold, each array (or its base) once."""
    seen: dict[int, int] = {}
    for net in trainer.nets.values():
        d = net.domain
        if d is None:
            continue
        for arr in (d.grid.data, d.mask, d.nearest_r, d.nearest_c, d.valid, d.component):
            base = arr if arr.base is None else arr.base
            seen[id(base)] = base.nbytes
    return sum(seen.values())


def _rebuild(planner, g: GridMap, rg, profile) -> tuple[float, int, int]:  # type: ignore[no-untyped-def]
    """(seconds, entry points, kept segments) of one roadmap rebuild for ``rg``'s rooms on ``g``,
    as the planner node's: the map set first, then the roadmap built with the kept segments."""
    from mntf_planner.core.hierarchical import DoorNode, RoomLayout

    layout = RoomLayout(
        rg.segmentation.labels.astype(np.int32),
        tuple(DoorNode(d.id, d.x, d.y, d.rooms) for d in rg.doors),
        {r: -1 for r in rg.segmentation.rooms},
    )
    t0 = time.perf_counter()
    if profile is not None:
        profile.enable()
    planner.set_map(g)
    planner.set_roadmap(g, layout, [], keep_map=True)
    if profile is not None:
        profile.disable()
    return time.perf_counter() - t0, len(layout.doors), len(planner.segments)


def _traced(fn, *args):  # type: ignore[no-untyped-def]
    """``fn(*args)``'s result and the peak of traced memory while it ran above what was traced
    before the call [MB] (tracemalloc must be tracing)."""
    import tracemalloc

    before = tracemalloc.get_traced_memory()[0]
    tracemalloc.reset_peak()
    out = fn(*args)
    return out, (tracemalloc.get_traced_memory()[1] - before) / 1e6


def _revealed(args: argparse.Namespace) -> Iterator[tuple[GridMap, bool, float, float]]:
    """(map, complete, known free area [m^2], radius [m]) of each step of a world revealed
    outward from the start."""
    world = load_world(args.world)
    grid = world.grid
    free = grid.data == 0
    if args.start is None:
        # in the largest free region: the cell nearest the centre can lie in an enclosed pocket
        # (lab_c's: the inside of the object in its middle hall)
        parts, n = ndimage.label(free)
        sizes = np.bincount(parts.ravel(), minlength=n + 1)
        sizes[0] = 0
        rr, cc = np.nonzero(parts == int(np.argmax(sizes)))
        k = int(np.argmin((rr - rr.mean()) ** 2 + (cc - cc.mean()) ** 2))
        start = (int(rr[k]), int(cc[k]))
    else:
        start = tuple(int(v) for v in grid.world_to_cell(*args.start))
    phi = np.ones(free.shape)
    phi[start] = -1.0
    dist = np.ma.filled(np.abs(skfmm.distance(np.ma.MaskedArray(phi, mask=~free), dx=grid.resolution)), np.inf)
    reach = float(dist[np.isfinite(dist)].max())
    radii = list(np.arange(args.step, reach + args.step, args.step))
    for i, radius in enumerate(radii):
        known_free = dist <= radius
        near = ndimage.binary_dilation(known_free, iterations=args.wall_depth)
        data = np.where(near, grid.data, UNKNOWN).astype(grid.data.dtype)
        data[free & ~known_free] = UNKNOWN
        yield replace(grid, data=data), i == len(radii) - 1, float(known_free.sum()) * grid.resolution**2, float(radius)


def _recorded(bag: str, every: int, first: float = 0.0, count: int = 0) -> Iterator[tuple[GridMap, bool, float, float]]:
    """(map, complete, known free area [m^2], bag time [s]) of every ``every``-th /map of a bag,
    from the fraction ``first`` of its maps on, ``count`` of them (0: to the end)."""
    from nav_msgs.msg import OccupancyGrid
    from rclpy.serialization import deserialize_message

    from mntf_common.conversions import grid_from_msg
    from mntf_sim.core.bag import BagReader

    start = None
    taken = 0
    with BagReader(bag) as reader:
        maps = sum(t.count for t in reader.info().topics if t.name == "/map")
        skip = int(maps * first)
        for i, m in enumerate(reader.messages(["/map"])):
            start = m.timestamp if start is None else start
            if i < skip or (i - skip) % every:
                continue
            if count and taken >= count:
                return
            taken += 1
            g = grid_from_msg(deserialize_message(m.data, OccupancyGrid))
            yield g, False, float(np.count_nonzero(g.data == 0)) * g.resolution**2, (m.timestamp - start) * 1e-9


def _against_truth(labels: np.ndarray, g: GridMap, truth_yaml: str) -> dict[str, float]:
    """Best-overlap scores of ``labels`` (on ``g``) against the world's ground-truth rooms,
    the labels placed on the world's grid by the two origins."""
    world = load_world(truth_yaml).grid
    gt = load_labels(labels_path_for(truth_yaml), world.data.shape)
    r0 = int(round((g.origin_y - world.origin_y) / world.resolution))
    c0 = int(round((g.origin_x - world.origin_x) / world.resolution))
    pred = np.zeros_like(gt)
    rr, cc = np.nonzero(labels)
    wr, wc = rr + r0, cc + c0
    ok = (wr >= 0) & (wr < gt.shape[0]) & (wc >= 0) & (wc < gt.shape[1])
    pred[wr[ok], wc[ok]] = labels[rr[ok], cc[ok]]
    return score(pred, gt, world.resolution**2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("world", nargs="?", default="", help="map_server world YAML (or --bag)")
    ap.add_argument("--bag", default="", help="replay the /map of this bag instead of revealing a world")
    ap.add_argument("--every", type=int, default=1, help="with --bag: take every N-th map")
    ap.add_argument("--first", type=float, default=0.0, help="with --bag: fraction of the bag's maps to skip")
    ap.add_argument("--count", type=int, default=0, help="with --bag: maps to take (0: to the end)")
    ap.add_argument("--step", type=float, default=10.0, help="[m] geodesic growth of the known map per update")
    ap.add_argument(
        "--start",
        type=float,
        nargs=2,
        default=None,
        help="[m] start (default: the free cell of the largest free region nearest its centre)",
    )
    ap.add_argument("--wall-depth", type=int, default=3, help="[cells] walls known next to known free space")
    ap.add_argument(
        "--estimate", default="grid", choices=["grid", "euclidean"], help="edge estimate (the node's default: grid)"
    )
    ap.add_argument("--trainer", action="store_true", help="also time the trainer core's update per step")
    ap.add_argument("--planner", action="store_true", help="also time the planner core's roadmap rebuild per step")
    ap.add_argument("--profile", type=int, default=0, help="with --planner: print the N costliest functions")
    ap.add_argument("--memory", action="store_true", help="with --planner: trace the rebuilds' allocations")
    ap.add_argument("--truth", default="", help="with --bag: the world the bag was recorded in, to score the rooms")
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    if bool(args.world) == bool(args.bag):
        ap.error("give a world or --bag, not both")
    if args.every < 1:
        ap.error("--every must be at least 1")
    trainer = None
    if args.trainer:
        from mntf_fields.core.config import FieldConfig
        from mntf_fields.core.trainer import SubnetTrainer

        trainer = SubnetTrainer(FieldConfig())

    planner = None
    profile = None
    if args.planner:
        from mntf_common.core.heap import HeapTrimmer
        from mntf_planner.core.planner import Planner, PlannerOptions

        planner = Planner(PlannerOptions())
        heap = HeapTrimmer()
        if args.profile > 0:
            import cProfile

            profile = cProfile.Profile()

    if args.memory:
        import tracemalloc

        tracemalloc.start(25)  # frames: numpy and scipy allocate below the planner's lines
    name = args.bag or Path(args.world).stem
    steps = _recorded(args.bag, args.every, args.first, args.count) if args.bag else _revealed(args)
    builder = RoomGraphBuilder(SegmentationOptions(), GraphOptions(estimate=args.estimate))
    rows = []
    for g, last, free_m2, radius in steps:
        t0 = time.perf_counter()
        rg = builder.update(g, complete=last)
        dt = time.perf_counter() - t0
        rooms = rg.segmentation.rooms
        rows.append(
            {
                "bag_time_s" if args.bag else "radius_m": radius,
                "free_m2": free_m2,
                "rooms": len(rooms),
                "confirmed": sum(1 for r in rooms.values() if r.confirmed),
                "subnetworks": len(set(rg.subnetworks.values())),
                "seconds": dt,
                "complete": last,
            }
        )
        r = rows[-1]
        extra = ""
        if trainer is not None:
            info = {rid: (rg.subnetworks.get(rid, -1), room.confirmed) for rid, room in rooms.items()}
            entries: dict[int, list[tuple[float, float]]] = {}
            for d in rg.doors:
                for rid in d.rooms:
                    if rg.subnetworks.get(rid, -1) >= 0:
                        entries.setdefault(rg.subnetworks[rid], []).append((d.x, d.y))
            t1 = time.perf_counter()
            trainer.update(g, rg.segmentation.labels, info, entries)
            r["trainer_s"] = time.perf_counter() - t1
            r["domains_mb"] = _domain_bytes(trainer) / 1e6
            r["rss_mb"] = memory_mb()
            extra = f"  trainer {r['trainer_s']:5.2f} s, domains {r['domains_mb']:7.1f} MB, RSS {r['rss_mb']:6.0f} MB"
        if planner is not None:
            if args.memory:
                out, r["planner_peak_mb"] = _traced(_rebuild, planner, g, rg, profile)
            else:
                out = _rebuild(planner, g, rg, profile)
            r["planner_s"], r["entries"], r["kept"] = out
            r["planner_rss_mb"] = memory_mb()
            heap.trim()
            r["planner_rss_trimmed_mb"] = memory_mb()
            extra += f"  planner {r['planner_s']:5.2f} s ({r['entries']} entries, {r['kept']} kept segments)"
            extra += f", RSS {r['planner_rss_mb']:.0f} -> {r['planner_rss_trimmed_mb']:.0f} MB trimmed"
            if args.memory:
                extra += f", peak +{r['planner_peak_mb']:.0f} MB"
        print(
            f"{radius:7.0f} {'s' if args.bag else 'm'} {r['free_m2']:8.0f} m^2 {r['rooms']:4d} rooms ({r['confirmed']:4d} confirmed) "
            f"{r['subnetworks']:4d} nets {dt:6.2f} s{extra}{'  (complete)' if last else ''}",
            flush=True,
        )
    secs = np.array([r["seconds"] for r in rows])
    summary = {
        "world": name,
        "updates": len(rows),
        "median_s": float(np.median(secs)),
        "p90_s": float(np.percentile(secs, 90)),
        "max_s": float(secs.max()),
        "steps": rows,
    }
    print(
        f"{name}: {len(rows)} updates, median {summary['median_s']:.2f} s, p90 {summary['p90_s']:.2f} s, worst {summary['max_s']:.2f} s"
    )
    if trainer is not None:
        tsecs = np.array([r["trainer_s"] for r in rows])
        summary.update(trainer_median_s=float(np.median(tsecs)), trainer_max_s=float(tsecs.max()))
        summary.update(domains_mb_end=rows[-1]["domains_mb"], rss_mb_max=max(r["rss_mb"] for r in rows))
        print(
            f"trainer: median {summary['trainer_median_s']:.2f} s, worst {summary['trainer_max_s']:.2f} s per update; "
            f"domains {summary['domains_mb_end']:.0f} MB at the end, RSS up to {summary['rss_mb_max']:.0f} MB"
        )
    if planner is not None:
        psecs = np.array([r["planner_s"] for r in rows])
        summary.update(planner_median_s=float(np.median(psecs)), planner_max_s=float(psecs.max()))
        summary.update(planner_total_s=float(psecs.sum()))
        summary.update(
            planner_rss_mb_max=max(r["planner_rss_mb"] for r in rows),
            planner_rss_trimmed_mb_max=max(r["planner_rss_trimmed_mb"] for r in rows),
        )
        print(
            f"planner: median {summary['planner_median_s']:.2f} s, worst {summary['planner_max_s']:.2f} s, "
            f"{summary['planner_total_s']:.1f} s in all rebuilds; RSS after a rebuild up to "
            f"{summary['planner_rss_mb_max']:.0f} MB, {summary['planner_rss_trimmed_mb_max']:.0f} MB trimmed"
        )
    if planner is not None and args.memory:
        # Each allocation under the planner's code, named by the planner's line it came through.
        snap = tracemalloc.take_snapshot().filter_traces([tracemalloc.Filter(True, "*mntf_planner*", all_frames=True)])
        by_line: dict[str, int] = {}
        for stat in snap.statistics("traceback"):
            frame = next(f for f in reversed(stat.traceback) if "mntf_planner" in f.filename)
            key = f"{Path(frame.filename).name}:{frame.lineno}"
            by_line[key] = by_line.get(key, 0) + stat.size
        summary.update(
            planner_held_mb=sum(by_line.values()) / 1e6, planner_peak_mb=max(r["planner_peak_mb"] for r in rows)
        )
        print(
            f"planner memory: its code holds {summary['planner_held_mb']:.0f} MB at the end; "
            f"a rebuild's peak up to +{summary['planner_peak_mb']:.0f} MB"
        )
        for key, size in sorted(by_line.items(), key=lambda kv: -kv[1])[:10]:
            print(f"  {size / 1e6:8.1f} MB  {key}")
    if profile is not None:
        import pstats

        pstats.Stats(profile).sort_stats("cumulative").print_stats(args.profile)
    truth = args.truth or (args.world if args.world and labels_path_for(args.world).exists() else "")
    seg = rg.segmentation
    areas = np.array([room.area_cells for room in seg.rooms.values()], float) * seg.grid.resolution**2
    summary.update(
        rooms_under_4m2=int((areas < 4.0).sum()), median_room_m2=float(np.median(areas)) if len(areas) else 0.0
    )
    line = f"rooms: {len(areas)}, {summary['rooms_under_4m2']} under 4 m^2, median {summary['median_room_m2']:.1f} m^2"
    if truth:
        summary["truth"] = _against_truth(seg.whole_room_labels(), seg.grid, truth)
        t = summary["truth"]
        line += f"; against {Path(truth).stem}: P {t['precision']:.3f} R {t['recall']:.3f} F1 {t['f1']:.3f}"
    print(line)
    if args.out:
        Path(args.out).write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
