"""Table I's planning columns (paper Sec. V.B): a bundle's success on random free pairs of the
explored map, and the non-modular comparison.

- ``modular_success``: the bundle's planner on ``pairs`` random pairs: any valid answer, and
  *neural only* (every segment a network rollout that passed the checker; anchors and their
  stubs join rollouts to entry points, no FMM fallback), with the median planning time.
- ``single_network_success``: one network over the whole explored map (ANTFields/TDM), trained
  on the final map for a given budget, rolled out on the same pairs; a pair counts when the
  raw rollout met and passed the checker (no fallback).
"""

from __future__ import annotations

import os
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np

from mntf_common.core.grid import GridMap
from mntf_common.core.robot import ROBOT_RADIUS
from mntf_eval.core.pairs import sample_pairs

MIN_DISTANCE = 1.0  # [m] least start-goal distance of an evaluation pair


def modular_success(bundle: str | os.PathLike[str], pairs: int, seed: int) -> dict[str, Any]:
    """Success of the bundle's planner on ``pairs`` random free pairs (seeded), and why the
    pairs that were not strictly neural were not (``not_neural``, one reason per pair): the
    planner refused them (by error class), the answer failed the check, no graph route (one
    grid path), or some segments planned on the grid (``grid_segments``); for those, the rooms
    of such segments, because the network's rollout failed (``fallback_rooms``) or because the
    room has no network (``no_network_rooms``), each room once per pair, with its subnetwork in
    ``room_subnet``."""
    from mntf_planner.core.clearance import ClearanceMap, path_is_safe
    from mntf_planner.core.models import planner_from_bundle
    from mntf_planner.core.planner import PlannerOptions
    from mntf_planner.errors import PlanningError

    planner, b = planner_from_bundle(bundle, PlannerOptions())
    cmap = ClearanceMap(b.grid, ROBOT_RADIUS)
    xy = sample_pairs(cmap, pairs, seed, MIN_DISTANCE)
    ok = neural = 0
    times = []
    errors: Counter[str] = Counter()
    fallback_rooms: Counter[int] = Counter()
    no_network_rooms: Counter[int] = Counter()
    unsafe = grid_route = grid_segments = 0
    for a, g in xy:
        t0 = time.perf_counter()
        try:
            o = planner.plan(tuple(a), tuple(g))
        except PlanningError as exc:
            errors[type(exc).__name__] += 1
            continue
        finally:
            times.append(time.perf_counter() - t0)
        if not path_is_safe(cmap, o.points):
            unsafe += 1
            continue
        ok += 1
        if o.planner == "mntf" and not o.fallback_segments:
            neural += 1
        elif not o.segment_rooms:
            grid_route += 1
        else:
            grid_segments += 1
            grid = set(o.grid_timed_segments) - set(o.fallback_segments)
            fallback_rooms.update({o.segment_rooms[i] for i in o.fallback_segments})
            no_network_rooms.update({o.segment_rooms[i] for i in grid})
    n = len(xy)
    rooms = set(fallback_rooms) | set(no_network_rooms)
    return {
        "pairs": n,
        "success_rate": ok / n if n else 0.0,
        "neural_success_rate": neural / n if n else 0.0,
        "plan_time_median_s": float(np.median(times)) if times else None,
        "not_neural": {
            "planning_error": dict(errors),
            "unsafe": unsafe,
            "grid_route": grid_route,
            "grid_segments": grid_segments,
            "fallback_rooms": {str(r): c for r, c in fallback_rooms.most_common()},
            "no_network_rooms": {str(r): c for r, c in no_network_rooms.most_common()},
            "room_subnet": {str(r): int(b.room_subnet.get(r, -1)) for r in sorted(rooms)},
        },
    }


