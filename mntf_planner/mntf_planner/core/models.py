"""Trained subnetworks for the planner: checkpoints -> encoder caches (paper Sec. IV.D).

A checkpoint (mntf_fields) holds the weights, the training config and the domain's
normalisation (``centre``, ``extent``); the planner turns each into an encoder cache over the
bounding box of the subnetwork's rooms on the current labels: a
:class:`~mntf_fields.core.cache.LazyCache` whose table a
:class:`~mntf_fields.core.cache.TablePool` builds on first use within its memory budget, or,
with no pool, a :class:`~mntf_fields.core.cache.FieldCache` built at once.
:class:`FieldLoader` keeps the caches of a live map between roadmap builds, rebuilding only
those whose network or rooms changed.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from mntf_common.core.grid import GridMap
from mntf_fields.core.cache import CacheOptions, LazyCache, TablePool, build_cache
from mntf_fields.core.checkpoint import load_checkpoint
from mntf_fields.core.config import FieldConfig, ModelConfig
from mntf_fields.core.model import TimeField
from mntf_fields.errors import CheckpointError
from mntf_planner.core.bundle import BundleContent, load_bundle
from mntf_planner.core.hierarchical import RoomBoxes, RoomIds, SegmentStore, SubnetField, rooms_bbox
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import IncompatibleModel, InvalidBundle


@dataclass(frozen=True, eq=False)
class SubnetCheckpoint:
    """One subnetwork's checkpoint, read and checked: the network and its metadata."""

    model: TimeField
    config: FieldConfig
    id: int
    rooms: tuple[int, ...]  # every room the network was trained on
    centre: tuple[float, float]  # [m] normalisation of its domain
    extent: float  # [m]
    digest: bytes = b""  # of the weights, the model config and the normalisation


def _digest(model: TimeField, cfg: FieldConfig, centre: tuple[float, float], extent: float) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    h.update(repr(cfg.model).encode())
    h.update(repr((centre, extent)).encode())
    for name, t in sorted(model.state_dict().items()):
        h.update(name.encode())
        h.update(t.detach().to("cpu").contiguous().numpy().tobytes())
    return h.digest()


def read_subnet(
    path: str | os.PathLike[str], expected: ModelConfig | None = None, device: str = "cpu"
) -> SubnetCheckpoint:
    """A subnetwork checkpoint; IncompatibleModel naming the file when it cannot be used."""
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
    model.eval()
    return SubnetCheckpoint(model, cfg, nid, rooms, centre, extent, _digest(model, cfg, centre, extent))


def _present(sc: SubnetCheckpoint, boxes: RoomBoxes, name: object) -> tuple[int, ...]:
    present = boxes.present(sc.rooms)
    if not present:
        raise IncompatibleModel(f"{name}: none of the rooms {sc.rooms} of subnetwork {sc.id} is on the map")
    return present


def field_of(
    sc: SubnetCheckpoint,
    grid: GridMap,
    labels: RoomIds,
    cache: CacheOptions,
    name: object = "",
    boxes: RoomBoxes | None = None,
    pool: TablePools | None = None,
) -> SubnetField:
    """The encoder cache of ``sc`` over the bounding box of its rooms on ``labels`` (``boxes``:
    their boxes, when the caller has them): lazy in ``pool``, else built now."""
    boxes = boxes if boxes is not None else RoomBoxes(labels)
    present = _present(sc, boxes, name or f"subnetwork {sc.id}")
    bbox = rooms_bbox(grid, labels, present, boxes)
    key = b""
    if sc.digest:
        geometry = np.round(np.array([*bbox, cache.resolution], np.float64), 6).tobytes() + cache.dtype.encode()
        key = hashlib.blake2b(sc.digest + geometry, digest_size=16).digest()
    if pool is not None:
        lazy = LazyCache(sc.model, sc.centre, sc.extent, bbox, cache, pool.for_model(sc.config.model))
        return SubnetField(sc.id, present, lazy, key)
    with torch.inference_mode(False):
        table = build_cache(sc.model, sc.centre, sc.extent, bbox, cache)
    return SubnetField(sc.id, present, table, key)


def load_field(
    path: str | os.PathLike[str],
    grid: GridMap,
    labels: RoomIds,
    cache: CacheOptions | None = None,
    expected: ModelConfig | None = None,
    device: str = "cpu",
    boxes: RoomBoxes | None = None,
    pool: TablePools | None = None,
) -> SubnetField:
    """One subnetwork's cache from its checkpoint; IncompatibleModel when it cannot be used."""
    sc = read_subnet(path, expected, device)
    return field_of(sc, grid, labels, cache or CacheOptions(), Path(path), boxes, pool)


class TablePools:
    """One :class:`TablePool` per latent size met (a planner's networks share one; a bundle of
    another model gets its own), all within ``cache``'s budget each."""

    def __init__(self, cache: CacheOptions) -> None:
        if cache.budget <= 0:
            raise ValueError("table pools need a cache budget > 0")
        self.cache = cache
        self._pools: dict[int, TablePool] = {}

    def for_model(self, m: ModelConfig) -> TablePool:
        width = 3 * m.latent_groups * m.group_size
        pool = self._pools.get(width)
        if pool is None:
            pool = self._pools[width] = TablePool(self.cache, width)
        return pool

    @property
    def pools(self) -> tuple[TablePool, ...]:
        return tuple(self._pools.values())


