#!/usr/bin/env python3
"""Simulator throughput on this machine: LiDAR sweeps per second and real-time factor.

For each azimuth step (0.18 deg is the real PandarXT-16 at 10 Hz, 32,000 points), runs the
simulator core (body physics at 50 Hz + a sweep every 0.1 s simulated) as fast as it can on a
world while driving a fixed circle, and reports sweeps per wall second, the time per sweep
(median, p95), and the real-time factor (simulated s per wall s; >= 1 means it keeps up with
the real sensor). Also times the message conversion (structured array -> PointCloud2).

    python benchmarks/sim_throughput.py [WORLD.yaml ...] [--seconds 10] [--out results.json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def run(world_path: str, step_deg: float, sim_seconds: float) -> dict[str, float]:
    from mntf_common.core.world import load_world
    from mntf_sim.core.heights import load_heights
    from mntf_sim.core.lidar import LidarOptions, Scene
    from mntf_sim.core.simulation import SimOptions, Simulation

    w = load_world(world_path)
    scene = Scene(w.grid, load_heights(w.grid, w.yaml_path, 2.5))
    sim = Simulation(scene, SimOptions(lidar=LidarOptions(azimuth_step_deg=step_deg)))
    sweep_times = []
    t0 = time.perf_counter()
    n_steps = int(sim_seconds * sim.opts.physics_rate)
    for _ in range(n_steps):
        sim.body.command(0.6, 0.0, 0.4)
        if sim.step():
            ts = time.perf_counter()
            pts = sim.sweep()
            sweep_times.append(time.perf_counter() - ts)
    wall = time.perf_counter() - t0
    from builtin_interfaces.msg import Time

    from mntf_sim.conversions import cloud_to_msg

    tc = time.perf_counter()
    for _ in range(10):
        cloud_to_msg(pts, Time(), "hesai_lidar")
    conv = (time.perf_counter() - tc) / 10
    st = np.array(sweep_times)
    return {
        "world": Path(world_path).stem,
        "azimuth_step_deg": step_deg,
        "points_per_sweep": int(len(pts)),
        "sweeps": len(st),
        "sweeps_per_s": len(st) / wall,
        "sweep_ms_median": float(np.median(st) * 1e3),
        "sweep_ms_p95": float(np.percentile(st, 95) * 1e3),
        "to_msg_ms": conv * 1e3,
        "real_time_factor": (sim.time - sim.t0) / wall,
        "collisions": sim.body.collisions,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("worlds", nargs="*", help="map_server worlds (default: the bundled world)")
    ap.add_argument("--steps", type=float, nargs="+", default=[0.18, 1.0], help="azimuth steps [deg]")
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--out", default="", help="also write the results as JSON")
    args = ap.parse_args()
    worlds = args.worlds
    if not worlds:
        from mntf_bringup import paths

        worlds = [str(paths.default_world())]
    rows = [run(w, s, args.seconds) for w in worlds for s in args.steps]
    print(
        f"{'world':24s} {'step':>6s} {'points':>7s} {'sweeps/s':>9s} {'ms med':>7s} {'ms p95':>7s} {'to_msg':>7s} {'RTF':>6s}"
    )
    for r in rows:
        print(
            f"{r['world']:24s} {r['azimuth_step_deg']:6.2f} {r['points_per_sweep']:7d} {r['sweeps_per_s']:9.1f} "
            f"{r['sweep_ms_median']:7.1f} {r['sweep_ms_p95']:7.1f} {r['to_msg_ms']:7.2f} {r['real_time_factor']:6.2f}"
        )
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
