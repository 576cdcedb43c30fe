#!/usr/bin/env python3
"""Resident memory and CPU time of every node of the live stack while it explores a building.

Runs ``mntf explore WORLD --out OUT [EXPLORE ARGS]`` (the whole online loop: simulator,
mapper, room segmenter, trainer, planner, explorer, recorder, each its own process) and
samples, every ``--every`` seconds, the resident memory (VmRSS) and its high-water mark
(VmHWM) and the CPU time used so far of each node process it started, found by the
``__node:=NAME`` remapping on its command line among the run's descendants. Prints per node
the peak and the last sample [MB], the CPU time [s] and its share of the node's life [cores]
(the machine has 2: what the simulator, mapper, segmenter, planner, explorer and recorder take
is what the trainer does not get), and writes the series to ``OUT/memory.json`` (with the
run's own metrics.json beside it), so that memory over a long run (issue 21: the live planner
at most 1 GB however long it runs) is visible as the map grows.

    python benchmarks/live_memory.py WORLD.yaml --out OUT [--every 1.0] [-- --time-limit 600 ...]

Run from a sourced workspace; ``mntf explore`` sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
(set here too) and picks a ``ROS_DOMAIN_ID`` of its own for the run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from procstatus import cpu_seconds, status


def _descendants(root: int) -> list[int]:
    """Processes under ``root`` (from /proc's parent links)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            ppid = status(int(d.name)).get("PPid")
            if ppid is not None:
                parent[int(d.name)] = int(ppid)
    out = []
    for pid in parent:
        p = pid
        while p in parent and p != root and p > 1:
            p = parent[p]
        if p == root and pid != root:
            out.append(pid)
    return out


def _node_name(pid: int) -> str | None:
    try:
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return None
    for a in argv:
        if a.startswith(b"__node:="):
            return a.split(b"=", 1)[1].decode(errors="replace")
    return None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("world", help="map_server world YAML")
    ap.add_argument("--out", required=True, help="output folder of the run")
    ap.add_argument("--every", type=float, default=1.0, help="[s] sampling period")
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    args = ap.parse_args(argv[:cut])
    extra = argv[cut + 1 :]  # more `mntf explore` arguments, after --
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # mntf explore sets it and its own domain id too
    cmd = ["mntf", "explore", args.world, "--out", args.out, "--quiet", *extra]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=env)
    # node -> (t [s], rss, hwm [MB], cpu [s])
    series: dict[str, list[tuple[float, float, float, float]]] = {}
    try:
        while proc.poll() is None:
            now = time.monotonic() - t0
            for pid in _descendants(proc.pid):
                name = _node_name(pid)
                if name is None:
                    continue
                st = status(pid)
                cpu = cpu_seconds(pid)
                if "VmRSS" in st and not math.isnan(cpu):
                    sample = (round(now, 2), st["VmRSS"] / 1024, st["VmHWM"] / 1024, round(cpu, 2))
                    series.setdefault(name, []).append(sample)
            time.sleep(args.every)
    except KeyboardInterrupt:
        proc.terminate()
        proc.wait()
    rc = proc.returncode
    wall = time.monotonic() - t0
    summary: dict[str, Any] = {"command": cmd, "rc": rc, "wall_s": wall, "nodes": {}}
    print(f"{' '.join(cmd)}: rc {rc}, {wall:.0f} s wall")
    print("| node | samples | peak RSS [MB] | high-water mark [MB] | last RSS [MB] | CPU [s] | CPU [cores] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, s in sorted(series.items()):
        peak = max(v[1] for v in s)
        hwm = max(v[2] for v in s)
        cpu = s[-1][3]
        # Over the sampled life: the first sample finds a node already started.
        share = (cpu - s[0][3]) / (s[-1][0] - s[0][0]) if len(s) > 1 and s[-1][0] > s[0][0] else float("nan")
        summary["nodes"][name] = {
            "peak_rss_mb": peak,
            "hwm_mb": hwm,
            "last_rss_mb": s[-1][1],
            "cpu_s": cpu,
            "cpu_cores": share,
            "series": s,
        }
        print(f"| {name} | {len(s)} | {peak:.0f} | {hwm:.0f} | {s[-1][1]:.0f} | {cpu:.0f} | {share:.2f} |")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "memory.json").write_text(json.dumps(summary, indent=1))
    return 0 if rc == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
