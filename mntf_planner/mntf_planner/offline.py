"""Build a map bundle offline from a known map_server world (what ``mntf bundle`` runs).

Segments the world into rooms (the room_segmenter's code and default options, Sec. III.A),
trains one network per subnetwork (the trainer's code and config, Sec. III.B; ``jobs`` in
parallel, one torch thread each), precomputes the entry-to-entry segments and their predicted
travel times (the graph weights of Sec. III.C), and writes the bundle (temporary directory,
then renamed). A subnetwork whose training fails is reported in the manifest, not fatal.

Two executors train the subnetworks, with the same results: ``local`` (processes of this
machine) and ``ray`` (one Ray task per subnetwork, on a Ray instance of this machine bound to
loopback, or on the cluster at ``address``). Each task returns its checkpoint's bytes, which
this process checks and writes, so workers need no filesystem in common with it; a task whose
worker dies is run again (Ray's ``max_retries``), and the bundle is written only once every
task has answered.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mntf_common.core.files import atomic_write_bytes
from mntf_common.core.lifetime import die_with_parent
from mntf_common.core.robot import ROBOT_RADIUS

EXECUTORS = ("local", "ray")
# Runs of a Ray task whose worker died (node lost, out of memory, killed) before it counts as
# failed; a training error is no such failure and is reported at once.
RAY_RETRIES = 3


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
    """Worker: train one subnetwork; its checkpoint's bytes in ``checkpoint`` (runs in a child
    process or a Ray worker, maybe on another machine)."""
    import torch

    from mntf_common.core.grid import GridMap
    from mntf_fields.core.checkpoint import checkpoint_bytes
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
    return {
        "id": job["id"],
        "train_s": train_s,
        "iterations": state.iterations,
        "loss": float(state.loss),
        "checkpoint": checkpoint_bytes(state.model, cfg, extra),
    }


def _train_guarded(job: dict[str, Any]) -> dict[str, Any]:
    """Worker: :func:`_train_one`, a failure reported as ``{"id", "error"}`` (one unusable
    room must not sink the bundle)."""
    try:
        return _train_one(job)
    except Exception as exc:  # noqa: BLE001 - reported per subnetwork in the bundle's manifest
        return {"id": job["id"], "error": f"{type(exc).__name__}: {exc}"}


def _train_shared(shared: dict[str, Any], job: dict[str, Any]) -> dict[str, Any]:
    """Ray task: :func:`_train_guarded` of the map (one object in the store for all tasks) and
    one subnetwork's part."""
    return _train_guarded({**shared, **job})


def _run_local(shared: dict[str, Any], jobs: list[dict[str, Any]], workers: int) -> Iterator[dict[str, Any]]:
    # A Pool, not a ProcessPoolExecutor: leaving the block on an error or Ctrl-C/SIGTERM
    # terminates the workers at once (an executor waits for the running jobs), and each
    # worker dies with this process even when it is SIGKILLed.
    with mp.get_context("spawn").Pool(
        max(1, workers), initializer=die_with_parent, initargs=(signal.SIGTERM, os.getpid())
    ) as pool:
        yield from pool.imap_unordered(_train_guarded, [{**shared, **j} for j in jobs])


