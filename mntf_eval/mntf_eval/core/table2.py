"""The paper's Table II (Sec. V.C): this planner against FMM, A*, RRTConnect and LazyPRM.

Plans ``pairs`` random start-goal pairs (seeded; cells where the robot fits, in the largest
connected free region, so that a route exists) with each planner, one after the other:

- ``mntf``: the hierarchical planner core on a map bundle (given, else one is built first by
  :func:`mntf_planner.offline.build_bundle` into ``OUT/bundle``);
- ``fmm``: scikit-fmm over the whole map from the goal, descent and shortcutting (the
  paper's FMM; its distance at the start is the geodesic every length is compared with);
- ``astar``: 8-connected grid A* with true diagonal costs (unsmoothed);
- ``rrtconnect`` / ``lazyprm``: OMPL 1.7 (a timeout is a failure; simplified by OMPL;
  LazyPRM keeps one roadmap over all queries, its build on warm-up queries reported apart),
  run in a child process (:mod:`mntf_eval.ompl_worker`).

Every path, whoever planned it, is validated by the same checker: it must start and end at the
pair and pass :func:`path_is_safe` (robot radius, polyline densified to a quarter cell).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_eval.core.pairs import sample_pairs, valid_answer
from mntf_planner.core.clearance import ClearanceMap, polyline_length
from mntf_planner.errors import PlanningError

Polyline = npt.NDArray[np.float64]  # an (n, 2) polyline [m]

PLANNERS = ("mntf", "fmm", "astar", "rrtconnect", "lazyprm")
LABELS = {"mntf": "mNTFields (this)", "fmm": "FMM", "astar": "A*", "rrtconnect": "RRTConnect", "lazyprm": "LazyPRM"}


@dataclass(frozen=True)
class Table2Options:
    """One Table II run; saved in its results."""

    pairs: int = 200  # start-goal pairs
    seed: int = 0  # seed of the pairs (and of a bundle built here)
    planners: tuple[str, ...] = PLANNERS
    robot_radius: float = ROBOT_RADIUS  # [m] used by every planner and the checker
    min_distance: float = 1.0  # [m] least straight-line start-goal distance
    ompl_timeout: float = 10.0  # [s] per OMPL query; over it counts as failure
    time_budget: float = 20.0  # [s] training per subnetwork, if a bundle is built
    jobs: int = 1  # parallel training, if a bundle is built


@dataclass(frozen=True)
class Table2Result:
    """A run's document (``results.json``) and every planner's paths (for figures)."""

    doc: dict[str, Any]
    pairs: npt.NDArray[np.float64]  # (n, 2, 2): start and goal [m] of each pair
    paths: dict[str, list[Polyline | None]]  # planner -> path per pair (None: no valid answer)
    planners: list[str]


def _run_ompl(
    name: str, cmap: ClearanceMap, pairs: npt.NDArray[np.float64], timeout: float, seed: int
) -> tuple[list[dict[str, Any]], float]:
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
            [sys.executable, "-m", "mntf_eval.ompl_worker", str(inp), str(out)],
            capture_output=True,
            text=True,
            timeout=limit,
        )
        if not out.exists():
            raise RuntimeError(f"OMPL {name} worker failed (exit {proc.returncode}): {proc.stderr[-2000:]}")
        doc = json.loads(out.read_text())
    return list(doc["results"]), float(doc["roadmap_build_s"])


def _stats(rows: list[dict[str, Any]], pairs: int) -> dict[str, Any]:
    ok = [r for r in rows if r["ok"]]
    times = np.array([r["time_s"] for r in rows], dtype=float)
    lengths = np.array([r["length"] for r in ok], dtype=float)
    ratios = np.array([r["ratio"] for r in ok if r.get("ratio") is not None], dtype=float)

    def f(x: npt.NDArray[np.float64], fn: Callable[[npt.NDArray[np.float64]], Any]) -> float | None:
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


def _timed(plan: Callable[[], Polyline | None]) -> tuple[dict[str, Any], Polyline | None]:
    t0 = time.perf_counter()
    path = plan()
    return {"time_s": time.perf_counter() - t0, "path": path}, path


def run_table2(
    world_yaml: str | os.PathLike[str], out: str | os.PathLike[str], opts: Table2Options, bundle: str = ""
) -> Table2Result:
    """Plan every pair with every planner of ``opts`` on ``world_yaml``; ``bundle`` is the
    world's map bundle for ``mntf`` (empty: build one into ``out/bundle``)."""
    from mntf_common.core.world import load_world
    from mntf_planner.core.astar import plan_astar
    from mntf_planner.core.fmm import plan_fmm

    world = load_world(world_yaml)
    grid = world.grid
    cmap = ClearanceMap(grid, opts.robot_radius)
    pairs = sample_pairs(cmap, opts.pairs, opts.seed, opts.min_distance)
    n = len(pairs)
    planners = [p for p in PLANNERS if p in opts.planners]
    if "fmm" not in planners:
        planners.insert(0, "fmm")  # the geodesic reference
    results: dict[str, list[dict[str, Any]]] = {}
    extra: dict[str, dict[str, Any]] = {}
    geodesic = np.full(n, np.nan)
    paths: dict[str, list[Polyline | None]] = {}

    # FMM first: its geodesic is every planner's length reference.
    rows, pl = [], []
    for k, (a, b) in enumerate(pairs):

        def fmm(k: int = k, a: Polyline = a, b: Polyline = b) -> Polyline | None:
            try:
                gp = plan_fmm(cmap, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
            except PlanningError:
                return None
            geodesic[k] = gp.geodesic
            return gp.points

        row, path = _timed(fmm)
        rows.append(row)
        pl.append(path)
    results["fmm"], paths["fmm"] = rows, pl

    if "mntf" in planners:
        root = Path(bundle) if bundle else Path(out) / "bundle"
        rows_m, pl_m, info = _run_mntf(world.yaml_path, root, not bundle, opts, grid, pairs)
        results["mntf"], paths["mntf"] = rows_m, pl_m
        extra["mntf"] = info
    if "astar" in planners:
        rows, pl = [], []
        for a, b in pairs:

            def astar(a: Polyline = a, b: Polyline = b) -> Polyline | None:
                try:
                    return plan_astar(cmap, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
                except PlanningError:
                    return None

            row, path = _timed(astar)
            rows.append(row)
            pl.append(path)
        results["astar"], paths["astar"] = rows, pl
    for name in ("rrtconnect", "lazyprm"):
        if name not in planners:
            continue
        raw, build = _run_ompl(name, cmap, pairs, opts.ompl_timeout, opts.seed)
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
            p = r["path"]
            r["ok"] = valid_answer(cmap, p, pairs[k, 0], pairs[k, 1])
            r["length"] = polyline_length(p) if r["ok"] and p is not None else None
            g = geodesic[k]
            r["ratio"] = r["length"] / g if r["length"] is not None and np.isfinite(g) and g > 0 else None
        summary[name] = {**_stats(rows, n), **extra.get(name, {})}

    doc = {
        "world": world.name,
        "world_yaml": str(world.yaml_path),
        "area_m2": float((grid.data == 0).sum()) * grid.resolution**2,
        "pairs": n,
        "seed": opts.seed,
        "robot_radius": opts.robot_radius,
        "options": asdict(opts),
        "cpu_count": os.cpu_count(),
        "planners": summary,
        "per_pair": {name: [{k: v for k, v in r.items() if k != "path"} for r in results[name]] for name in planners},
    }
    return Table2Result(doc, pairs, paths, planners)


def _run_mntf(
    world_yaml: Path,
    bundle: Path,
    build: bool,
    opts: Table2Options,
    grid: GridMap,
    pairs: npt.NDArray[np.float64],
) -> tuple[list[dict[str, Any]], list[Polyline | None], dict[str, Any]]:
    from mntf_planner.core.models import planner_from_bundle
    from mntf_planner.core.planner import PlannerOptions
    from mntf_planner.offline import build_bundle

    build_s = None
    if build:
        rep = build_bundle(
            world_yaml,
            bundle,
            time_budget=opts.time_budget,
            robot_radius=opts.robot_radius,
            seed=opts.seed,
            jobs=opts.jobs,
        )
        build_s = rep.wall_s
    t0 = time.perf_counter()
    planner, b = planner_from_bundle(bundle, PlannerOptions(robot_radius=opts.robot_radius), grid)
    rm = planner.roadmap
    if rm is None:
        raise RuntimeError(f"bundle {bundle} has no roadmap")
    load_s = time.perf_counter() - t0
    cache_mb = sum(c.nbytes for c in rm.bank.caches) / 1e6 if rm.bank is not None else 0.0
    rows: list[dict[str, Any]] = []
    pl: list[Polyline | None] = []
    segs = fb = whole = 0
    for a, g in pairs:
        t1 = time.perf_counter()
        path: Polyline | None
        try:
            o = planner.plan((float(a[0]), float(a[1])), (float(g[0]), float(g[1])))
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


def markdown(doc: dict[str, Any], planners: list[str]) -> str:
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
