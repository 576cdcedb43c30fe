"""Online training of one network per subnetwork (paper Sec. IV.C), without ROS.

The trainer holds, per subnetwork, its domain (the union of its rooms' cells on the current
map), a :class:`~mntf_fields.core.training.TrainState`, and whether its rooms are confirmed.
``update`` hands it a new map / rooms; a subnetwork whose domain changed (a room grew, or a
confirmed room's cells changed on the map) is marked for training and continues from its
current weights. ``step`` trains one subnetwork for one slice (confirmed ones first, nearest
to done first); a network is finished when all its rooms are confirmed and, since its domain
last changed, it has converged (:func:`~mntf_fields.core.training.converged`) or trained
``iterations`` steps or ``time_budget`` seconds of training time
(:func:`~mntf_fields.core.training.training_clock`). A change of the map inside an unchanged
domain of at most ``TrainConfig.retrain_fraction`` of its free cells keeps the progress (the
domain follows the map while the network trains; a finished one keeps the domain it finished
on).

Taking in a map costs seconds on a large building when every domain is looked at again, while
a scan changes the map near the robot only: ``update`` compares the map and labels with the
ones it took in last (world-anchored, in tiles of ``TILE`` cells) and looks again only at the
subnetworks whose rooms, bounding box or cells inside it changed; the others' signatures would
come out the same.

A restarted trainer resumes from the checkpoints of the run before (:meth:`SubnetTrainer.resume`):
a subnetwork that comes back with the same rooms and the same domain cells continues with its
weights and its progress (a finished one stays finished); one whose domain changed starts its
budget again from those weights instead of from a fresh network.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from scipy import ndimage

from mntf_common.core.grid import GridMap, anchor_offset
from mntf_fields.core.config import FieldConfig
from mntf_fields.core.domain import Domain, ObstacleTransform, build_domain, obstacle_transform
from mntf_fields.core.rollout import predict_time, rollout
from mntf_fields.core.training import TrainState, converged, new_state, restore_best, train, training_clock
from mntf_fields.errors import EmptyDomain

WAITING, TRAINING, TRAINED, FAILED = 0, 1, 2, 3  # mirrors SubnetworkStatus.STATE_*
TILE = 32  # [cells] side of the tiles a map is compared with the one before in


@dataclass
class Subnet:
    id: int
    rooms: tuple[int, ...]
    confirmed: bool
    domain: Domain | None = None
    state: TrainState | None = None
    signature: str = ""
    since_change: int = 0  # iterations since the domain last changed
    time_since_change: float = 0.0  # [s] on the training clock
    status: int = WAITING
    message: str = ""
    mask_key: str = ""  # digest of the domain's cells (world-anchored)
    box: tuple[int, int, int, int] = (0, 0, 0, 0)  # world-anchored rows, cols [start, stop) of its rooms
    # World-anchored keys of its free cells when training last (re)started.
    free_cells: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))
    entries: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True)
class EdgeQuery:
    a: int  # node ids
    b: int
    room: int
    subnet: int
    pa: tuple[float, float]  # [m]
    pb: tuple[float, float]


@dataclass(frozen=True)
class EdgeEstimate:
    a: int
    b: int
    room: int
    subnet: int
    travel_time: float  # [s] at nominal speed
    length: float  # [m] rolled-out path length (straight line when the halves did not meet)


class SubnetTrainer:
    def __init__(self, cfg: FieldConfig, slice_seconds: float = 1.0) -> None:
        self.cfg = cfg
        self.slice_seconds = slice_seconds
        self.nets: dict[int, Subnet] = {}
        self._offers: dict[int, tuple[dict[str, torch.Tensor], dict[str, Any]]] = {}
        self.resumed: list[int] = []  # subnetworks resumed as finished, for the caller to announce
        self._seen: _Seen | None = None  # the map and labels last taken in
        self.looked_at = 0  # subnetworks whose domain the latest update looked at again

    def resume(self, nid: int, weights: dict[str, torch.Tensor], extra: dict[str, Any]) -> None:
        """Offer the weights and progress (checkpoint ``extra``: rooms, mask_key, since_change,
        time_since_change, perfect_streak, iterations) a previous run saved for subnetwork
        ``nid``; used when that subnetwork next appears in :meth:`update`."""
        self._offers[nid] = (weights, extra)

    def _take_offer(self, net: Subnet, mask_key: str) -> None:
        offer = self._offers.pop(net.id, None)
        if offer is None or net.state is not None:
            return
        weights, extra = offer
        state = new_state(replace(self.cfg, seed=self.cfg.seed + net.id))
        try:
            state.model.load_state_dict(weights)
        except RuntimeError:
            return  # written with another model: train afresh
        state.iterations = int(extra.get("iterations", 0))
        net.state = state
        same = extra.get("mask_key") == mask_key and tuple(extra.get("rooms", ())) == net.rooms
        if same:
            net.since_change = int(extra.get("since_change", 0))
            net.time_since_change = float(extra.get("time_since_change", 0.0))
            state.perfect_streak = int(extra.get("perfect_streak", 0))
        net.status = TRAINED if self.finished(net) else TRAINING
        net.message = "resumed from its checkpoint" if same else "warm start from its checkpoint (domain changed)"
        if net.status == TRAINED:
            self.resumed.append(net.id)

    def update(
        self,
        grid: GridMap,
        labels: npt.NDArray[np.int32],
        rooms: dict[int, tuple[int, bool]],  # room id -> (subnetwork id, confirmed)
        entries: dict[int, list[tuple[float, float]]],  # subnetwork id -> entry points [m]
    ) -> None:
        members: dict[int, list[int]] = {}
        for rid, (nid, _) in rooms.items():
            if nid >= 0:
                members.setdefault(nid, []).append(rid)
        for nid in list(self.nets):
            if nid not in members:
                del self.nets[nid]  # its rooms merged away while unconfirmed
        # A domain built alone reads a transform of its crop's neighbourhood (a few per map,
        # each a fraction of the map). When all are rebuilt (the first map, a new resolution),
        # or once the crops built add up to the map's size, one whole-map transform serves the
        # rest, so that an update costs at most about two whole-map transforms.
        transform: ObstacleTransform | None = None
        cropped = 0  # [cells] of the crops built on their own transforms in this update
        seen = _Seen(anchor_offset(grid), grid.resolution, grid.data.copy(), np.array(labels, copy=True))
        dirty = _dirty_tiles(self._seen, seen)
        self._seen = seen
        self.looked_at = 0
        off_r, off_c = seen.anchor
        # Each subnetwork is looked at inside its rooms' bounding box only: with dozens of
        # networks, whole-map masks would cost the trainer about as much per map as a slice.
        boxes = ndimage.find_objects(np.maximum(labels, 0))
        for nid, rids in members.items():
            box = _union_box([boxes[r - 1] for r in rids if 0 < r <= len(boxes) and boxes[r - 1] is not None])
            confirmed = all(rooms[r][1] for r in rids)
            world_box = (box[0].start + off_r, box[0].stop + off_r, box[1].start + off_c, box[1].stop + off_c)
            members_t = tuple(sorted(rids))
            net = self.nets.get(nid)
            if net is None:
                net = Subnet(nid, members_t, confirmed)
                self.nets[nid] = net
            same = net.rooms == members_t and net.box == world_box and net.signature != ""
            net.rooms, net.confirmed, net.box = members_t, confirmed, world_box
            net.entries = np.array(entries.get(nid, []), dtype=np.float64).reshape(-1, 2)
            if same and dirty is not None and not _touches(dirty, box):
                continue  # rooms, box and the cells in it as last time: the same signature
            self.looked_at += 1
            sub_mask = np.isin(labels[box], rids)
            # The domain changes when its cells or the map inside it change (world-anchored: a
            # map growing on the other side moves the origin, not the domain).
            sig = hashlib.sha1(
                np.packbits(sub_mask).tobytes() + grid.data[box].tobytes() + repr((world_box, grid.resolution)).encode()
            ).hexdigest()
            if sig != net.signature:
                net.signature = sig
                mask_key, free_cells = _cell_keys(grid, sub_mask, box)
                changed = np.setxor1d(free_cells, net.free_cells, assume_unique=True).size
                minor = (
                    net.domain is not None
                    and mask_key == net.mask_key
                    and changed <= self.cfg.train.retrain_fraction * max(len(net.free_cells), 1)
                )
                if not minor:  # the baseline stays, so that small changes cannot add up unseen
                    net.mask_key, net.free_cells = mask_key, free_cells
                elif self.finished(net):
                    continue  # nothing trains on it again: keep the domain it finished on
                try:
                    if transform is None and (dirty is None or cropped >= grid.data.size):
                        transform = obstacle_transform(grid)
                    net.domain = build_domain(
                        grid,
                        sub_mask,
                        self.cfg.speed,
                        net.entries,
                        transform=transform,
                        mask_offset=(box[0].start, box[1].start),
                    )
                    if transform is None:
                        cropped += net.domain.mask.size
                except EmptyDomain as exc:
                    net.domain, net.status, net.message = None, FAILED, str(exc)
                    continue
                if minor:
                    continue
                net.since_change, net.time_since_change = 0, 0.0
                if net.state is not None:
                    net.state.perfect_streak = 0  # converged on the domain before
                net.status = TRAINING if net.state is not None else WAITING
                net.message = ""
                self._take_offer(net, mask_key)

    def finished(self, net: Subnet) -> bool:
        t = self.cfg.train
        steps, seconds = t.limits(net.domain.area) if net.domain is not None else (t.iterations, t.time_budget)
        done = net.state is not None and converged(net.state, self.cfg)
        return net.confirmed and (done or net.since_change >= steps or net.time_since_change >= seconds)

    def pending(self) -> list[Subnet]:
        """Networks to train: not finished, and not converged on a domain that has not changed
        since (an unconfirmed room's network waits for its room to grow or be confirmed; once
        confirmed, one more :meth:`step` marks it finished)."""
        return [
            n
            for n in self.nets.values()
            if n.domain is not None
            and (not self.finished(n) or n.status != TRAINED)
            and (n.confirmed or n.state is None or not converged(n.state, self.cfg))
        ]

    def step(self) -> Subnet | None:
        """Train one subnetwork for one slice (confirmed first, nearest done first); None when nothing needs training."""
        todo = self.pending()
        if not todo:
            return None
        # Confirmed networks first, the one closest to its budget first: a finished network is
        # final (its rooms no longer change), and training all of them in turn left none
        # finished when exploration ended. Unconfirmed rooms (still growing) get what is left,
        # least-trained first.
        net = min(todo, key=lambda n: (0, -n.since_change) if n.confirmed else (1, n.since_change))
        assert net.domain is not None
        if net.state is None:
            net.state = new_state(replace(self.cfg, seed=self.cfg.seed + net.id))
        left = self.cfg.train.limits(net.domain.area)[0] - net.since_change
        before = net.state.iterations
        clock = training_clock(next(net.state.model.parameters()).device)
        t0 = clock()
        train(
            net.state,
            net.domain,
            self.cfg,
            iterations=max(left, 1),
            time_budget=self.slice_seconds,
            final_validation=False,
        )
        net.time_since_change += clock() - t0
        net.since_change += net.state.iterations - before
        net.status = TRAINED if self.finished(net) else TRAINING
        if net.status == TRAINED:
            restore_best(net.state)
        return net

    def edge_estimates(self, queries: list[EdgeQuery], nominal_speed: float) -> list[EdgeEstimate]:
        out = []
        by_net: dict[int, list[EdgeQuery]] = {}
        for q in queries:
            by_net.setdefault(q.subnet, []).append(q)
        for nid, qs in by_net.items():
            net = self.nets.get(nid)
            if net is None or net.state is None or net.domain is None:
                continue
            a = np.array([q.pa for q in qs])
            b = np.array([q.pb for q in qs])
            t = predict_time(net.state.model, net.domain, a, b)
            ro = rollout(net.state.model, net.domain, a, b, self.cfg.rollout)
            for i, q in enumerate(qs):
                p = ro.paths[i]
                length = float(np.hypot(*np.diff(p, axis=0).T).sum()) if ro.met[i] else float(np.hypot(*(a[i] - b[i])))
                out.append(EdgeEstimate(q.a, q.b, q.room, nid, float(t[i]) / nominal_speed, length))
        return out


_Box = tuple[slice, slice]


@dataclass(frozen=True, eq=False)
class _Seen:
    """The map and room labels an update took in (copies), and the world-anchored index of
    their cell (0, 0) (:func:`~mntf_common.core.grid.anchor_offset`)."""

    anchor: tuple[int, int]
    resolution: float  # [m]
    data: npt.NDArray[np.int8]
    labels: npt.NDArray[np.integer[Any]]


def _dirty_tiles(before: _Seen | None, now: _Seen) -> npt.NDArray[np.bool_] | None:
    """(ceil(rows / TILE), ceil(cols / TILE)) of ``now``'s map: True where some cell of the tile
    differs from ``before`` at the same place in the world (its occupancy or its room label), or
    lies outside ``before``'s map; None when nothing can be compared (no map before, another
    resolution), so that every subnetwork is looked at."""
    if before is None or before.resolution != now.resolution:
        return None
    h, w = now.data.shape
    bh, bw = before.data.shape
    dr, dc = now.anchor[0] - before.anchor[0], now.anchor[1] - before.anchor[1]  # now (r, c) is before (r + dr, c + dc)
    r0, r1, c0, c1 = max(0, -dr), min(h, bh - dr), max(0, -dc), min(w, bw - dc)
    changed = np.ones((h, w), dtype=bool)
    if r0 < r1 and c0 < c1:
        here, there = np.s_[r0:r1, c0:c1], np.s_[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        changed[here] = (now.data[here] != before.data[there]) | (now.labels[here] != before.labels[there])
    if changed.size == 0:
        return np.zeros((0, 0), dtype=bool)
    rows = np.logical_or.reduceat(changed, np.arange(0, h, TILE), axis=0)
    return np.logical_or.reduceat(rows, np.arange(0, w, TILE), axis=1)


def _touches(dirty: npt.NDArray[np.bool_], box: _Box) -> bool:
    """Whether a changed tile overlaps ``box`` (an empty box counts as changed: look again)."""
    rs, cs = box
    if rs.stop <= rs.start or cs.stop <= cs.start:
        return True
    return bool(dirty[rs.start // TILE : (rs.stop - 1) // TILE + 1, cs.start // TILE : (cs.stop - 1) // TILE + 1].any())


def _union_box(boxes: list[_Box]) -> _Box:
    """The smallest (rows, cols) slice pair holding every box (an empty one for none)."""
    if not boxes:
        return slice(0, 0), slice(0, 0)
    return (
        slice(min(b[0].start for b in boxes), max(b[0].stop for b in boxes)),
        slice(min(b[1].start for b in boxes), max(b[1].stop for b in boxes)),
    )


def _cell_keys(grid: GridMap, sub_mask: npt.NDArray[np.bool_], box: _Box) -> tuple[str, npt.NDArray[np.int64]]:
    """Digest of the cells of ``sub_mask`` (the domain inside ``box``) and the sorted keys of its
    free cells, both in world-anchored cell coordinates (the map's origin moves as it grows)."""
    off_r, off_c = anchor_offset(grid)
    r, c = np.nonzero(sub_mask)
    r, c = r + box[0].start, c + box[1].start
    keys = (r.astype(np.int64) + off_r) * (1 << 32) + (c.astype(np.int64) + off_c)
    free = np.sort(keys[grid.data[r, c] == 0])
    return hashlib.sha1(np.sort(keys).tobytes()).hexdigest(), free