def _run_ray(
    shared: dict[str, Any], jobs: list[dict[str, Any]], workers: int, address: str | None, device: str
) -> Iterator[dict[str, Any]]:
    """One Ray task per subnetwork, declaring its torch threads as CPUs and a GPU for cuda."""
    try:
        import ray
        from ray.exceptions import RayError
    except ImportError:
        raise RuntimeError("--executor ray needs Ray (pip install ray, as scripts/setup.sh does)") from None
    # Ray reports usage to its developers unless told not to; nothing leaves this machine.
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    started = not ray.is_initialized()
    if started and address:
        ray.init(address=address, log_to_driver=False)
    elif started:
        # A private instance on loopback: no port on the external interface, no dashboard.
        ray.init(
            num_cpus=max(1, workers),
            include_dashboard=False,
            log_to_driver=False,
            object_store_memory=512 * 1024 * 1024,  # [B] the map once, checkpoints of 0.2 MB
            _node_ip_address="127.0.0.1",
        )
    pending: list[Any] = []
    try:
        threads = int(shared["config"]["train"]["threads"])
        task = ray.remote(_train_shared).options(
            num_cpus=max(1, threads),
            num_gpus=1 if device.startswith("cuda") else 0,
            max_retries=RAY_RETRIES,
            retry_exceptions=False,
        )
        shared_ref = ray.put(shared)
        ids = {}
        for j in jobs:
            ref = task.remote(shared_ref, j)
            ids[ref] = j["id"]
            pending.append(ref)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    yield ray.get(ref)
                except RayError as exc:
                    yield {"id": ids[ref], "error": f"Ray task failed {RAY_RETRIES + 1} times: {type(exc).__name__}"}
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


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
    executor: str = "local",
    address: str | None = None,
    converge_validations: int | None = None,
) -> BundleReport:
    """Write the bundle of ``world_yaml`` to ``out``; ``executor`` one of :data:`EXECUTORS`,
    ``address`` a Ray cluster's (None: a local instance with ``jobs`` CPUs);
    ``converge_validations`` as in :class:`TrainConfig` (None: its default)."""
    if executor not in EXECUTORS:
        raise ValueError(f"executor '{executor}' is not one of {', '.join(EXECUTORS)}")
    from tqdm import tqdm

    from mntf_common.core.world import load_world
    from mntf_fields.core.cache import CacheOptions
    from mntf_fields.core.checkpoint import read_checkpoint
    from mntf_fields.core.config import FieldConfig, SpeedConfig, TrainConfig
    from mntf_fields.errors import CheckpointError
    from mntf_mapping.core.graph import GraphOptions
    from mntf_mapping.core.pipeline import RoomGraphBuilder
    from mntf_mapping.core.rooms import SegmentationOptions
    from mntf_planner.core.bundle import BundleContent, check_save_path, save_bundle
    from mntf_planner.core.clearance import ClearanceMap
    from mntf_planner.core.hierarchical import (
        DoorNode,
        RoadmapOptions,
        RoomLayout,
        SegmentStore,
        build_roadmap,
        roadmap_edges,
    )
    from mntf_planner.core.models import load_field, table_pool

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
        train=TrainConfig(
            time_budget=time_budget,
            iterations=iterations,
            device=device,
            converge_validations=(
                TrainConfig.converge_validations if converge_validations is None else converge_validations
            ),
        ),
        seed=seed,
    )
    layout = RoomLayout(labels, tuple(DoorNode(d.id, d.x, d.y, d.rooms) for d in rg.doors), dict(rg.subnetworks))
    failed: dict[int, str] = {}
    train_s: dict[int, float] = {}
    with tempfile.TemporaryDirectory(prefix="mntf_bundle_") as tmp:
        shared = {
            "labels": labels,
            "data": grid.data,
            "resolution": grid.resolution,
            "origin": (grid.origin_x, grid.origin_y),
            "config": cfg.to_dict(),
        }
        job_list: list[dict[str, Any]] = []
        for nid, rooms in sorted(nets.items()):
            entries = np.array([[d.x, d.y] for d in rg.doors if set(d.rooms) & set(rooms)]).reshape(-1, 2)
            job_list.append(
                {
                    "id": nid,
                    "rooms": sorted(rooms),
                    "entries": entries,
                }
            )
        # The driver's own files: workers send bytes and never see these paths.
        paths = {j["id"]: Path(tmp) / f"subnetwork_{j['id']:03d}.safetensors" for j in job_list}
        bar = tqdm(total=len(job_list), desc=f"{world.name}: training", unit="net", disable=not progress)
        results = (
            _run_ray(shared, job_list, jobs, address, device)
            if executor == "ray"
            else _run_local(shared, job_list, jobs)
        )
        for r in results:
            if "error" not in r:
                # What a worker sends is written here only as a checkpoint that reads back.
                path = atomic_write_bytes(paths[r["id"]], r["checkpoint"])
                try:
                    read_checkpoint(path)
                except CheckpointError as exc:
                    r = {"id": r["id"], "error": str(exc)}
            if "error" in r:
                failed[r["id"]] = r["error"]
            else:
                train_s[r["id"]] = r["train_s"]
            bar.update(1)
            bar.set_postfix(failed=len(failed))
        bar.close()
        fields = []
        checkpoints = {}
        # The planner's default caches, so that the stored segments are the ones it would roll out.
        cache = CacheOptions()
        pool = table_pool(cache)
        for j in job_list:
            if j["id"] in failed:
                continue
            fields.append(load_field(paths[j["id"]], grid, labels, cache, pool=pool))
            checkpoints[j["id"]] = paths[j["id"]]
        cmap = ClearanceMap(grid, robot_radius)
        segments = SegmentStore()
        rm = build_roadmap(grid, cmap, layout, fields, RoadmapOptions(), segments)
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
            segments=segments,
        )
        path = save_bundle(out, content)
    return BundleReport(path, len(rg.segmentation.rooms), len(fields), failed, train_s, time.perf_counter() - t_start)
