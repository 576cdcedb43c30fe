"""``mntf bench``: the paper's Table II on a map_server world.

Samples ``--pairs`` random start-goal pairs (seeded) among the cells where the robot fits, in
the largest connected free region (so that a route exists), and plans every pair with each
planner, one after the other in this process:

- ``mntf``: the hierarchical planner core on a map bundle (``--bundle``, else one is built
  first with ``mntf bundle``'s code into ``OUT/bundle``);
- ``fmm``: scikit-fmm over the whole map from the goal, descent and shortcutting (the
  paper's FMM; its distance at the start is the geodesic every length is compared with);
- ``astar``: 8-connected grid A* with true diagonal costs (unsmoothed);
- ``rrtconnect`` / ``lazyprm``: OMPL 1.7 (10 s limit, a timeout is a failure; simplified by
  OMPL; LazyPRM keeps one roadmap over all queries, its build on warm-up queries reported
  apart), run in a child process.

Every path, whoever planned it, is validated by the same checker: it must start and end at the
pair and pass :func:`path_is_safe` (robot radius, polyline densified to a quarter cell).
Writes ``OUT/results.json``, ``OUT/results.md`` and ``OUT/paths.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mntf_bringup.commands.argtypes import non_negative, non_negative_int, positive, positive_int
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_eval.core.pairs import sample_pairs, valid_answer

PLANNERS = ("mntf", "fmm", "astar", "rrtconnect", "lazyprm")
LABELS = {"mntf": "mNTFields (this)", "fmm": "FMM", "astar": "A*", "rrtconnect": "RRTConnect", "lazyprm": "LazyPRM"}


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "bench",
        help="Table II: this planner against FMM, A*, RRTConnect and LazyPRM",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("world", help="map_server world YAML")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--bundle", default="", help="map bundle of this world (default: build one into OUT/bundle)")
    p.add_argument("--pairs", type=positive_int, default=200, help="start-goal pairs")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the pairs (and of a bundle built here)")
    p.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS, help="planners to run")
    p.add_argument(
        "--robot-radius", type=non_negative, default=ROBOT_RADIUS, help="[m] used by every planner and the checker"
    )
    p.add_argument("--min-distance", type=non_negative, default=1.0, help="[m] least straight-line start-goal distance")
    p.add_argument("--ompl-timeout", type=positive, default=10.0, help="[s] per OMPL query; over it counts as failure")
    p.add_argument(
        "--time-budget", type=positive, default=20.0, help="[s] training per subnetwork, if a bundle is built"
    )
    p.add_argument(
        "--jobs", type=positive_int, default=min(2, os.cpu_count() or 1), help="parallel training, if building"
    )
    p.add_argument("--examples", type=non_negative_int, default=4, help="pairs drawn in paths.png")
    p.set_defaults(func=run)


def _run_ompl(name: str, cmap, pairs: np.ndarray, timeout: float, seed: int) -> tuple[list[dict], float]:  # type: ignore[no-untyped-def]
    g = cmap.grid
    rng = np.random.default_rng(seed + 99)
    warm = pairs[rng.integers(len(pairs), size=min(5, len(pairs)))] if name == "lazyprm" else pairs[:0]
    with tempfile.TemporaryDirectory(prefix="mntf_ompl_") as tmp:
        inp, out = Path(tmp) / "in.npz", Path(tmp) / "out.json"
        np.savez(
            inp,
            safe=cmap.safe,
            resolution=g.resolution,
            origin=np.array([g.origin_x, g.origin_y]),
            pairs=pairs,
            planner=name,
            timeout=timeout,
            seed=seed,
            warmup=warm,
        )
        limit = (len(pairs) + len(warm)) * (timeout + 5.0) + 60.0
        proc = subprocess.run(
            [sys.executable, "-m", "mntf_bringup.commands.ompl_worker", str(inp), str(out)],
            capture_output=True,
            text=True,
            timeout=limit,
        )
        if not out.exists():
            raise RuntimeError(f"OMPL {name} worker failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
        doc = json.loads(out.read_text())
    return doc["results"], float(doc["roadmap_build_s"])


def _stats(rows: list[dict[str, Any]], pairs: int) -> dict[str, Any]:
    ok = [r for r in rows if r["ok"]]
    times = np.array([r["time_s"] for r in rows], dtype=float)
    lengths = np.array([r["length"] for r in ok], dtype=float)
    ratios = np.array([r["ratio"] for r in ok if r.get("ratio") is not None], dtype=float)

    def f(x: np.ndarray, fn) -> float | None:  # type: ignore[no-untyped-def]
        return float(fn(x)) if len(x) else None

    return {
        "pairs": pairs,
        "successes": len(ok),
        "success_rate": len(ok) / pairs if pairs else 0.0,
        "time_median_s": f(times, np.median),
        "time_mean_s": f(times, np.mean),
        "time_std_s": f(times, np.std),
        "length_mean_m": f(lengths, np.mean),
        "length_std_m": f(lengths, np.std),
        "length_ratio_median": f(ratios, np.median),
        "length_ratio_mean": f(ratios, np.mean),
    }


def run(args: argparse.Namespace) -> int:
    from mntf_common.core.world import load_world
    from mntf_planner.core.astar import plan_astar
    from mntf_planner.core.clearance import ClearanceMap, polyline_length
    from mntf_planner.core.fmm import plan_fmm
    from mntf_planner.errors import PlanningError

    world = load_world(args.world)
    grid = world.grid
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cmap = ClearanceMap(grid, args.robot_radius)
    pairs = sample_pairs(cmap, args.pairs, args.seed, args.min_distance)
    n = len(pairs)
    planners = [p for p in PLANNERS if p in args.planners]
    if "fmm" not in planners:
        planners.insert(0, "fmm")  # the geodesic reference
    results: dict[str, list[dict[str, Any]]] = {}
    extra: dict[str, dict[str, Any]] = {}
    geodesic = np.full(n, np.nan)
    paths: dict[str, list[np.ndarray | None]] = {}

    # FMM first: its geodesic is every planner's length reference.
    rows, pl = [], []
    for k, (a, b) in enumerate(pairs):
        t0 = time.perf_counter()
        try:
            gp = plan_fmm(cmap, tuple(a), tuple(b))
            path, geodesic[k] = gp.points, gp.geodesic
        except PlanningError:
            path = None
        rows.append({"time_s": time.perf_counter() - t0, "path": path})
        pl.append(path)
    results["fmm"], paths["fmm"] = rows, pl

    if "mntf" in planners:
        rows_m, pl_m, info = _run_mntf(args, world, grid, cmap, pairs)
        results["mntf"], paths["mntf"] = rows_m, pl_m
        extra["mntf"] = info
    if "astar" in planners:
        rows, pl = [], []
        for a, b in pairs:
            t0 = time.perf_counter()
            try:
                path = plan_astar(cmap, tuple(a), tuple(b))
            except PlanningError:
                path = None
            rows.append({"time_s": time.perf_counter() - t0, "path": path})
            pl.append(path)
        results["astar"], paths["astar"] = rows, pl
    for name in ("rrtconnect", "lazyprm"):
        if name not in planners:
            continue
        raw, build = _run_ompl(name, cmap, pairs, args.ompl_timeout, args.seed)
        rows, pl = [], []
        for r in raw:
            path = np.array(r["path"], dtype=np.float64) if r["ok"] else None
            rows.append({"time_s": r["time_s"], "path": path, "timeout": not r["ok"]})
            pl.append(path)
        results[name], paths[name] = rows, pl
        extra[name] = {"roadmap_build_s": build} if name == "lazyprm" else {}

    summary: dict[str, Any] = {}
    for name in planners:
        rows = results[name]
        for k, r in enumerate(rows):
            r["ok"] = valid_answer(cmap, r["path"], pairs[k, 0], pairs[k, 1])
            r["length"] = polyline_length(r["path"]) if r["ok"] else None
            g = geodesic[k]
            r["ratio"] = r["length"] / g if r["ok"] and np.isfinite(g) and g > 0 else None
        summary[name] = {**_stats(rows, n), **extra.get(name, {})}

    doc = {
        "world": world.name,
        "world_yaml": str(world.yaml_path),
        "area_m2": float((grid.data == 0).sum()) * grid.resolution**2,
        "pairs": n,
        "seed": args.seed,
        "robot_radius": args.robot_radius,
        "cpu_count": os.cpu_count(),
        "planners": summary,
        "per_pair": {name: [{k: v for k, v in r.items() if k != "path"} for r in results[name]] for name in planners},
    }
    (out / "results.json").write_text(json.dumps(doc, indent=1, default=float))
    (out / "results.md").write_text(_markdown(doc, planners))
    _figure(out / "paths.png", grid, pairs, paths, planners, args.examples, args.seed)
    print((out / "results.md").read_text())
    return 0


def _run_mntf(args, world, grid, cmap, pairs):  # type: ignore[no-untyped-def]
    from mntf_bringup.commands.bundle import build_bundle
    from mntf_planner.core.models import planner_from_bundle
    from mntf_planner.core.planner import PlannerOptions
    from mntf_planner.errors import PlanningError

    bundle = Path(args.bundle) if args.bundle else Path(args.out) / "bundle"
    build_s = None
    if not args.bundle:
        rep = build_bundle(
            world.yaml_path,
            bundle,
            time_budget=args.time_budget,
            robot_radius=args.robot_radius,
            seed=args.seed,
            jobs=args.jobs,
        )
        build_s = rep.wall_s
    t0 = time.perf_counter()
    planner, b = planner_from_bundle(bundle, PlannerOptions(robot_radius=args.robot_radius), grid)
    rm = planner.roadmap
    assert rm is not None
    load_s = time.perf_counter() - t0
    cache_mb = sum(c.nbytes for c in rm.bank.caches) / 1e6 if rm.bank is not None else 0.0
    rows, pl = [], []
    segs = fb = whole = 0
    for a, g in pairs:
        t1 = time.perf_counter()
        try:
            o = planner.plan(tuple(a), tuple(g))
            path = o.points
            segs += o.segment_count
            fb += len(o.fallback_segments)
            whole += o.planner == "fmm"
        except PlanningError:
            path = None
        rows.append({"time_s": time.perf_counter() - t1, "path": path})
        pl.append(path)
    info = {
        "bundle": str(bundle.resolve()),
        "bundle_build_s": build_s,
        "load_s": load_s,
        "subnetworks": rm.subnetworks,
        "rooms": len(set(b.room_subnet)),
        "entry_points": len(b.doors),
        "segments": segs,
        "fallback_segments": fb,
        "fallback_rate": fb / segs if segs else None,
        "whole_map_fmm_fallbacks": whole,
        "cache_mb": cache_mb,
    }
    return rows, pl, info


def _fmt(v: float | None, scale: float = 1.0, digits: int = 2) -> str:
    return "-" if v is None else f"{v * scale:.{digits}f}"


def _markdown(doc: dict[str, Any], planners: list[str]) -> str:
    s = doc["planners"]
    lines = [
        f"# Planning benchmark: {doc['world']}",
        "",
        f"{doc['pairs']} random start-goal pairs (seed {doc['seed']}), robot radius {doc['robot_radius']} m, "
        f"free area {doc['area_m2']:.0f} m², {doc['cpu_count']} CPU cores; every path checked by the same validator.",
        "",
        "| planner | success | time mean ± std [ms] | time median [ms] | length mean ± std [m] | length / FMM geodesic (median) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name in planners:
        r = s[name]
        lines.append(
            f"| {LABELS[name]} | {100 * r['success_rate']:.1f} % | {_fmt(r['time_mean_s'], 1e3, 1)} ± "
            f"{_fmt(r['time_std_s'], 1e3, 1)} | {_fmt(r['time_median_s'], 1e3, 1)} | {_fmt(r['length_mean_m'])} ± "
            f"{_fmt(r['length_std_m'])} | {_fmt(r['length_ratio_median'], 1, 3)} |"
        )
    m = s.get("mntf")
    if m:
        lines += [
            "",
            f"mNTFields: {m['subnetworks']} subnetworks over {m['rooms']} rooms; {m['fallback_segments']} of "
            f"{m['segments']} segments fell back to FMM in their room ({_fmt(m['fallback_rate'], 100, 1)} %), "
            f"{m['whole_map_fmm_fallbacks']} queries fell back to whole-map FMM; bundle loaded in "
            f"{m['load_s']:.1f} s (encoder caches {m['cache_mb']:.0f} MB).",
        ]
        if m.get("time_median_s") and s["fmm"].get("time_median_s"):
            lines.append(
                f"Median query time: {s['fmm']['time_median_s'] / m['time_median_s']:.1f}x faster than whole-map FMM."
            )
    if "lazyprm" in s:
        lines.append(
            f"LazyPRM roadmap build (5 warm-up queries, not in the table): {s['lazyprm']['roadmap_build_s']:.2f} s."
        )
    lines += ["", "![example paths](paths.png)", ""]
    return "\n".join(lines)


def _figure(path: Path, grid, pairs, paths, planners, k: int, seed: int) -> None:  # type: ignore[no-untyped-def]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed + 7)
    pick = rng.choice(len(pairs), size=min(k, len(pairs)), replace=False)
    img = np.where(grid.data >= 50, 0.0, np.where(grid.data < 0, 0.6, 1.0))
    ext = [grid.origin_x, grid.origin_x + grid.width_m, grid.origin_y, grid.origin_y + grid.height_m]
    colours = {
        "mntf": "tab:red",
        "fmm": "tab:blue",
        "astar": "tab:green",
        "rrtconnect": "tab:orange",
        "lazyprm": "tab:purple",
    }
    fig, ax = plt.subplots(figsize=(10, 10 * grid.height_m / max(grid.width_m, 1e-6) + 0.8))
    ax.imshow(img, cmap="gray", origin="lower", extent=ext, vmin=0, vmax=1)
    for name in planners:
        first = True
        for i in pick:
            p = paths[name][i]
            if p is None:
                continue
            ax.plot(
                p[:, 0],
                p[:, 1],
                color=colours[name],
                lw=1.6 if name == "mntf" else 1.0,
                label=LABELS[name] if first else None,
                alpha=0.9,
            )
            first = False
    ax.scatter(pairs[pick, 0, 0], pairs[pick, 0, 1], marker="o", c="k", s=25, label="start", zorder=5)
    ax.scatter(pairs[pick, 1, 0], pairs[pick, 1, 1], marker="*", c="k", s=60, label="goal", zorder=5)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{len(pick)} example pairs, every planner")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