def single_network_success(
    grid: GridMap, pairs: int, seed: int, budget: float, progress: Callable[[float], None] | None = None
) -> dict[str, Any]:
    """One network for the whole of ``grid``'s free space, trained ``budget`` [s], on the same
    pairs as :func:`modular_success` with the same seed; ``progress(seconds trained)``."""
    import torch

    from mntf_fields.core.cache import FieldBank, cache_for_domain
    from mntf_fields.core.config import FieldConfig, RolloutConfig, TrainConfig
    from mntf_fields.core.domain import build_domain
    from mntf_fields.core.training import new_state, train
    from mntf_planner.core.clearance import ClearanceMap, path_is_safe, segments_safe

    cmap = ClearanceMap(grid, ROBOT_RADIUS)
    xy = sample_pairs(cmap, pairs, seed, MIN_DISTANCE)
    n = len(xy)
    torch.set_num_threads(1)
    cfg = FieldConfig(train=TrainConfig(time_budget=budget, iterations=10**6), seed=seed)
    dom = build_domain(grid, grid.data == 0, cfg.speed)
    state = new_state(cfg)
    t0 = time.perf_counter()
    report = (lambda _state, seconds: progress(seconds)) if progress is not None else None
    # No area scaling: the budget as given.
    train(state, dom, cfg, iterations=cfg.train.iterations, time_budget=budget, progress=report)
    train_s = time.perf_counter() - t0
    bank = FieldBank([cache_for_domain(state.model, dom)])
    rc = RolloutConfig(step=0.10, meet_distance=0.15, max_steps=1500)
    ro = bank.rollout(xy[:, 0], xy[:, 1], np.zeros(n, dtype=np.int64), rc, lambda p, q: segments_safe(cmap, p, q))
    ok = 0
    for i in range(n):
        if ro.met[i]:
            p = ro.paths[i].copy()
            p[0], p[-1] = xy[i, 0], xy[i, 1]
            ok += bool(path_is_safe(cmap, p))
    return {
        "success_rate": ok / n if n else 0.0,
        "train_s": train_s,
        "iterations": state.iterations,
        "frame_train_s_mean": None,
        "note": "one network over the whole explored map, trained offline on the final map as long as all "
        "modular networks together; success = raw rollout met and passed the checker (no fallback)",
    }


def single_network_budget(modular_train_s: float, single_budget: float = 0.0) -> float:
    """[s] the comparison network trains: ``single_budget``, else as long as all of the bundle's
    networks together, clipped to 20-600 s."""
    return single_budget or min(max(modular_train_s, 20.0), 600.0)


def evaluate_bundle(
    bundle: str | os.PathLike[str],
    pairs: int,
    seed: int,
    modular_train_s: float,
    single_budget: float = 0.0,
    single: bool = True,
    progress: Callable[[str, float, float], None] | None = None,
) -> dict[str, Any]:
    """Both columns: the bundle, and (``single``) one network trained as long as all of the
    bundle's networks together (``modular_train_s``, clipped to 20-600 s) unless
    ``single_budget`` [s]. ``progress(phase, done, total)`` while the single network trains."""
    from mntf_planner.core.bundle import load_bundle

    modular = modular_success(bundle, pairs, seed)
    if not single:
        return {**modular, "single_network": None}
    budget = single_network_budget(modular_train_s, single_budget)
    step = (lambda seconds: progress("single network", seconds, budget)) if progress is not None else None
    return {**modular, "single_network": single_network_success(load_bundle(bundle).grid, pairs, seed, budget, step)}


def tdm_mt(m: dict[str, Any]) -> tuple[float, float]:
    """TDM-style MT of a modular run's metrics [s]: its exploration plus the offline training of
    the one network, (simulated exploration + wall training, wall + wall). Offline training has
    no simulated clock, so only the second is on one clock with the online systems' wall MT."""
    train = float(m["single_network"]["train_s"])
    return float(m["mapping_time_s"]) + train, float(m["mapping_wall_s"]) + train