def table_pool(cache: CacheOptions) -> TablePools | None:
    """Where a planner keeps its tables under ``cache``'s budget (None: budget 0, every
    table built at once)."""
    return TablePools(cache) if cache.budget > 0 else None


class FieldLoader:
    """Encoder caches for a live map that changes, each built once per version of its inputs.

    A cache depends on the network's weights, on which of its rooms are on the map and on
    their bounding box [m], not on the rest of the map: a room found elsewhere, or a map that
    grew, reuses every other network's cache (building one costs a few tenths of a second). Keys are
    the checkpoint file's identity (path, size, mtime) and those two. :meth:`prune` after each
    roadmap build keeps only what that build used, so memory follows the map being served;
    the tables themselves live in :attr:`pool` (within the options' budget) when there is one.
    Not thread-safe: one roadmap build at a time uses it.
    """

    def __init__(self, cache: CacheOptions | None = None, device: str = "cpu") -> None:
        self._cache = cache or CacheOptions()
        self._device = device
        self.pool = table_pool(self._cache)
        self._subnets: dict[tuple[str, int, int], SubnetCheckpoint] = {}
        self._fields: dict[tuple[object, ...], SubnetField] = {}
        self._used: set[tuple[object, ...]] = set()
        self.built = 0  # caches built since the last prune
        self.reused = 0  # caches reused since the last prune

    def field(self, path: Path, grid: GridMap, labels: RoomIds, boxes: RoomBoxes | None = None) -> SubnetField:
        """``boxes``: the rooms' boxes on ``labels`` (pass one for many calls on the same labels)."""
        boxes = boxes if boxes is not None else RoomBoxes(labels)
        st = path.stat()
        ck = (str(path), st.st_size, st.st_mtime_ns)
        sc = self._subnets.get(ck)
        if sc is None:
            sc = read_subnet(path, device=self._device)
            self._subnets[ck] = sc
        present = _present(sc, boxes, path)
        key = (ck, present, tuple(round(v, 6) for v in rooms_bbox(grid, labels, present, boxes)))
        self._used.add(key)
        hit = self._fields.get(key)
        if hit is None:
            hit = field_of(sc, grid, labels, self._cache, path, boxes, self.pool)
            self._fields[key] = hit
            self.built += 1
        else:
            self.reused += 1
        return hit

    def prune(self) -> None:
        """Forget every cache and checkpoint not used since the last prune."""
        self._fields = {k: v for k, v in self._fields.items() if k in self._used}
        keep = {k[0] for k in self._fields}
        self._subnets = {k: v for k, v in self._subnets.items() if k in keep}
        self._used = set()
        self.built = self.reused = 0
        if self.pool is not None:
            lazy = [f.cache for f in self._fields.values() if isinstance(f.cache, LazyCache)]
            for pool in self.pool.pools:
                pool.retain(lazy)

    def clear(self) -> None:
        self._subnets.clear()
        self._fields.clear()
        self._used.clear()
        if self.pool is not None:
            for pool in self.pool.pools:
                pool.retain(())

    def __len__(self) -> int:
        return len(self._fields)


def load_fields(
    checkpoints: dict[int, Path],
    grid: GridMap,
    labels: RoomIds,
    cache: CacheOptions | None = None,
    device: str = "cpu",
    pool: TablePools | None = None,
) -> list[SubnetField]:
    """Every checkpoint of a bundle as a cache (lazy in ``pool``); all must share one model
    configuration."""
    fields: list[SubnetField] = []
    model: ModelConfig | None = None
    boxes = RoomBoxes(labels)
    for nid, ck in sorted(checkpoints.items()):
        f = load_field(ck, grid, labels, cache, model, device, boxes, pool)
        if f.id != nid:
            raise IncompatibleModel(f"{ck}: holds subnetwork {f.id}, the manifest says {nid}")
        model = f.cache.model
        fields.append(f)
    return fields


def planner_from_bundle(
    path: str | os.PathLike[str],
    options: PlannerOptions,
    grid: GridMap | None = None,
    cache: CacheOptions | None = None,
    device: str = "cpu",
) -> tuple[Planner, BundleContent]:
    """A Planner serving a bundle; ``grid`` replaces the bundle's map (the same world, read
    from its own file) when given and of the same size. Tables are built on first use within
    ``cache``'s budget; the bundle's stored segments spare the roadmap its rollouts."""
    b = load_bundle(path)
    g = b.grid if grid is None else grid
    if g.data.shape != b.labels.shape:
        raise InvalidBundle(f"{path}: the bundle's rooms cover {b.labels.shape} cells, the map has {g.data.shape}")
    cache = cache or CacheOptions()
    fields = load_fields(b.checkpoints, g, b.labels, cache, device, table_pool(cache))
    planner = Planner(options, b.segments if b.segments is not None else SegmentStore())
    planner.set_roadmap(g, b.layout, fields)
    return planner, b
