"""Scores of single neural time fields (Sec. V.A): training time, rollout success, path length
and travel-time error against FMM, per subnetwork of a known world (what ``mntf fields-bench``
runs).

On random start-goal pairs inside a subnetwork (cells where the robot fits, both in one
connected piece of them): success (the two
halves of the rollout meet within the step cap and the polyline, densified, passes the stack's
clearance check), path length over the FMM geodesic through the same domain with the robot
radius, and the predicted travel time against scikit-fmm's under the same speed field (Eq. 3).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_fields.core.config import FieldConfig, LossConfig
from mntf_fields.core.domain import Domain, ObstacleTransform, pairs_within
from mntf_fields.core.model import TimeField
from mntf_planner.core.clearance import ClearanceMap


def ablations(base: FieldConfig) -> dict[str, FieldConfig]:
    """The loss ablation of Sec. V.A: Eikonal only, + TD, + normals, + causality (= ``base``)."""
    return {
        "eikonal": replace(base, loss=LossConfig(use_td=False, use_normal=False, causality=0.0)),
        "+td": replace(base, loss=LossConfig(use_normal=False, causality=0.0)),
        "+normal": replace(base, loss=LossConfig(causality=0.0)),
        "full": base,
    }


def evaluate_subnetwork(
    grid: GridMap,
    mask: npt.NDArray[np.bool_],
    cfg: FieldConfig,
    time_budget: float | None,
    pairs: int,
    seed: int,
    entries: npt.NDArray[np.float64],
    cm: ClearanceMap,
    transform: ObstacleTransform,
    reference_pairs: int | None = None,
) -> dict[str, Any]:
    """Train one subnetwork (``time_budget`` None: the config's, scaled by area as a bundle
    trains) and :func:`score_subnetwork` it; ``cm`` and ``transform`` are per map, shared."""
    from mntf_fields.core.domain import build_domain
    from mntf_fields.core.training import new_state, train

    dom = build_domain(grid, mask, cfg.speed, entries, transform=transform)
    state = new_state(cfg)
    t0 = time.perf_counter()
    train(state, dom, cfg, time_budget=time_budget)
    train_s = time.perf_counter() - t0
    return {
        "train_s": train_s,
        "iterations": state.iterations,
        "final_loss": state.loss,
        "rollbacks": state.rollbacks,
        **score_subnetwork(state.model, dom, cfg, pairs, seed, cm, reference_pairs),
    }


def score_subnetwork(
    model: TimeField,
    dom: Domain,
    cfg: FieldConfig,
    pairs: int,
    seed: int,
    cm: ClearanceMap,
    reference_pairs: int | None = None,
) -> dict[str, Any]:
    """Raw rollouts of ``model`` on ``pairs`` random pairs of safe cells of ``dom.mask`` that a
    path joins: success and failures by kind on all, length over the FMM geodesic and
    travel-time error on the successful ones among the first ``reference_pairs`` (None: all;
    two fast marches per pair, the benchmark's main cost in large rooms)."""
    import skfmm
    from scipy import ndimage

    from mntf_fields.core.rollout import rollout
    from mntf_planner.core.clearance import path_is_safe, polyline_length
    from mntf_planner.core.fmm import Window, geodesic_field

    grid = cm.grid  # the whole map, which ``cm`` indexes (the domain holds a crop of it)
    # Everything inside the domain's box: whole-map arrays per pair cost seconds on a large map.
    rows, cols = np.nonzero(dom.mask)
    own = np.s_[int(rows.min()) : int(rows.max()) + 1, int(cols.min()) : int(cols.max()) + 1]
    r0, c0 = int(rows.min()) + dom.offset[0], int(cols.min()) + dom.offset[1]
    box = np.s_[r0 : int(rows.max()) + dom.offset[0] + 1, c0 : int(cols.max()) + dom.offset[1] + 1]
    mask = dom.mask[own]
    allowed = cm.safe[box] & mask
    # Both ends in one 4-connected piece of the safe cells: a room that furniture splits into
    # pieces the robot cannot pass between has no path to find between them.
    pieces, _ = ndimage.label(allowed)
    cells = np.argwhere(pieces > 0)
    ia, ib = pairs_within(pieces[cells[:, 0], cells[:, 1]], np.random.default_rng(seed), pairs)
    a = np.column_stack(grid.cell_to_world(cells[ia, 0] + r0, cells[ia, 1] + c0))
    b = np.column_stack(grid.cell_to_world(cells[ib, 0] + r0, cells[ib, 1] + c0))
    t1 = time.perf_counter()
    ro = rollout(model, dom, a, b, cfg.rollout)
    rollout_s = time.perf_counter() - t1
    window = Window(r0, c0, mask)
    speed = (
        np.clip(cm.edt[box] - 0.5 * grid.resolution - cfg.speed.robot_radius, cfg.speed.d_min, cfg.speed.d_max)
        / cfg.speed.d_max
    )
    ok, ratios, terr, failures = 0, list[float](), list[float](), {"no_meet": 0, "collision": 0}
    for i in range(pairs):
        path = ro.paths[i].copy()
        path[0], path[-1] = a[i], b[i]
        safe = path_is_safe(cm, path)
        if not ro.met[i]:
            failures["no_meet"] += 1
        elif not safe:
            failures["collision"] += 1
        if not (ro.met[i] and safe):
            continue
        ok += 1
        if reference_pairs is not None and i >= reference_pairs:
            continue
        gr, gc = (int(v) for v in grid.world_to_cell(b[i, 0], b[i, 1]))
        sr, sc = (int(v) for v in grid.world_to_cell(a[i, 0], a[i, 1]))
        try:
            geo = float(geodesic_field(cm, (gr, gc), window).at(sr, sc))
        except Exception:  # noqa: BLE001 - goal not reachable in the domain: skip the ratio
            continue
        if np.isfinite(geo) and geo > 0.3:
            ratios.append(polyline_length(path) / geo)
            phi = np.ones(allowed.shape)
            phi[gr - r0, gc - c0] = -1
            tt = np.ma.filled(
                skfmm.travel_time(np.ma.MaskedArray(phi, mask=~allowed), speed, dx=grid.resolution), np.inf
            )
            if np.isfinite(tt[sr - r0, sc - c0]) and tt[sr - r0, sc - c0] > 0:
                terr.append(abs(ro.times[i] - tt[sr - r0, sc - c0]) / tt[sr - r0, sc - c0])
    return {
        "success_rate": ok / pairs,
        "failures": failures,
        "length_ratio_median": float(np.median(ratios)) if ratios else None,
        "time_error_median": float(np.median(terr)) if terr else None,
        "rollout_ms_per_query": rollout_s / pairs * 1e3,
        "area_m2": float(mask.sum()) * grid.resolution**2,
    }


def summarise(rows: list[dict[str, Any]], pairs_per_net: int) -> dict[str, Any]:
    """Median figures over the subnetworks that trained; success over all their pairs."""
    good = [r for r in rows if "error" not in r]

    def med(k: str) -> float | None:
        vals = [r[k] for r in good if r.get(k) is not None]
        return float(np.median(vals)) if vals else None

    pairs = pairs_per_net * len(good)
    succ = sum(r["success_rate"] * pairs_per_net for r in good)
    return {
        "subnetworks": len(rows),
        "errors": len(rows) - len(good),
        "train_s_median": med("train_s"),
        "train_s_total": float(sum(r["train_s"] for r in good if r.get("train_s") is not None)),
        "success_rate": succ / pairs if pairs else None,
        "length_ratio_median": med("length_ratio_median"),
        "time_error_median": med("time_error_median"),
        "rollout_ms_per_query_median": med("rollout_ms_per_query"),
    }