def not_neural_summary(m: dict[str, Any], top: int = 5) -> str:
    """One sentence on why pairs were not strictly neural (``modular_success``'s breakdown)."""
    nn = m.get("not_neural")
    if not nn:
        return ""
    subnet = nn.get("room_subnet", {})

    def rooms(counts: dict[str, int]) -> str:
        items = list(counts.items())
        shown = ", ".join(f"room {r} (subnetwork {subnet.get(r, -1)}) {c}" for r, c in items[:top])
        return shown + (f" and {len(items) - top} more rooms" if len(items) > top else "")

    parts = [f"{k} {v}" for k, v in nn.get("planning_error", {}).items()]
    if nn.get("unsafe"):
        parts.append(f"{nn['unsafe']} answers failed the check")
    if nn.get("grid_route"):
        parts.append(f"{nn['grid_route']} without a graph route (one grid path)")
    if nn.get("fallback_rooms"):
        parts.append("a network's rollout failed, pairs per room: " + rooms(nn["fallback_rooms"]))
    if nn.get("no_network_rooms"):
        parts.append("rooms without a network, pairs per room: " + rooms(nn["no_network_rooms"]))
    return "Not strictly neural: " + ("; ".join(parts) if parts else "none") + "."


def report_markdown(m: dict[str, Any]) -> str:
    """The run's metrics as the Markdown report ``mntf explore`` writes."""
    s = m.get("single_network")
    system = "one network, online (ANTFields-style)" if m.get("system") == "antfields" else "modular (mNTFields)"
    mt, mt_wall = m.get("mt_s"), m.get("mt_wall_s")
    tdm_sim, tdm_wall = tdm_mt(m) if s else (0.0, 0.0)
    head = f"| | {system} |" + (" one network, offline (TDM-style) |" if s else "")
    sep = "| --- | --- |" + (" --- |" if s else "")
    # Which rule ended the exploration (the explorer's last status message), where recorded.
    why = f" ({m['exploration_message']})" if m.get("exploration_message") else ""
    lines = [
        f"# Exploration of {m['world']}",
        "",
        f"Finished: {m['finished']}{why}. Coverage of the reachable free area {100 * m['coverage']:.1f} % "
        f"({m['reachable_free_area_m2']:.0f} m²), {m['collisions']} collisions, {m['distance_m']:.1f} m travelled, "
        f"{m.get('backtracks', 0)} backtracks, {m.get('views_given_up', 0)} views given up.",
        "",
        head,
        sep,
        f"| planning success, neural only (every segment a network rollout that passed the check) | "
        f"{100 * m['neural_success_rate']:.1f} % |" + (f" {100 * s['success_rate']:.1f} % |" if s else ""),
        f"| planning success, any valid answer | {100 * m['success_rate']:.1f} % |" + (" - |" if s else ""),
        f"| training | {m['train_time_total_s']:.0f} s over {m['subnetworks']} nets ({m['subnetworks_trained']} finished) |"
        + (f" {s['train_s']:.0f} s, {s['iterations']} steps |" if s else ""),
        f"| FT (training per map frame while exploring) | {m.get('ft_s', m['frame_train_s_mean']):.2f} s |"
        + (" - (offline) |" if s else ""),
        f"| MT (until explored and converged, simulated) | {'-' if mt is None else f'{mt:.0f} s'} |"
        + (f" {tdm_sim:.0f} s (exploring simulated + offline training wall) |" if s else ""),
        f"| MT, wall clock (one clock for both) | {'-' if mt_wall is None else f'{mt_wall:.0f} s'} |"
        + (f" {tdm_wall:.0f} s (exploring + offline training) |" if s else ""),
        "",
        f"Mapping time: {m['mapping_time_s']:.0f} s simulated, {m['mapping_wall_s']:.0f} s wall "
        f"(simulator at RTF {m['rtf']}, LiDAR azimuth step {m['azimuth_step_deg']}°); rooms found "
        f"{m['rooms_found']}, confirmed {m['rooms_confirmed']}; {m['pairs']} evaluation pairs.",
        "",
    ]
    why = not_neural_summary(m)
    if why:
        lines += [why, ""]
    return "\n".join(lines)
