"""``mntf world``: generate procedural buildings and inspect map_server worlds."""

from __future__ import annotations

import argparse
from pathlib import Path

from mntf_bringup.commands.argtypes import SubParsers, non_negative_int, positive, positive_int
from mntf_common.core.world import load_world, save_world
from mntf_sim.core.building import BuildingOptions, generate_building
from mntf_sim.core.heights import save_heights


def add_parser(sub: SubParsers) -> None:
    p = sub.add_parser("world", help="generate or inspect map_server worlds", description=__doc__)
    wsub = p.add_subparsers(dest="world_command", metavar="ACTION", required=True)
    g = wsub.add_parser(
        "generate",
        help="write a procedural multi-room building",
        description="Write NAME.yaml, NAME.png, NAME_rooms.png (16-bit ground-truth labels) and "
        "NAME_heights.png (16-bit, mm) for a seeded procedural building.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    g.add_argument("--out", required=True, help="output YAML path, e.g. worlds/house.yaml")
    g.add_argument("--rooms", type=positive_int, default=8, help="number of rooms (corridors come on top)")
    g.add_argument("--seed", type=non_negative_int, default=0, help="random seed")
    g.add_argument(
        "--furniture", type=non_negative_int, nargs=2, default=(0, 2), metavar=("MIN", "MAX"), help="boxes per room"
    )
    g.add_argument("--wall-height", type=positive, default=2.5, help="[m] wall height for the 3-D simulator")
    g.set_defaults(func=run_generate)
    i = wsub.add_parser("info", help="print a world's size and cell counts")
    i.add_argument("world", help="map_server YAML")
    i.set_defaults(func=run_info)


def run_generate(args: argparse.Namespace) -> int:
    opts = BuildingOptions(
        rooms=args.rooms, seed=args.seed, furniture_per_room=tuple(args.furniture), wall_height=args.wall_height
    )
    b = generate_building(opts)
    out = Path(args.out)
    save_world(b.grid, out, labels=b.labels)
    save_heights(b.heights, out)
    area = float((b.grid.data == 0).sum()) * b.grid.resolution**2
    print(f"wrote {out}: {b.room_count} rooms, {area:.0f} m^2 free, {b.grid.cols} x {b.grid.rows} cells")
    return 0


def run_info(args: argparse.Namespace) -> int:
    w = load_world(args.world)
    g = w.grid
    res2 = g.resolution**2
    print(
        f"{w.name}: {g.cols} x {g.rows} cells at {g.resolution} m, origin ({g.origin_x}, {g.origin_y}); "
        f"free {float((g.data == 0).sum()) * res2:.1f} m^2, occupied {float((g.data >= 50).sum()) * res2:.1f} m^2, "
        f"unknown {float((g.data < 0).sum()) * res2:.1f} m^2"
    )
    return 0
