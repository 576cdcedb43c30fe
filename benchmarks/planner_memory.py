#!/usr/bin/env python3
"""Served bundle: planner memory, load time, query time and path length per cache setting.

For each ``RESOLUTION:DTYPE[:BUDGET]`` setting a fresh process loads the bundle into a
Planner the way the planner node does (lazy encoder caches in a pool of ``BUDGET`` MB, default
the planner's; 0 builds every cache at load; roadmap built, from the bundle's stored segments
when it has them), then plans ``--pairs`` random start-goal pairs (seed ``--seed``, the pairs
of ``mntf bench``). Each process reports its resident memory after loading, after the queries
and its peak [MB], the caches' bytes held after loading and after the queries, how many tiles
the queries built, the load time, median query time, how many answers were valid and how many
were neural only (no FMM segment). Path lengths are compared pair by pair with the first
setting's.

    python benchmarks/planner_memory.py B [B ...] [--settings 0.10:float16 0.10:float16:0 ...]
    python benchmarks/planner_memory.py B --paired 0.10:float16:0 0.10:float16 [--warm]

``--paired A B`` loads both settings in one process and plans each pair with A then B, so that
the machine's drift cancels: it prints both medians and the median of the per-pair ratios B/A.

``B`` is a bundle directory (``mntf bundle W.yaml --out B``). Run from a sourced workspace.
Memory is read from /proc/self/status (VmRSS, VmHWM), so the figures include Python, torch
and the map, as a planner process would hold them.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from procstatus import memory_mb


def child(
    bundle: str,
    resolution: float,
    dtype: str,
    budget: float | None,
    pairs: int,
    seed: int,
    min_distance: float,
    warm: bool,
) -> dict[str, Any]:
    import numpy as np
    import torch

    from mntf_eval.core.pairs import sample_pairs, valid_answer
    from mntf_fields.core.cache import CacheOptions, LazyCache
    from mntf_planner.core.clearance import ClearanceMap
    from mntf_planner.core.models import planner_from_bundle
    from mntf_planner.core.planner import PlannerOptions
    from mntf_planner.errors import PlanningError

    torch.set_num_threads(1)
    rss0 = memory_mb("VmRSS")
    t0 = time.perf_counter()
    opts = CacheOptions(resolution, dtype) if budget is None else CacheOptions(resolution, dtype, budget)
    planner, b = planner_from_bundle(bundle, PlannerOptions(), cache=opts)
    load_s = time.perf_counter() - t0
    rm = planner.roadmap
    assert rm is not None
    rss_loaded = memory_mb("VmRSS")
    cache_loaded = rm.bank.nbytes if rm.bank is not None else 0
    pools = {id(c.pool): c.pool for c in (rm.bank.caches if rm.bank is not None else ()) if isinstance(c, LazyCache)}
    t1 = time.perf_counter()
    if warm:  # as the planner node does after loading, before the queries
        for c in rm.bank.caches if rm.bank is not None else ():
            if isinstance(c, LazyCache):
                c.pool.warm([c])
    warm_s = time.perf_counter() - t1
    built0 = sum(p.builds for p in pools.values())
    cmap = ClearanceMap(b.grid, PlannerOptions().robot_radius)
    pts = sample_pairs(cmap, pairs, seed, min_distance)
    times: list[float] = []
    lengths: list[float | None] = []
    valid: list[bool] = []
    neural: list[bool] = []
    for a, g in pts:
        t1 = time.perf_counter()
        try:
            o = planner.plan((float(a[0]), float(a[1])), (float(g[0]), float(g[1])))
        except PlanningError:
            times.append(time.perf_counter() - t1)
            lengths.append(None)
            valid.append(False)
            neural.append(False)
            continue
        times.append(time.perf_counter() - t1)
        lengths.append(o.length)
        valid.append(valid_answer(cmap, o.points, a, g))
        neural.append(o.planner == "mntf" and not o.fallback_segments)
    free_m2 = float((b.grid.data == 0).sum()) * b.grid.resolution**2
    return {
        "bundle": str(Path(bundle).resolve()),
        "resolution": resolution,
        "dtype": dtype,
        "free_m2": free_m2,
        "subnetworks": rm.subnetworks,
        "load_s": load_s,
        "warm_s": warm_s,
        "budget_mb": opts.budget_mb,
        "stored_segments": b.segments is not None,
        "cache_mb": cache_loaded / 1e6,
        "cache_end_mb": (rm.bank.nbytes if rm.bank is not None else 0) / 1e6,
        "tables_built_by_queries": sum(p.builds for p in pools.values()) - built0,
        "rss_start_mb": rss0,
        "rss_loaded_mb": rss_loaded,
        "rss_end_mb": memory_mb("VmRSS"),
        "rss_peak_mb": memory_mb("VmHWM"),
        "query_median_ms": 1e3 * float(np.median(times)),
        "valid": int(sum(valid)),
        "neural_only": int(sum(neural)),
        "pairs": len(pts),
        "lengths": lengths,
    }


def _options(setting: str) -> Any:
    from mntf_fields.core.cache import CacheOptions

    res, dtype, *budget = setting.split(":")
    return CacheOptions(float(res), dtype, float(budget[0])) if budget else CacheOptions(float(res), dtype)


def paired(bundle: str, a: str, b: str, pairs: int, seed: int, min_distance: float, warm: bool) -> dict[str, Any]:
    import numpy as np
    import torch

    from mntf_eval.core.pairs import sample_pairs
    from mntf_fields.core.cache import LazyCache
    from mntf_planner.core.clearance import ClearanceMap
    from mntf_planner.core.models import planner_from_bundle
    from mntf_planner.core.planner import PlannerOptions
    from mntf_planner.errors import PlanningError

    torch.set_num_threads(1)
    planners = []
    for setting in (a, b):
        planner, content = planner_from_bundle(bundle, PlannerOptions(), cache=_options(setting))
        rm = planner.roadmap
        if warm and rm is not None and rm.bank is not None:
            for c in rm.bank.caches:
                if isinstance(c, LazyCache):
                    c.pool.warm([c])
        planners.append(planner)
    times: list[list[float]] = [[], []]
    for s, g in sample_pairs(ClearanceMap(content.grid, PlannerOptions().robot_radius), pairs, seed, min_distance):
        for k, planner in enumerate(planners):
            t0 = time.perf_counter()
            with contextlib.suppress(PlanningError):
                planner.plan((float(s[0]), float(s[1])), (float(g[0]), float(g[1])))
            times[k].append(time.perf_counter() - t0)
    ta, tb = np.array(times[0]), np.array(times[1])
    return {
        "median_a_ms": 1e3 * float(np.median(ta)),
        "median_b_ms": 1e3 * float(np.median(tb)),
        "ratio_median": float(np.median(tb / ta)),
        "pairs": len(ta),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("bundles", nargs="*", help="bundle directories")
    ap.add_argument(
        "--settings",
        nargs="+",
        default=["0.10:float16:0", "0.10:float16"],
        help="cache RESOLUTION[m]:DTYPE[:BUDGET[MB]] settings; the first is the reference for path lengths",
    )
    ap.add_argument("--pairs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--min-distance", type=float, default=1.0, help="[m]")
    ap.add_argument("--out", default="", help="write the rows as JSON here")
    ap.add_argument("--warm", action="store_true", help="fill the cache pool after loading, as the planner node does")
    ap.add_argument("--paired", nargs=2, metavar=("A", "B"), help="time settings A and B pair by pair in one process")
    ap.add_argument("--child", nargs=2, metavar=("BUNDLE", "SETTING"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.paired:
        if len(args.bundles) != 1:
            ap.error("--paired takes one bundle")
        r = paired(args.bundles[0], *args.paired, args.pairs, args.seed, args.min_distance, args.warm)
        print(
            f"{Path(args.bundles[0]).name}: {args.paired[0]} {r['median_a_ms']:.2f} ms, {args.paired[1]} "
            f"{r['median_b_ms']:.2f} ms median over {r['pairs']} pairs; per-pair ratio B/A median {r['ratio_median']:.3f}"
        )
        return 0
    if args.child:
        res, dtype, *budget = args.child[1].split(":")
        row = child(
            args.child[0],
            float(res),
            dtype,
            float(budget[0]) if budget else None,
            args.pairs,
            args.seed,
            args.min_distance,
            args.warm,
        )
        print(json.dumps(row))
        return 0
    if not args.bundles:
        ap.error("name at least one bundle directory")
    rows: list[dict[str, Any]] = []
    print(
        "| bundle | free [m²] | nets | setting | stored segments | load [s] | warm [s] | caches loaded / end [MB] "
        "| tiles built by queries | RSS loaded / end / peak [MB] "
        "| query p50 [ms] | valid | neural only | length vs first (median, max) |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for bundle in args.bundles:
        ref: list[float | None] | None = None
        for setting in args.settings:
            cmd = [sys.executable, __file__, "--child", bundle, setting, "--pairs", str(args.pairs)]
            cmd += ["--seed", str(args.seed), "--min-distance", str(args.min_distance)]
            cmd += ["--warm"] if args.warm else []
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            row = json.loads(out.strip().splitlines()[-1])
            lengths = row["lengths"]
            if ref is None:
                ref = lengths
            ratios = sorted(x / r for x, r in zip(lengths, ref, strict=True) if x is not None and r)
            row["length_ratio_median"] = ratios[len(ratios) // 2] if ratios else None
            row["length_ratio_max"] = ratios[-1] if ratios else None
            rows.append(row)
            lr = "-" if not ratios else f"{row['length_ratio_median']:.3f}, {row['length_ratio_max']:.3f}"
            print(
                f"| {Path(bundle).name} | {row['free_m2']:.0f} | {row['subnetworks']} | {setting} "
                f"| {'yes' if row['stored_segments'] else 'no'} | {row['load_s']:.1f} | {row['warm_s']:.1f} "
                f"| {row['cache_mb']:.0f} / {row['cache_end_mb']:.0f} | {row['tables_built_by_queries']} "
                f"| {row['rss_loaded_mb']:.0f} / {row['rss_end_mb']:.0f} / {row['rss_peak_mb']:.0f} "
                f"| {row['query_median_ms']:.2f} | {row['valid']}/{row['pairs']} | {row['neural_only']}/{row['pairs']} "
                f"| {lr} |",
                flush=True,
            )
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
