"""Trained subnetworks for the planner: checkpoints -> encoder caches (paper Sec. IV.D).

A checkpoint (mntf_fields) holds the weights, the training config and the domain's
normalisation (``centre``, ``extent``); the planner turns each into a
:class:`~mntf_fields.core.cache.FieldCache` over the bounding box of the subnetwork's rooms
on the current labels, and drops the network itself.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import numpy.typing as npt
import torch

from mntf_common.core.grid import GridMap
from mntf_fields.core.cache import build_cache
from mntf_fields.core.checkpoint import load_checkpoint
from mntf_fields.core.config import ModelConfig
from mntf_fields.errors import CheckpointError
from mntf_planner.core.bundle import BundleContent, load_bundle
from mntf_planner.core.hierarchical import SubnetField, rooms_bbox
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import IncompatibleModel, InvalidBundle


def load_field(
    path: str | os.PathLike[str],
    grid: GridMap,
    labels: npt.NDArray[np.int32],
    resolution: float,
    expected: ModelConfig | None = None,
    device: str = "cpu",
) -> SubnetField:
    """One subnetwork's cache from its checkpoint; IncompatibleModel when it cannot be used."""
    try:
        model, cfg, extra = load_checkpoint(path, device=device)
    except CheckpointError as exc:
        raise IncompatibleModel(str(exc)) from None
    if expected is not None and cfg.model != expected:
        raise IncompatibleModel(f"{path}: model config differs from the other subnetworks'")
    try:
        nid = int(extra["subnetwork"])
        rooms = tuple(int(r) for r in extra["rooms"])
        centre = (float(extra["centre"][0]), float(extra["centre"][1]))
        extent = float(extra["extent"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise IncompatibleModel(f"{Path(path)}: checkpoint lacks its subnetwork metadata ({exc})") from None
    present = tuple(r for r in rooms if (labels == r).any())
    if not present:
        raise IncompatibleModel(f"{Path(path)}: none of the rooms {rooms} of subnetwork {nid} is on the map")
    model.eval()
    with torch.inference_mode(False):
        cache = build_cache(model, centre, extent, rooms_bbox(grid, labels, present), resolution)
    return SubnetField(nid, present, cache)


def load_fields(
    checkpoints: dict[int, Path],
    grid: GridMap,
    labels: npt.NDArray[np.int32],
    resolution: float,
    device: str = "cpu",
) -> list[SubnetField]:
    """Every checkpoint of a bundle as a cache; all must share one model configuration."""
    fields: list[SubnetField] = []
    model: ModelConfig | None = None
    for nid, ck in sorted(checkpoints.items()):
        f = load_field(ck, grid, labels, resolution, model, device)
        if f.id != nid:
            raise IncompatibleModel(f"{ck}: holds subnetwork {f.id}, the manifest says {nid}")
        model = f.cache.model
        fields.append(f)
    return fields


def planner_from_bundle(
    path: str | os.PathLike[str],
    options: PlannerOptions,
    grid: GridMap | None = None,
    resolution: float = 0.10,
    device: str = "cpu",
) -> tuple[Planner, BundleContent]:
    """A Planner serving a bundle; ``grid`` replaces the bundle's map (the same world, read
    from its own file) when given and of the same size."""
    b = load_bundle(path)
    g = b.grid if grid is None else grid
    if g.data.shape != b.labels.shape:
        raise InvalidBundle(f"{path}: the bundle's rooms cover {b.labels.shape} cells, the map has {g.data.shape}")
    fields = load_fields(b.checkpoints, g, b.labels, resolution, device)
    planner = Planner(options)
    planner.set_roadmap(g, b.layout, fields)
    return planner, b
