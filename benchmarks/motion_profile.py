#!/usr/bin/env python3
"""Where an exploration run's simulated time went: driving, slow, or standing (issue 21, item 5).

Reads ``OUT/timeline.json`` that ``mntf explore`` writes (the robot's ground-truth trajectory,
sampled every 0.5 s simulated, and the run's coverage over time) and the reachable free area
from ``OUT/metrics.json``, and prints:

- the share of simulated time spent in each band of ground speed (the speed between two
  trajectory samples), so one sees how much the explorer's ``max_vx`` limits the run;
- the stops (consecutive samples below 0.02 m/s): how many, their total, median, 90th
  percentile and longest, and the time in stops of 10 s or more;
- per band of coverage, the simulated time and distance it took and the distance per m² newly
  covered, so one sees where exploring gets less efficient as the map grows.

    python benchmarks/motion_profile.py OUT [--bands 8]

Needs nothing but numpy; reads the files, starts no ROS process.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

import numpy as np

STOPPED = 0.02  # [m/s] below this between two samples the robot stands
LONG_STOP = 10.0  # [s]
SPEED_BANDS = (0.0, STOPPED, 0.15, 0.3, 0.45, 0.6, 0.9, np.inf)  # [m/s]


def speed_profile(t: np.ndarray, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[s], [m/s]: each sample interval's duration and ground speed."""
    dt = np.diff(t)
    keep = dt > 0
    v = np.hypot(np.diff(x), np.diff(y))[keep] / dt[keep]
    return dt[keep], v


def stops(dt: np.ndarray, v: np.ndarray) -> np.ndarray:
    """[s] the length of each run of consecutive intervals below ``STOPPED``."""
    runs: list[float] = []
    current = 0.0
    for d, s in zip(dt, v < STOPPED, strict=True):
        if s:
            current += float(d)
        elif current:
            runs.append(current)
            current = 0.0
    if current:
        runs.append(current)
    return np.asarray(runs, float)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", help="an `mntf explore` output folder (with timeline.json)")
    ap.add_argument("--bands", type=int, default=8, help="coverage bands")
    args = ap.parse_args()
    if args.bands < 1:
        ap.error(f"--bands must be at least 1, got {args.bands}")
    path = Path(args.run) / "timeline.json"
    try:
        data = json.loads(path.read_text())
        traj = np.asarray(data["trajectory"], float)
        timeline = data["timeline"]
    except (OSError, ValueError, KeyError) as exc:
        print(f"{path}: cannot read the run's timeline ({exc})", file=sys.stderr)
        return 2
    if traj.ndim != 2 or traj.shape[1] != 3 or len(traj) < 2 or not timeline:
        print(f"{path}: fewer than two trajectory samples [t, x, y] or no timeline", file=sys.stderr)
        return 2
    dt, v = speed_profile(traj[:, 0], traj[:, 1], traj[:, 2])
    total = float(dt.sum())
    print(f"{path}: {total:.0f} s simulated, {float((v * dt).sum()):.0f} m, {len(dt)} intervals")
    print("\n| ground speed [m/s] | time [s sim] | share |\n| --- | --- | --- |")
    for lo, hi in zip(SPEED_BANDS[:-1], SPEED_BANDS[1:], strict=True):
        sel = (v >= lo) & (v < hi)
        label = f"{lo:.2f} - {hi:.2f}" if np.isfinite(hi) else f">= {lo:.2f}"
        print(f"| {label} | {float(dt[sel].sum()):.0f} | {100 * float(dt[sel].sum()) / total:.1f} % |")
    moving = v >= STOPPED
    if moving.any():
        print(f"\nmean speed while moving: {float((v * dt)[moving].sum() / dt[moving].sum()):.3f} m/s")
    runs = stops(dt, v)
    if len(runs):
        long = runs[runs >= LONG_STOP]
        print(
            f"stops: {len(runs)}, {float(runs.sum()):.0f} s in all ({100 * float(runs.sum()) / total:.1f} %), "
            f"median {float(np.median(runs)):.1f} s, p90 {float(np.percentile(runs, 90)):.1f} s, "
            f"longest {float(runs.max()):.1f} s; {len(long)} of {LONG_STOP:.0f} s or more, {float(long.sum()):.0f} s"
        )
    cov = np.asarray([r["coverage"] for r in timeline], float)
    ts = np.asarray([r["sim_s"] for r in timeline], float)
    dist = np.asarray([r["distance_m"] for r in timeline], float)
    area = None  # [m^2] reachable free area, from metrics.json when the run got that far
    with contextlib.suppress(OSError, ValueError, KeyError, TypeError):
        area = float(json.loads((Path(args.run) / "metrics.json").read_text())["reachable_free_area_m2"]) or None
    edges = np.linspace(0.0, float(cov.max()), args.bands + 1)
    print("\n| coverage | time [s sim] | distance [m] | m per m² newly covered |\n| --- | --- | --- | --- |")
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        first = int(np.argmax(cov >= lo))
        last = int(np.argmax(cov >= hi)) if (cov >= hi).any() else len(cov) - 1
        per = ""
        if area is not None and hi > lo:
            per = f"{(dist[last] - dist[first]) / ((hi - lo) * area):.3f}"
        print(
            f"| {100 * lo:.1f} - {100 * hi:.1f} % | {ts[last] - ts[first]:.0f} | {dist[last] - dist[first]:.0f} | {per} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
