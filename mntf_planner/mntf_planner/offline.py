"""Build a map bundle offline from a known map_server world (what ``mntf bundle`` runs).

Segments the world into rooms (the room_segmenter's code and default options, Sec. III.A),
trains one network per subnetwork (the trainer's code and config, Sec. III.B; ``jobs`` in
parallel, one torch thread each), precomputes the entry-to-entry segments and their predicted
travel times (the graph weights of Sec. III.C), and writes the bundle (temporary directory,
then renamed). A subnetwork whose training fails is reported in the manifest, not fatal.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mntf_common.core.lifetime import die_with_parent
from mntf_common.core.robot import ROBOT_RADIUS


@dataclass(frozen=True)
class BundleReport:
    """What :func:`build_bundle` wrote."""

    path: Path
    rooms: int
    subnetworks: int
    failed: dict[int, str]  # subnetwork -> why its training failed
    train_s: dict[int, float]  # [s] subnetwork -> training time
    wall_s: float  # [s] segmentation, training and roadmap together


def _train_one(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: train one subnetwork and write its checkpoint (runs in a child process)."""
    import torch

    from mntf_common.core.grid import GridMap
    from mntf_fields.core.checkpoint import save_checkpoint
    from mntf_fields.core.config import FieldConfig
    from mntf_fields.core.training import checkpoint_extra, train_subnetwork

    cfg = FieldConfig.from_dict(job["config"])
    torch.set_num_threads(cfg.train.threads)
    grid = GridMap(job["data"], job["resolution"], job["origin"][0], job["origin"][1])
    mask = np.isin(job["labels"], job["rooms"])
    t0 = time.perf_counter()
    state, dom = train_subnetwork(grid, mask, cfg, job["id"], job["entries"])
    train_s = time.perf_counter() - t0
    extra = {**checkpoint_extra(job["id"], list(job["rooms"]), dom, state), "train_s": train_s}
    save_checkpoint(job["path"], state.model, cfg, extra)
    return {"id": job["id"], "train_s": train_s, "iterations": state.iterations, "loss": float(state.loss)}


def _train_guarded(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: :func:`_train_one`, a failure reported as ``{"id", "error"}`` (one unusable
    room must not sink the bundle)."""
    try:
        return _train_one(job)
    except Exception as exc:  # noqa: BLE001 - reported per subnetwork in the bundle's manifest
        return {"id": job["id"], "error": f"{type(exc).__name__}: {exc}"}


def build_bundle(
    world_yaml: str | os.PathLike[str],
    out: str | os.PathLike[str],
    time_budget: float = 20.0,
    iterations: int = 3000,
    robot_radius: float = ROBOT_RADIUS,
    seed: int = 0,
    jobs: int = 1,
    device: str = "cpu",
    progress: bool = True,
) -> BundleReport:
    from tqdm import tqdm

    from mntf_common.core.world import load_world
    from mntf_fields.core.config import FieldConfig, SpeedConfig, TrainConfig
    from mntf_mapping.core.graph import GraphOptions
    from mntf_mapping.core.pipeline import RoomGraphBuilder
    from mntf_mapping.core.rooms import SegmentationOptions
    from mntf_planner.core.bundle import BundleContent, check_save_path, save_bundle
    from mntf_planner.core.clearance import ClearanceMap
    from mntf_planner.core.hierarchical import DoorNode, RoadmapOptions, RoomLayout, build_roadmap, roadmap_edges
    from mntf_planner.core.models import load_field

    t_start = time.perf_counter()
    check_save_path(out)  # before minutes of training, not after
    world = load_world(world_yaml)
    grid = world.grid
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid)
    labels = rg.segmentation.labels.astype(np.int32)
    nets: dict[int, list[int]] = {}
    for rid, nid in rg.subnetworks.items():
        nets.setdefault(nid, []).append(rid)
    cfg = FieldConfig(
        speed=SpeedConfig(robot_radius=robot_radius),
        train=TrainConfig(time_budget=time_budget, iterations=iterations, device=device),
        seed=seed,
    )
    layout = RoomLayout(labels, tuple(DoorNode(d.id, d.x, d.y, d.rooms) for d in rg.doors), dict(rg.subnetworks))
    failed: dict[int, str] = {}
    train_s: dict[int, float] = {}
    with tempfile.TemporaryDirectory(prefix="mntf_bundle_") as tmp:
        job_list: list[dict[str, Any]] = []
        for nid, rooms in sorted(nets.items()):
            entries = np.array([[d.x, d.y] for d in rg.doors if set(d.rooms) & set(rooms)]).reshape(-1, 2)
            job_list.append(
                {
                    "id": nid,
                    "rooms": sorted(rooms),
                    "entries": entries,
                    "labels": labels,
                    "data": grid.data,
                    "resolution": grid.resolution,
                    "origin": (grid.origin_x, grid.origin_y),
                    "config": cfg.to_dict(),
                    "path": str(Path(tmp) / f"subnetwork_{nid:03d}.safetensors"),
                }
            )
        bar = tqdm(total=len(job_list), desc=f"{world.name}: training", unit="net", disable=not progress)
        # A Pool, not a ProcessPoolExecutor: leaving the block on an error or Ctrl-C/SIGTERM
        # terminates the workers at once (an executor waits for the running jobs), and each
        # worker dies with this process even when it is SIGKILLed.
        with mp.get_context("spawn").Pool(
            max(1, jobs), initializer=die_with_parent, initargs=(signal.SIGTERM, os.getpid())
        ) as pool:
            for r in pool.imap_unordered(_train_guarded, job_list):
                if "error" in r:
                    failed[r["id"]] = r["error"]
                else:
                    train_s[r["id"]] = r["train_s"]
                bar.update(1)
                bar.set_postfix(failed=len(failed))
        bar.close()
        fields = []
        checkpoints = {}
        for j in job_list:
            if j["id"] in failed:
                continue
            fields.append(load_field(j["path"], grid, labels, 0.10))
            checkpoints[j["id"]] = Path(j["path"])
        cmap = ClearanceMap(grid, robot_radius)
        rm = build_roadmap(grid, cmap, layout, fields, RoadmapOptions())
        content = BundleContent(
            grid=grid,
            labels=labels,
            doors=rm.layout.doors,
            room_subnet=dict(rg.subnetworks),
            edges=tuple(roadmap_edges(rm, 1.0)),
            checkpoints=checkpoints,
            info={
                "world": world.name,
                "source": f"mntf bundle {world.yaml_path}",
                "robot_radius": robot_radius,
                "field_config": cfg.to_dict(),
                "train_s": {str(k): round(v, 2) for k, v in sorted(train_s.items())},
                "failed": {str(k): v for k, v in failed.items()},
            },
        )
        path = save_bundle(out, content)
    return BundleReport(path, len(rg.segmentation.rooms), len(fields), failed, train_s, time.perf_counter() - t_start)
