"""Closed-loop path following on a real floor plan: follower + collision monitor + the body.

Plans ``--pairs`` grid paths (FMM, the planner's checker) between random safe cells of a world
at ``--radius`` (the explorer's margin ladder asks 0.40, 0.35, then the bare radius 0.30 m),
drives each one with the explorer's pure pursuit and collision monitor at 10 Hz on the
simulator's body stepped at 50 Hz (the stack's defaults; the monitor sees the pose one step
old), and counts the steps the body refused (collisions), the paths driven to their end within
``--seconds``, and the simulated time. Paths that come within the monitor's margin are driven
along the middle of their passages first, as the explorer does (``centre_if_tight``;
``--no-centre`` drives them as planned). ``--compare FILE`` drives the same paths with another
implementation of ``mntf_explorer/core/monitor.py`` (for instance an older commit's, from
``git show C:mntf_explorer/mntf_explorer/core/monitor.py``), as planned.

    python benchmarks/follow.py ../shared/worlds/kth_50052751.yaml --radius 0.30 --pairs 30
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import time
from types import ModuleType

import numpy as np


def _load(path: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location("compared_monitor", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"{path}: not a Python module")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("world", help="map_server YAML")
    ap.add_argument("--radius", type=float, default=0.30, help="radius the paths are planned at [m]")
    ap.add_argument("--pairs", type=int, default=30)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--min-length", type=float, default=5.0, help="[m]")
    ap.add_argument("--max-length", type=float, default=40.0, help="[m]")
    ap.add_argument("--seconds", type=float, default=300.0, help="simulated time allowed per path [s]")
    ap.add_argument("--no-centre", action="store_true", help="drive paths as planned")
    ap.add_argument("--compare", metavar="FILE", help="another monitor.py, driven on the paths as planned")
    args = ap.parse_args()

    from mntf_common.core.world import load_world
    from mntf_explorer.core import monitor
    from mntf_explorer.core.follower import FollowerOptions, PathFollower
    from mntf_explorer.core.session import SessionOptions
    from mntf_planner.core.clearance import ClearanceMap, centre_if_tight
    from mntf_planner.core.fmm import plan_fmm
    from mntf_planner.errors import PlanningError
    from mntf_sim.core.robot import Body, RobotOptions

    grid = load_world(args.world).grid
    so = SessionOptions()
    plan_map = ClearanceMap(grid, args.radius)
    mon_map = ClearanceMap(grid, so.robot_radius + so.monitor_margin)
    rng = np.random.default_rng(args.seed)
    free = np.argwhere(plan_map.safe)
    if not len(free):
        raise SystemExit(f"{args.world}: no cell fits a disc of {args.radius} m")

    def drive(path: np.ndarray, mod: ModuleType) -> tuple[float, int, bool]:
        yaw = math.atan2(path[1, 1] - path[0, 1], path[1, 0] - path[0, 0])
        body = Body(grid, (float(path[0, 0]), float(path[0, 1]), yaw), RobotOptions())
        follower = PathFollower(path, FollowerOptions())
        opts = mod.MonitorOptions()
        seen = (body.state.x, body.state.y, body.state.yaw)
        for k in range(int(args.seconds * 50)):
            if k % 5 == 0:
                vx, wz, done = mod.monitored_command(follower, seen, mon_map, opts)
                if done:
                    return k * 0.02, body.collisions, True
                body.command(vx, 0.0, wz)
            seen = (body.state.x, body.state.y, body.state.yaw)
            body.step(0.02)
        return args.seconds, body.collisions, False

    systems: list[tuple[str, ModuleType, bool]] = [("this monitor", monitor, not args.no_centre)]
    if args.compare:
        systems.append((f"{args.compare}", _load(args.compare), False))
    totals = {name: [0.0, 0, 0, 0.0] for name, _, _ in systems}
    paths, tries = 0, 0
    while paths < args.pairs:
        tries += 1
        if tries > 100 * args.pairs:
            raise SystemExit(f"only {paths} paths of {args.min_length}-{args.max_length} m found")
        a, b = free[rng.integers(len(free))], free[rng.integers(len(free))]
        ax, ay = grid.cell_to_world(a[0], a[1])
        bx, by = grid.cell_to_world(b[0], b[1])
        try:
            gp = plan_fmm(plan_map, (float(ax), float(ay)), (float(bx), float(by)))
        except PlanningError:
            continue
        if not args.min_length <= gp.length <= args.max_length:
            continue
        paths += 1
        for name, mod, centre in systems:
            path = centre_if_tight(mon_map, gp.points, mon_map.robot_radius, so.centre_reach) if centre else gp.points
            t0 = time.perf_counter()
            sim_s, refused, arrived = drive(path, mod)
            tot = totals[name]
            tot[0] += sim_s
            tot[1] += refused
            tot[2] += arrived
            tot[3] += time.perf_counter() - t0
    print(f"{args.world}: {paths} paths planned at {args.radius:.2f} m, seed {args.seed}")
    print("| monitor | centred | arrived | refused steps | simulated [s] | wall [s] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, _, centre in systems:
        sim_s, refused, arrived, wall = totals[name]
        print(f"| {name} | {'yes' if centre else 'no'} | {arrived}/{paths} | {refused} | {sim_s:.0f} | {wall:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
