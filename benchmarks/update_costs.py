#!/usr/bin/env python3
"""What one map update costs each node of the live stack as the map grows (issue 21, item 5).

Reads the bag ``mntf explore`` records (OUT/bag, or an unfinished OUT/bag.recording): ``/map``
gives the known free area over time, ``/diagnostics`` each node's cost of its latest map update,
reported once a second with a running count of updates:

- room_segmenter: ``segmentation_s``, one re-segmentation, doorways, graph and subnetworks
  (paper Sec. IV.A), counted by ``updates``;
- trainer: ``map_update_s``, taking in one map (each network's domain checked against it, reset
  or kept; Sec. IV.B), counted by ``map_updates``;
- planner: ``roadmap_build_s``, one roadmap rebuilt from the live inputs, counted by
  ``roadmap_builds``.

An update is taken once, when its count first appears; updates that came and went within one
diagnostics period are not seen (the table says how many were seen of how many there were).
Prints one row per band of known free area: the updates seen there, median and worst per node,
then the planner's last counts of its grid work (requests, whole-map solves, answers shared
from one, requests its start's reach refused with no solve) and its resident high-water mark.

    python benchmarks/update_costs.py OUT/bag [--bands 8]

Run from a sourced workspace (the bag reader and message types are the product's).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import numpy as np

# node -> (diagnostics item, the cost key, the count key)
COSTS = {
    "room_segmenter": ("room_segmenter: segmentation", "segmentation_s", "updates"),
    "trainer": ("trainer: training", "map_update_s", "map_updates"),
    "planner": ("planner: planning", "roadmap_build_s", "roadmap_builds"),
}


@dataclass(frozen=True)
class Update:
    node: str
    t: float  # [s] bag time since the first message
    area: float  # [m^2] known free area of the latest /map then
    cost: float  # [s]


PLANNER_WORK = (
    "requests",
    "whole_map_solves",
    "whole_map_solves_shared",
    "whole_map_refusals",
    "grid_box_solves",
    "grid_coarse_solves",
    "grid_coarse_misses",
    "resident_peak_mb",
)


def read_updates(bag: str, planner: dict[str, str] | None = None) -> tuple[list[Update], dict[str, int]]:
    """The updates seen in a bag, and per node how many there were in all (the last count);
    ``planner`` receives the planner's last values of ``PLANNER_WORK``."""
    from diagnostic_msgs.msg import DiagnosticArray
    from nav_msgs.msg import OccupancyGrid
    from rclpy.serialization import deserialize_message

    from mntf_sim.core.bag import BagReader

    by_item = {item: (node, cost, count) for node, (item, cost, count) in COSTS.items()}
    last: dict[str, int] = {}  # node -> its latest count
    before: dict[str, int] = {}  # node -> updates made by its earlier lives (restarted nodes)
    out: list[Update] = []
    area, start = 0.0, None
    with BagReader(bag) as reader:
        for m in reader.messages(["/map", "/diagnostics"]):
            t = m.timestamp * 1e-9
            start = t if start is None else start
            if m.topic == "/map":
                g = deserialize_message(m.data, OccupancyGrid)
                free = np.count_nonzero(np.frombuffer(bytes(g.data), dtype=np.int8) == 0)
                area = free * g.info.resolution**2
                continue
            for s in deserialize_message(m.data, DiagnosticArray).status:
                if s.name not in by_item:
                    continue
                node, cost_key, count_key = by_item[s.name]
                values = {kv.key: kv.value for kv in s.values}
                if node == "planner" and planner is not None:
                    planner.update({k: values[k] for k in PLANNER_WORK if k in values})
                try:
                    n, cost = int(values[count_key]), float(values[cost_key])
                except (KeyError, ValueError):
                    continue  # "none yet", or a bag from before these keys
                if n != last.get(node, 0):
                    if n < last.get(node, 0):  # restarted by the supervisor: counts anew
                        before[node] = before.get(node, 0) + last[node]
                    last[node] = n
                    out.append(Update(node, t - start, area, cost))
    return out, {node: before.get(node, 0) + n for node, n in last.items()}


def table(updates: list[Update], totals: dict[str, int], bands: int) -> list[str]:
    if not updates:
        return ["no update costs in this bag (recorded before /diagnostics was, or no map)"]
    top = max(u.area for u in updates)
    edges = np.linspace(0.0, top, bands + 1)
    nodes = [n for n in COSTS if n in totals]
    head = "| known free [m²] | " + " | ".join(f"{n} seen, median / worst [s]" for n in nodes) + " |"
    lines = [head, "| --- |" + " --- |" * len(nodes)]
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        cells = []
        for n in nodes:
            c = np.array([u.cost for u in updates if u.node == n and lo <= u.area and (u.area < hi or hi == top)])
            cells.append(f"{len(c)}, {np.median(c):.3f} / {c.max():.3f}" if len(c) else "0")
        lines.append(f"| {lo:,.0f}-{hi:,.0f} | " + " | ".join(cells) + " |")
    seen = {n: sum(u.node == n for u in updates) for n in nodes}
    lines.append("")
    lines.append(
        "updates seen / made: "
        + ", ".join(f"{n} {seen[n]}/{totals[n]}" for n in nodes)
        + "; time in updates seen: "
        + ", ".join(f"{n} {sum(u.cost for u in updates if u.node == n):.1f} s" for n in nodes)
    )
    return lines


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bags", nargs="+", help="rosbag2 directories or MCAP files of `mntf explore` runs")
    ap.add_argument("--bands", type=int, default=8, help="bands of known free area")
    args = ap.parse_args()
    if args.bands < 1:
        ap.error("--bands must be at least 1")
    for bag in args.bags:
        work: dict[str, str] = {}
        updates, totals = read_updates(bag, work)
        print(f"## {bag}")
        print("\n".join(table(updates, totals, args.bands)))
        if work:
            print("planner's last counts: " + ", ".join(f"{k} {work[k]}" for k in PLANNER_WORK if k in work))
    return 0


if __name__ == "__main__":
    sys.exit(main())
