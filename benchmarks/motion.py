#!/usr/bin/env python3
"""How a recorded exploration moved: distance, time standing still, and the gaps in /cmd_vel.

Reads the bag ``mntf explore`` records (OUT/bag, or an unfinished OUT/bag.recording) and
prints per bag, on the bag's clock (receive time; simulated time under ``use_sim_time``):

- the distance the body travelled (``/sim/status`` ground truth) and its mean speed;
- the share of time in 10 s windows with less than 0.2 m of travel (standing still);
- the gaps between consecutive ``/cmd_vel`` messages longer than ``--timeout`` (the
  simulator's ``cmd_timeout``, which stops the body when commands stop coming; the B1's
  controller does the same), counted and summed: a controller held back by other work in its
  process shows here as many short gaps while a path is followed.

    python benchmarks/motion.py OUT/bag [OUT2/bag ...] [--timeout 0.3] [--until SECONDS]

``--until``: only the bag's first SECONDS (to compare runs of different lengths).

Run from a sourced workspace (the bag reader and message types are the product's).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def motion(bag: str, timeout: float, until: float = float("inf")) -> dict[str, float]:
    from rclpy.serialization import deserialize_message

    from mntf_msgs.msg import SimStatus
    from mntf_sim.core.bag import BagReader

    cmd: list[float] = []
    track: list[tuple[float, float, float]] = []
    start: float | None = None
    with BagReader(bag) as reader:
        for m in reader.messages(["/cmd_vel", "/sim/status"]):
            t = m.timestamp * 1e-9
            start = t if start is None else start
            if t - start > until:
                break  # the reader yields in receive-time order
            if m.topic == "/cmd_vel":
                cmd.append(t)
            else:
                s = deserialize_message(m.data, SimStatus)
                track.append((t, s.ground_truth.position.x, s.ground_truth.position.y))
    if len(track) < 2:
        raise SystemExit(f"{bag}: no /sim/status to measure")
    p = np.array(track)
    step = np.hypot(*np.diff(p[:, 1:], axis=0).T)
    span = float(p[-1, 0] - p[0, 0])
    edges = np.arange(p[0, 0], p[-1, 0], 10.0)
    window = np.add.reduceat(np.r_[step, 0.0], np.searchsorted(p[:, 0], edges))[: len(edges)]
    gaps = np.diff(np.array(cmd)) if len(cmd) > 1 else np.zeros(0)
    long = gaps[gaps > timeout]
    return {
        "span_s": span,
        "distance_m": float(step.sum()),
        "speed_m_s": float(step.sum()) / span if span > 0 else 0.0,
        "still_fraction": float((window < 0.2).mean()) if len(window) else 0.0,
        "cmd_messages": float(len(cmd)),
        "gaps_over_timeout": float(len(long)),
        "gap_time_s": float(long.sum()),
        "gaps_0_3_to_2_s": float(((gaps > timeout) & (gaps <= 2.0)).sum()),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="+", help="rosbag2 directories or MCAP files of `mntf explore` runs")
    ap.add_argument("--timeout", type=float, default=0.3, help="[s] the controller's command timeout")
    ap.add_argument("--until", type=float, default=float("inf"), help="[s] only the bag's first seconds")
    args = ap.parse_args()
    print(
        "| bag | time [s] | distance [m] | speed [m/s] | standing still | /cmd_vel | gaps > timeout "
        "| of them up to 2 s | time in gaps [s] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for bag in args.bags:
        m = motion(bag, args.timeout, args.until)
        print(
            f"| {bag} | {m['span_s']:.0f} | {m['distance_m']:.0f} | {m['speed_m_s']:.3f} "
            f"| {100 * m['still_fraction']:.0f} % | {m['cmd_messages']:.0f} | {m['gaps_over_timeout']:.0f} "
            f"| {m['gaps_0_3_to_2_s']:.0f} | {m['gap_time_s']:.0f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
