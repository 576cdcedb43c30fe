#!/usr/bin/env python3
"""Occupancy mapping speed and accuracy on this machine.

Speed: integration time of one full-resolution PandarXT-16 sweep (0.18 deg, 32,000 points)
from random poses in each world (median, p95, max). Accuracy: the simulated robot drives a
route through rooms (grid planner + pure pursuit, in the simulator core, no ROS), the mapper
integrates a sweep every 0.1 s, and the observed cells are compared with the world (free vs.
occupied-or-unknown). Also reports "broken walls": wall cells of the world that the map calls
free.

Motion distortion: the simulator casts each LiDAR column from the pose the robot had when it
fired; the drive runs at full speed (1.2 m/s, 1.5 rad/s) and every sweep is integrated twice,
deskewed (one pose per column from the odometry at the points' timestamps, as the mapper node
does) and not (the odometry at the sweep's stamp for the whole sweep). Wall smear is the
distance of mapped obstacle cells from the nearest obstacle of the world (p95, and the share
farther than one cell), and wall thickness the mapped obstacle cells per world obstacle cell
the map has observed.

    python benchmarks/mapping.py [WORLD.yaml ...] [--goals 4] [--out results.json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

from mntf_common.core.grid import GridMap
from mntf_common.core.world import load_world
from mntf_explorer.core.follower import FollowerOptions, PathFollower
from mntf_mapping.core.deskew import column_times
from mntf_mapping.core.evaluate import score_map
from mntf_mapping.core.occupancy import (
    Extrinsics,
    OccupancyMapper,
    OccupancyOptions,
    Pose2D,
    interpolate_pose,
    interpolate_poses,
)
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import PlanningError
from mntf_sim.core.heights import load_heights
from mntf_sim.core.lidar import LidarOptions, Scene, sweep
from mntf_sim.core.simulation import SimOptions, Simulation

DEFAULT = ["ipa_Freiburg52_scan", "ipa_lab_c_scan", "ipa_office_d", "kth_50052751"]


def run(world_path: str, goals: int, seed: int) -> dict[str, object]:
    w = load_world(world_path)
    scene = Scene(w.grid, load_heights(w.grid, w.yaml_path, 2.5))
    lidar = LidarOptions()
    ext = Extrinsics(lidar.mount_x, lidar.mount_y, lidar.mount_z, lidar.mount_yaw)
    rng = np.random.default_rng(seed)
    speeds: list[tuple[float, float]] = []
    # Speed: full-resolution sweeps from random open poses.
    edt = ndimage.distance_transform_edt(w.grid.data == 0) * w.grid.resolution
    cells = np.argwhere(edt > 0.5)
    mapper = OccupancyMapper(OccupancyOptions())
    times = []
    for _ in range(20):
        r, c = cells[rng.integers(len(cells))]
        x, y = (float(v) for v in w.grid.cell_to_world(r, c))
        pts = sweep(scene, (x, y, float(rng.uniform(-math.pi, math.pi))), lidar, 0.0, rng)
        xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float32)
        t0 = time.perf_counter()
        mapper.integrate(xyz, lidar.columns, Pose2D(x, y, 0.0), ext)
        times.append(time.perf_counter() - t0)
    # Accuracy: a drive through rooms, from the most open cell of the largest connected area.
    planner = Planner(PlannerOptions(robot_radius=0.45))
    planner.set_map(w.grid)
    comp, _ = ndimage.label(planner.clearance().safe)
    largest = comp == np.argmax(np.bincount(comp.ravel())[1:]) + 1
    safe = np.argwhere(largest)
    sr, sc = np.unravel_index(int(np.argmax(np.where(largest, edt, 0))), edt.shape)
    start = tuple(float(v) for v in w.grid.cell_to_world(sr, sc))
    sim = Simulation(scene, SimOptions(lidar=lidar), start=(start[0], start[1], 0.0))
    mapper = OccupancyMapper(OccupancyOptions())  # deskewed
    plain = OccupancyMapper(OccupancyOptions())  # one pose per sweep
    odometry: list[tuple[float, Pose2D]] = []
    reached = 0
    for _ in range(goals):
        s = sim.body.state
        for _attempt in range(50):
            g = tuple(float(v) for v in w.grid.cell_to_world(*safe[rng.integers(len(safe))]))
            if math.hypot(g[0] - s.x, g[1] - s.y) < 6:
                continue
            try:
                path = planner.plan((s.x, s.y), g).points  # type: ignore[arg-type]
                break
            except PlanningError:
                continue
        else:
            continue
        follower = PathFollower(path, FollowerOptions(max_vx=1.2, max_wz=1.5))
        for _step in range(int(120 * sim.opts.physics_rate)):
            st = sim.body.state
            cmd = follower.command(st.x, st.y, st.yaw)
            if cmd.done:
                reached += 1
                break
            sim.body.command(cmd.vx, 0.0, cmd.wz)
            due = sim.step()
            b = sim.body.state
            odometry.append((sim.time, Pose2D(b.x, b.y, b.yaw)))
            del odometry[:-200]
            if due:
                pts = sim.sweep()
                xyz = np.column_stack([pts["x"], pts["y"], pts["z"]]).astype(np.float32)
                stamp = sim.sweep_start
                at_stamp = interpolate_pose(odometry, stamp)
                col_t = column_times(pts["timestamp"], lidar.columns, stamp)
                per_column = interpolate_poses(odometry, col_t) if col_t is not None else None
                if at_stamp is None or per_column is None:
                    continue  # the first sweep: no odometry before it
                mapper.integrate(xyz, lidar.columns, per_column, ext)
                plain.integrate(xyz, lidar.columns, at_stamp, ext)
                speeds.append((abs(cmd.vx), abs(cmd.wz)))
    sc = score_map(mapper.grid(), w.grid)
    score, observed, broken = sc.agreement, sc.observed, sc.broken_walls
    sc_plain = score_map(plain.grid(), w.grid)
    solid = (w.grid.data >= 50) | (scene.heights > 0)  # walls and the furniture the LiDAR sees
    smear, smear_plain = _smear(mapper.grid(), w.grid, solid), _smear(plain.grid(), w.grid, solid)
    t = np.array(times)
    sp = np.array(speeds) if speeds else np.zeros((1, 2))
    return {
        "world": w.name,
        "sweep_ms_median": float(np.median(t) * 1e3),
        "sweep_ms_p95": float(np.percentile(t, 95) * 1e3),
        "sweep_ms_max": float(t.max() * 1e3),
        "agreement": score,
        "observed_m2": observed * w.grid.resolution**2,
        "broken_wall_cells": broken,
        "goals_reached": reached,
        "sweeps": mapper.sweeps,
        "collisions": sim.body.collisions,
        "vx_mean": float(sp[:, 0].mean()),
        "wz_p90": float(np.percentile(sp[:, 1], 90)),
        "deskewed": smear,
        "not_deskewed": {
            **smear_plain,
            "agreement": sc_plain.agreement,
            "broken_wall_cells": sc_plain.broken_walls,
        },
    }


def _smear(mapped: GridMap, world: GridMap, solid: np.ndarray) -> dict[str, float]:
    """How far mapped obstacles lie from the world's (``solid``: its obstacle cells), and how
    thick mapped walls are."""
    res = world.resolution
    dist = ndimage.distance_transform_edt(~solid) * res  # [m] to the nearest world obstacle
    r, c = np.nonzero(mapped.data == 100)
    xs, ys = mapped.cell_to_world(r, c)
    wr = np.floor((np.asarray(ys) - world.origin_y) / res).astype(int)
    wc = np.floor((np.asarray(xs) - world.origin_x) / res).astype(int)
    inside = (wr >= 0) & (wr < world.data.shape[0]) & (wc >= 0) & (wc < world.data.shape[1])
    d = dist[wr[inside], wc[inside]]
    observed_solid = 0
    if len(d):
        hit = np.zeros_like(solid)
        hit[wr[inside], wc[inside]] = True
        observed_solid = int((ndimage.binary_dilation(hit, iterations=1) & solid).sum())
    return {
        "smear_p95_cm": float(np.percentile(d, 95) * 100) if len(d) else 0.0,
        "beyond_one_cell_pct": float((d > res * 1.01).mean() * 100) if len(d) else 0.0,
        "thickness_ratio": float(len(d) / max(observed_solid, 1)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("worlds", nargs="*")
    ap.add_argument("--goals", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="")
    args = ap.parse_args()
    worlds = args.worlds or [
        str(Path(__file__).resolve().parents[2] / "shared" / "worlds" / f"{n}.yaml") for n in DEFAULT
    ]
    rows = [run(w, args.goals, args.seed) for w in worlds]
    print(
        f"{'world':22s} {'ms med':>7s} {'ms p95':>7s} {'ms max':>7s} {'agree':>7s} {'obs m2':>7s} {'broken':>6s} {'goals':>5s}"
    )
    for r in rows:
        print(
            f"{r['world']:22s} {r['sweep_ms_median']:7.1f} {r['sweep_ms_p95']:7.1f} {r['sweep_ms_max']:7.1f} "
            f"{r['agreement'] * 100:6.2f}% {r['observed_m2']:7.0f} {r['broken_wall_cells']:6d} {r['goals_reached']:5d}"
        )
    print("\nfull speed (mean vx, p90 |wz|), deskewed vs not: agreement, smear p95, beyond 1 cell, thickness")
    for r in rows:
        d, n = r["deskewed"], r["not_deskewed"]
        print(
            f"{r['world']:22s} {r['vx_mean']:.2f} m/s {r['wz_p90']:.2f} rad/s | "
            f"{r['agreement'] * 100:6.2f}% vs {n['agreement'] * 100:6.2f}% | "
            f"{d['smear_p95_cm']:5.1f} vs {n['smear_p95_cm']:5.1f} cm | "
            f"{d['beyond_one_cell_pct']:5.1f} vs {n['beyond_one_cell_pct']:5.1f} % | "
            f"{d['thickness_ratio']:.2f} vs {n['thickness_ratio']:.2f}"
        )
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
