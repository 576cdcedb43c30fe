#!/usr/bin/env python3
"""How much of a world's coverage denominator a robot could map at all (issue 21, item 5).

``mntf explore`` scores coverage against every ground-truth free cell 8-connected to the start
(``mntf_eval.core.exploration.reachable_free``), including rooms behind gaps narrower than the
robot. This estimates what share of that area a robot of ``--radius`` could map:

- *body*: the cells its body can cover (discs of the radius that fit by the planner's rule,
  connected to the start: ``robot_centres``, then everything within the radius of those);
- *seen*: the free cells a planar scan (rays every ``--azimuth-step`` degrees, ``--range``
  metres, stopping at the first obstacle) sees from sensor positions on a ``--spacing`` lattice,
  each within ``--sensor-offset`` of a reachable centre (the LiDAR sits ahead of the body's
  centre and the robot turns), kept to those within ``--near`` of a cell the body cannot cover
  (farther ones add nothing the body has not covered, short of the range);
- *estimate*: their union.

It is an estimate, not a bound: a finite lattice misses some of the places from which a slot
can be seen through, and a real sweep sees beyond ``--near``. ``--run OUT`` checks the model on
a run of ``mntf explore``: the share its own trajectory (``OUT/timeline.json``; the sensor
ahead along the direction of travel) sees by the same rule, next to the coverage it measured.

    python benchmarks/coverage_ceiling.py WORLD.yaml [--run OUT] [--spacing 0.5] [--near 3]

Starts no ROS process; a 11,000 m^2 plan takes about 4 minutes at the defaults.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import numpy.typing as npt

from mntf_common.core.robot import ROBOT_RADIUS
from mntf_common.core.world import load_world
from mntf_eval.core.exploration import (
    lattice,
    reachable_free,
    robot_centres,
    start_pose,
    visible_from,
    within,
)
from mntf_mapping.core.occupancy import OccupancyOptions
from mntf_sim.core.heights import load_heights
from mntf_sim.core.lidar import LidarOptions


def trajectory_sensor(timeline: Path, offset: float, every: int) -> npt.NDArray[np.float64]:
    """[m] (N, 2) the sensor's positions along a run's trajectory: ``offset`` ahead of the
    body's centre along the last direction of travel (``[t, x, y]`` samples)."""
    tr = np.asarray(json.loads(timeline.read_text())["trajectory"], dtype=np.float64)
    if tr.ndim != 2 or tr.shape[1] < 3 or len(tr) == 0:
        raise ValueError(f"{timeline}: no trajectory of [t, x, y] samples")
    xy = tr[:, 1:3]
    step = np.diff(xy, axis=0, prepend=xy[:1])
    heading = np.zeros(len(xy))
    last = 0.0
    for i, (dx, dy) in enumerate(step):
        if math.hypot(dx, dy) > 1e-3:  # standing keeps the heading it had
            last = math.atan2(dy, dx)
        heading[i] = last
    ahead = xy + offset * np.column_stack([np.cos(heading), np.sin(heading)])
    return ahead[:: max(1, every)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("world", type=Path, help="map_server YAML of the ground-truth plan")
    ap.add_argument("--radius", type=float, default=ROBOT_RADIUS, help="[m] body disc (default: the robot's)")
    ap.add_argument("--sensor-offset", type=float, default=LidarOptions().mount_x, help="[m] LiDAR ahead of centre")
    ap.add_argument("--spacing", type=float, default=0.5, help="[m] lattice of sensor positions")
    ap.add_argument("--near", type=float, default=3.0, help="[m] positions this near a cell the body cannot cover")
    ap.add_argument("--range", type=float, default=OccupancyOptions().max_free_range, help="[m] ray length")
    ap.add_argument("--azimuth-step", type=float, default=0.36, help="[deg] between rays")
    ap.add_argument("--run", type=Path, help="an mntf explore output folder to check the model against")
    ap.add_argument("--every", type=int, default=1, help="with --run: every n-th trajectory sample")
    a = ap.parse_args(argv)
    for name in ("radius", "spacing", "range", "azimuth_step"):
        if not getattr(a, name) > 0:
            ap.error(f"--{name.replace('_', '-')} must be positive")
    if a.sensor_offset < 0 or a.near < 0 or a.every < 1:
        ap.error("--sensor-offset and --near must be non-negative, --every at least 1")
    try:
        world = load_world(a.world)
    except (OSError, ValueError) as e:
        print(f"coverage_ceiling: {a.world}: {e}", file=sys.stderr)
        return 2
    g = world.grid
    start = start_pose(g, load_heights(g, world.yaml_path, 2.5))
    reach = reachable_free(g, start)
    total = int(reach.sum())
    if total == 0:
        print(f"coverage_ceiling: {a.world}: no free cell reachable from the start", file=sys.stderr)
        return 2
    centres = robot_centres(g, start, a.radius)
    body = within(g, centres, a.radius) & reach
    rest = reach & ~body
    where = within(g, centres, a.sensor_offset) & within(g, rest, a.near)
    points = lattice(g, where, a.spacing)
    step = math.radians(a.azimuth_step)
    t0 = time.perf_counter()
    seen = visible_from(g, points, a.range, step) & reach
    took = time.perf_counter() - t0
    area = g.resolution**2

    def share(mask: npt.NDArray[np.bool_]) -> str:
        return f"{100.0 * float((mask & reach).sum()) / total:.2f} %"

    print(f"# Coverage ceiling estimate: {a.world.name}\n")
    print(f"radius {a.radius} m, sensor offset {a.sensor_offset} m, lattice {a.spacing} m within {a.near} m,")
    print(f"range {a.range} m, rays every {a.azimuth_step} deg: {len(points)} sensor positions, {took:.0f} s\n")
    print("| area | m² | share of the coverage denominator |")
    print("| --- | --- | --- |")
    print(f"| reachable free (the denominator) | {total * area:,.0f} | 100 % |")
    print(f"| the body can cover | {body.sum() * area:,.0f} | {share(body)} |")
    print(f"| a scan sees from the lattice | {seen.sum() * area:,.0f} | {share(seen)} |")
    print(f"| **estimate: either** | {(body | seen).sum() * area:,.0f} | **{share(body | seen)}** |")
    if a.run is not None:
        try:
            sensor = trajectory_sensor(a.run / "timeline.json", a.sensor_offset, a.every)
            measured = json.loads((a.run / "metrics.json").read_text()).get("coverage")
        except (OSError, ValueError, KeyError) as e:
            print(f"coverage_ceiling: {a.run}: {e}", file=sys.stderr)
            return 2
        t0 = time.perf_counter()
        run_seen = visible_from(g, sensor, a.range, step) & reach
        took = time.perf_counter() - t0
        print(f"\nModel check, {a.run}: {len(sensor)} trajectory samples, {took:.0f} s")
        print(f"- the scan rule sees {share(run_seen)} from the run's trajectory", end="")
        print(f"; the run measured {100.0 * float(measured):.2f} %" if measured is not None else "")
    return 0


if __name__ == "__main__":
    sys.exit(main())
