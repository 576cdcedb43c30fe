"""``mntf segment``: segment a fully known map_server world offline into rooms."""

from __future__ import annotations

import argparse
import time

import numpy as np

from mntf_bringup.commands.argtypes import SubParsers, positive
from mntf_common.core.world import load_world, save_labels
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions


def add_parser(sub: SubParsers) -> None:
    d = SegmentationOptions()
    p = sub.add_parser(
        "segment",
        help="segment a known world into rooms (16-bit label PNG)",
        description="Segment a map_server world with the room_segmenter's code and parameters and write a "
        "16-bit room-label PNG (same size as the world image, 0 = none, 1..N rooms), the convention of "
        "the ground-truth NAME_rooms.png files.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("world", help="map_server world YAML")
    p.add_argument("--out", required=True, help="label PNG to write")
    p.add_argument(
        "--erosion-levels", type=positive, nargs="+", default=list(d.erosion_levels), help="[m] erosion radii"
    )
    p.add_argument("--max-room-area", type=positive, default=d.max_room_area, help="[m^2] eroded room area limit")
    p.add_argument(
        "--max-grown-area",
        type=float,
        default=d.max_grown_area,
        help="[m^2] limit on the free area within the erosion radius of a seed (0: none)",
    )
    p.add_argument(
        "--min-component-area",
        type=float,
        default=d.min_component_area,
        help="[m^2] enclosed pockets below get no room",
    )
    p.add_argument(
        "--max-room-length",
        type=float,
        default=d.max_room_length,
        help="[m] longer rooms (corridors) are cut into pieces, each its own label (0: never)",
    )
    p.add_argument(
        "--max-door-width",
        type=float,
        default=d.max_door_width,
        help="[m] gaps between two collinear walls up to this wide are doorways (0: off)",
    )
    p.add_argument(
        "--max-bay-width",
        type=float,
        default=d.max_bay_width,
        help="[m] parallel walls ending level at most this far apart bound a bay open on that side (0: off)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    world = load_world(args.world)
    opts = SegmentationOptions(
        erosion_levels=tuple(args.erosion_levels),
        max_room_area=args.max_room_area,
        max_grown_area=args.max_grown_area,
        min_component_area=args.min_component_area,
        max_room_length=args.max_room_length,
        max_door_width=args.max_door_width,
        max_bay_width=args.max_bay_width,
    )
    t0 = time.perf_counter()
    rg = RoomGraphBuilder(opts, GraphOptions()).update(world.grid)
    dt = time.perf_counter() - t0
    seg = rg.segmentation
    # Renumber 1..N in id order so that the file follows the ground-truth convention; one
    # lookup table, as a mask per room costs rooms x cells (1.4 s for 782 rooms on 20,000 m^2).
    ids = sorted(seg.rooms)
    table = np.zeros(max(int(seg.labels.max(initial=0)), ids[-1] if ids else 0) + 1, dtype=np.int32)
    table[ids] = np.arange(1, len(ids) + 1, dtype=np.int32)
    labels = table[seg.labels]
    save_labels(labels, args.out)
    nets = len(set(rg.subnetworks.values()))
    pieces = sum(1 for r in seg.rooms.values() if r.part_of)
    print(
        f"{world.name}: {len(seg.rooms)} rooms ({pieces} of them pieces of cut corridors), {len(rg.doors)} doorways, {len(rg.edges)} edges, "
        f"{nets} subnetworks in {dt:.2f} s; wrote {args.out}"
    )
    return 0
