"""Encoder grid cache: the field's latent code and its gradient on a grid, for fast queries.

The time field is ``T(qs, qg) = D(f(qs), f(qg))`` (paper Sec. IV.B.2); only the encoder ``f``
is expensive, and it depends on one point. So ``f`` and its Jacobian ``df/dq`` are evaluated
once per trained network on a regular grid over the domain's bounding box (``resolution``
metres apart; the Jacobian by two forward-mode passes), and a query interpolates both
bilinearly. The metric ``D`` and its gradient are closed-form:

    d = zs - zg,   a_gk = |d_gk|,   w_gk = softmax_k(temperature * a_gk)
    T = time_scale * sum_g (logsumexp_k(temperature * a_gk) - ln K) / temperature
    dT/dzs = time_scale * w * sign(d),   grad_qs T = (dT/dzs) . J(qs),   grad_qg T = -(dT/dzs) . J(qg)

A rollout step then costs a few numpy operations on a handful of rows (microseconds), instead
of a forward and backward pass through the network. The rollout rule is the same as
:func:`mntf_fields.core.rollout.rollout` (bidirectional, constant step along -grad T).

A table costs memory in proportion to the area it covers (192 values per node); a building of
20,000 m^2 would need gigabytes for all of them. :class:`LazyCache` describes a table without
evaluating it, and a :class:`TablePool` builds the tables on first use and drops the least
recently used ones beyond its byte budget, so that memory is bounded by the budget, not by the
building.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import torch

from mntf_fields.core.config import ModelConfig, RolloutConfig
from mntf_fields.core.domain import Domain
from mntf_fields.core.model import TimeField
from mntf_fields.core.rollout import Rollout

TABLE_DTYPES = ("float16", "float32")


@dataclass(frozen=True)
class CacheOptions:
    """How encoder tables are built.

    The table is interpolated bilinearly, and the rollout only follows the direction of the
    gradient it yields, so neither needs the network's full float32 precision nor a node per
    map cell; both cost memory in proportion to the area served (192 values per node).
    """

    # float16 halves the memory with the same answers (benchmarks/planner_memory.py: 177/200
    # pairs neural only on kth_50010535_PLAN1, as float32). A coarser spacing saves more (0.15 m:
    # a quarter of the float16 tables' memory again) but rolls out fewer pairs neurally on
    # large rooms (169/200 there), so 0.10 m stays the default (docs/benchmarks.md).
    resolution: float = 0.10  # [m] node spacing
    dtype: str = "float16"  # table precision, one of TABLE_DTYPES (float16 halves the memory)
    # Tables held at once by a planner; beyond it the least recently used are dropped and
    # built again on their next use (a few tenths of a second each). 256 MB holds every table
    # of a 4,000 m^2 building at the defaults. 0: every table built at load and kept.
    budget_mb: float = 256.0  # [MB]
    # Lazy tables are built and dropped a tile at a time: small enough that a rollout's first
    # visit evaluates little beyond the cells it crosses (16 nodes: 1.6 m, about 8 ms a tile).
    tile: int = 16  # [nodes] side of a tile

    def __post_init__(self) -> None:
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"cache resolution must be a positive number of metres, got {self.resolution}")
        if self.dtype not in TABLE_DTYPES:
            raise ValueError(f"cache dtype must be one of {TABLE_DTYPES}, got {self.dtype!r}")
        if not (self.budget_mb >= 0 and math.isfinite(self.budget_mb)):
            raise ValueError(f"cache budget must be a finite number of MB >= 0, got {self.budget_mb}")
        if not (isinstance(self.tile, int) and 2 <= self.tile <= 1024):
            raise ValueError(f"cache tile must be a whole number of nodes in 2 .. 1024, got {self.tile}")

    @property
    def budget(self) -> int:
        """[bytes] ``budget_mb``."""
        return int(self.budget_mb * 2**20)


@dataclass(frozen=True, eq=False)
class FieldCache:
    """One network's encoder table over its domain's bounding box."""

    table: npt.NDArray[np.floating]  # (H*W, 3L): z, dz/dx, dz/dy at each node (normalised units)
    rows: int
    cols: int
    origin: tuple[float, float]  # [normalised] position of node (0, 0)
    step: float  # [normalised] node spacing
    model: ModelConfig
    centre: tuple[float, float]  # [m] the domain's normalisation
    extent: float  # [m]

    @property
    def nbytes(self) -> int:
        return int(self.table.nbytes)

    def gather(self, nodes: npt.NDArray[np.int64]) -> npt.NDArray[np.floating]:
        """Table rows of flat node indices (any shape)."""
        return self.table[nodes]

    def predict_time(self, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Predicted travel time [m at unit speed] between points ``a`` and ``b`` [m]."""
        return FieldBank([self]).predict_time(a, b, np.zeros(len(np.reshape(a, (-1, 2))), dtype=np.int64))

    def rollout(self, starts: npt.NDArray[np.float64], goals: npt.NDArray[np.float64], cfg: RolloutConfig) -> Rollout:
        n = len(np.reshape(starts, (-1, 2)))
        return FieldBank([self]).rollout(starts, goals, np.zeros(n, dtype=np.int64), cfg)


def _axes(
    bbox: tuple[float, float, float, float], resolution: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """[m] node coordinates along x and y over ``bbox``, padded by one node on each side."""
    x0, y0, x1, y1 = bbox
    xs = np.arange(x0 - resolution, x1 + resolution + resolution, resolution)
    ys = np.arange(y0 - resolution, y1 + resolution + resolution, resolution)
    return xs, ys


@dataclass(frozen=True, eq=False)
class LazyCache:
    """One network's encoder table described but not evaluated: its nodes are built by
    ``pool`` tile by tile (``options.tile`` nodes a side) as queries reach them, and may be
    dropped again to keep the pool within its budget. Everything else a :class:`FieldBank`
    reads (the node grid, the normalisation) is known without them."""

    network: TimeField
    centre: tuple[float, float]  # [m] the domain's normalisation
    extent: float  # [m]
    bbox: tuple[float, float, float, float]  # [m] (xmin, ymin, xmax, ymax) the queries visit
    options: CacheOptions
    pool: TablePool
    rows: int = field(init=False)
    cols: int = field(init=False)
    origin: tuple[float, float] = field(init=False)  # [normalised] position of node (0, 0)
    step: float = field(init=False)  # [normalised] node spacing
    model: ModelConfig = field(init=False)

    def __post_init__(self) -> None:
        m = self.network.cfg
        if 3 * m.latent_groups * m.group_size != self.pool.width:
            raise ValueError(f"the network's latent size {m.latent_groups * m.group_size} is not its pool's")
        if self.options.tile != self.pool.tile or self.options.dtype != self.pool.options.dtype:
            raise ValueError("a lazy cache's tile size and dtype must be its pool's")
        xs, ys = _axes(self.bbox, self.options.resolution)
        c, e = self.centre, self.extent
        object.__setattr__(self, "rows", len(ys))
        object.__setattr__(self, "cols", len(xs))
        object.__setattr__(self, "origin", (float((xs[0] - c[0]) / e), float((ys[0] - c[1]) / e)))
        object.__setattr__(self, "step", self.options.resolution / e)
        object.__setattr__(self, "model", self.network.cfg)

    @property
    def tiles(self) -> tuple[int, int]:
        """Tiles along y and x."""
        t = self.options.tile
        return -(-self.rows // t), -(-self.cols // t)

    @property
    def nbytes(self) -> int:
        """Bytes of the tiles held now."""
        return self.pool.held(self) * self.pool.page_bytes

    @property
    def resident(self) -> bool:
        return self.pool.held(self) > 0

    def gather(self, nodes: npt.NDArray[np.int64]) -> npt.NDArray[np.floating]:
        """Table rows of flat node indices (any shape), building the tiles they lie on."""
        return self.pool.gather(self, nodes)

    def build(self) -> FieldCache:
        """The whole table at once (what the tiles add up to)."""
        with torch.inference_mode(False):
            return build_cache(self.network, self.centre, self.extent, self.bbox, self.options)

    def tile_nodes(self, tile: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """Flat indices of the nodes of ``tile`` in the table and within the tile."""
        t = self.options.tile
        _, tc = self.tiles
        i0, j0 = (tile // tc) * t, (tile % tc) * t
        gi, gj = np.meshgrid(
            np.arange(i0, min(i0 + t, self.rows)), np.arange(j0, min(j0 + t, self.cols)), indexing="ij"
        )
        return (gi * self.cols + gj).ravel(), ((gi - i0) * t + (gj - j0)).ravel()

    def tile_points(self, tile: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
        """[m] (n, 2) positions of the nodes of ``tile`` and their index within the tile."""
        nodes, local = self.tile_nodes(tile)
        xs, ys = _axes(self.bbox, self.options.resolution)
        i, j = np.divmod(nodes, self.cols)
        return np.column_stack([xs[j], ys[i]]), local


class TablePool:
    """Pages of :class:`LazyCache` tables (one tile each) within ``budget`` bytes.

    A page holds one tile's nodes (``tile`` x ``tile`` rows of the table). The pages live in
    one buffer allocated untouched, so the memory resident grows only as pages are filled;
    past the budget the least recently used pages are reused. A query's cold tiles are
    evaluated together, a few milliseconds each, so a first query into a room costs the
    tiles its rollout crosses, not the room's whole table. Thread-safe (one lock)."""

    def __init__(self, options: CacheOptions, width: int) -> None:
        """Within ``options.budget`` (> 0), pages of ``options.tile`` nodes a side of ``width``
        values (3 x the latent size of the networks it serves) in ``options.dtype``."""
        if options.budget <= 0:
            raise ValueError(f"table pool budget must be > 0 bytes, got {options.budget}")
        if width <= 0:
            raise ValueError(f"table pool width must be > 0 values, got {width}")
        self.options = options
        self.tile = options.tile
        self.width = width
        self.page_bytes = self.tile * self.tile * width * np.dtype(options.dtype).itemsize
        self.pages = max(int(options.budget // self.page_bytes), 1)
        self.budget = self.pages * self.page_bytes  # [bytes] rounded down to whole pages
        self._buffer: npt.NDArray[np.floating] | None = None
        self._owner: list[tuple[LazyCache, int] | None] = [None] * self.pages
        self._used = np.zeros(self.pages, dtype=np.int64)  # tick of last use, 0: free
        self._free = list(range(self.pages - 1, -1, -1))
        self._slots: dict[LazyCache, npt.NDArray[np.int64]] = {}  # tile -> page, -1: not built
        # node -> row of the flat buffer, -1: not built (4 bytes a node against the table's
        # 384: a query whose tiles are all held costs two lookups)
        self._rows: dict[LazyCache, npt.NDArray[np.int32]] = {}
        self._held: dict[LazyCache, int] = {}
        self._tick = 0
        self._lock = threading.Lock()
        self.builds = 0  # tiles evaluated
        self.evictions = 0  # pages reused for another tile

    @property
    def nbytes(self) -> int:
        """Bytes of the pages holding a tile."""
        return (self.pages - len(self._free)) * self.page_bytes

    def __len__(self) -> int:
        """Networks with at least one tile held."""
        return sum(1 for n in self._held.values() if n)

    def held(self, c: LazyCache) -> int:
        """Tiles of ``c`` held."""
        return self._held.get(c, 0)

    def _slots_of(self, c: LazyCache) -> npt.NDArray[np.int64]:
        s = self._slots.get(c)
        if s is None:
            tr, tc = c.tiles
            s = self._slots[c] = np.full(tr * tc, -1, dtype=np.int64)
            self._rows[c] = np.full(c.rows * c.cols, -1, dtype=np.int32)
        return s

    def _flat(self) -> npt.NDArray[np.floating]:
        buf = self._buffer
        assert buf is not None
        return buf.reshape(-1, self.width)

    def gather(self, c: LazyCache, nodes: npt.NDArray[np.int64]) -> npt.NDArray[np.floating]:
        with self._lock:
            slots = self._slots_of(c)
            self._tick += 1
            rows = self._rows[c][nodes]
            if self._buffer is not None and (rows >= 0).all():
                self._used[rows // (self.tile * self.tile)] = self._tick
                held: npt.NDArray[np.floating] = self._flat()[rows]
                return held
            t = self.tile
            _, tc = c.tiles
            i, j = np.divmod(np.asarray(nodes, dtype=np.int64), c.cols)
            tile = (i // t) * tc + (j // t)
            local = (i % t) * t + (j % t)
            need = np.unique(tile)
            if len(need) > self.pages:
                # More tiles than the whole budget in one call: evaluated for it alone.
                alone: npt.NDArray[np.floating] = self._evaluate(c, need)[np.searchsorted(need, tile), local]
                return alone
            cold = need[slots[need] < 0]
            self._used[slots[need[slots[need] >= 0]]] = self._tick  # not reused for the cold ones
            if len(cold):
                self._fill(c, cold, slots)
            page = slots[tile]
            self._used[slots[need]] = self._tick
            buf = self._buffer
            assert buf is not None
            out: npt.NDArray[np.floating] = buf[page, local]
            return out

    def _evaluate(self, c: LazyCache, tiles: npt.NDArray[np.int64]) -> npt.NDArray[np.floating]:
        """(len(tiles), tile * tile, width) table values of ``tiles`` of ``c``."""
        out = np.zeros((len(tiles), self.tile * self.tile, self.width), dtype=self.options.dtype)
        parts = [c.tile_points(int(k)) for k in tiles]
        with torch.inference_mode(False):
            values = encode_points(c.network, np.vstack([p for p, _ in parts]), c.centre, c.extent)
        at = 0
        for n, (p, where) in enumerate(parts):
            out[n, where] = values[at : at + len(p)]
            at += len(p)
        self.builds += len(tiles)
        return out

    def _fill(self, c: LazyCache, tiles: npt.NDArray[np.int64], slots: npt.NDArray[np.int64]) -> None:
        if self._buffer is None:
            # np.empty maps the pages without touching them: resident only once written.
            self._buffer = np.empty((self.pages, self.tile * self.tile, self.width), dtype=self.options.dtype)
        pages = [self._free.pop() for _ in range(min(len(tiles), len(self._free)))]
        self._used[pages] = self._tick  # taken: not to be chosen again below
        short = len(tiles) - len(pages)
        if short:
            busy = self._used == self._tick
            order = np.argsort(np.where(busy, np.iinfo(np.int64).max, self._used), kind="stable")[:short]
            for p in order:
                owner = self._owner[int(p)]
                if owner is not None:
                    oc, ot = owner
                    self._slots[oc][ot] = -1
                    self._rows[oc][oc.tile_nodes(ot)[0]] = -1
                    self._held[oc] -= 1
                    self.evictions += 1
                pages.append(int(p))
        self._buffer[pages] = self._evaluate(c, tiles)
        rows = self._rows[c]
        area = self.tile * self.tile
        for p, k in zip(pages, tiles, strict=True):
            self._owner[p] = (c, int(k))
            slots[int(k)] = p
            nodes, local = c.tile_nodes(int(k))
            rows[nodes] = p * area + local
        self._held[c] = self._held.get(c, 0) + len(pages)

    def warm(self, caches: Iterable[LazyCache], stop: threading.Event | None = None) -> int:
        """Build every tile of ``caches`` in order while free pages remain (nothing is dropped
        for them); returns how many tiles it built. For a thread started after loading, so that
        the first queries find their tiles ready."""
        built = 0
        for c in caches:
            tr, tc = c.tiles
            # 16 tiles a batch (about 0.1 s): a query waits at most that long for the lock.
            for start in range(0, tr * tc, 16):
                if stop is not None and stop.is_set():
                    return built
                with self._lock:
                    slots = self._slots_of(c)
                    cold = np.flatnonzero(slots[start : start + 16] < 0) + start
                    cold = cold[: len(self._free)]
                    if not len(cold):
                        if not self._free:
                            return built
                        continue
                    self._tick += 1
                    self._fill(c, cold, slots)
                    built += len(cold)
        return built

    def retain(self, keep: Iterable[LazyCache]) -> None:
        """Free every page but those of ``keep`` (networks replaced or gone)."""
        wanted = set(keep)
        with self._lock:
            for c in [c for c in self._slots if c not in wanted]:
                slots = self._slots.pop(c)
                self._rows.pop(c, None)
                self._held.pop(c, None)
                for p in slots[slots >= 0]:
                    self._owner[int(p)] = None
                    self._used[int(p)] = 0
                    self._free.append(int(p))


AnyCache = FieldCache | LazyCache


class FieldBank:
    """Several networks' caches queried together, so that queries in different networks roll
    out as one batch (each query carries the index of its network).

    The tables stay the caches' own (no stacked copy): a live planner keeps each cache between
    roadmap builds, and a copy per bank would double what it holds. A :class:`LazyCache`'s
    table is fetched from its pool at each use, so the bank holds none of them itself."""

    def __init__(self, caches: Sequence[AnyCache]) -> None:
        if not caches:
            raise ValueError("a FieldBank needs at least one cache")
        m = caches[0].model
        if any(c.model != m for c in caches):
            raise ValueError("all caches of a bank must share one model configuration")
        self.model = m
        self.caches = tuple(caches)
        self.latent = m.latent_groups * m.group_size
        self.rows = np.array([c.rows for c in caches], dtype=np.int64)
        self.cols = np.array([c.cols for c in caches], dtype=np.int64)
        self.origin = np.array([c.origin for c in caches], dtype=np.float64)
        self.step = np.array([c.step for c in caches], dtype=np.float64)
        self.centre = np.array([c.centre for c in caches], dtype=np.float64)
        self.extent = np.array([c.extent for c in caches], dtype=np.float64)
        # Offsets of a cell's four corners in a table, per network (row-major nodes).
        self.corners = np.column_stack([np.zeros_like(self.cols), np.ones_like(self.cols), self.cols, self.cols + 1])

    @property
    def nbytes(self) -> int:
        """Bytes of the tables held now (a lazy cache's only while its pool holds it)."""
        return sum(c.nbytes for c in self.caches if not isinstance(c, LazyCache) or c.resident)

    def _pages(self) -> int:
        """The fewest pages of the pools behind the bank's lazy caches (0: none lazy)."""
        pages = {c.pool.pages for c in self.caches if isinstance(c, LazyCache)}
        return min(pages) if pages else 0

    def _encode(
        self, q: npt.NDArray[np.float64], net: npt.NDArray[np.int64]
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """Interpolated latent (N, L) and Jacobian (N, 2, L) at normalised points (N, 2)."""
        st = self.step[net]
        cols = self.cols[net]
        u = (q[:, 0] - self.origin[net, 0]) / st
        v = (q[:, 1] - self.origin[net, 1]) / st
        j = np.clip(np.floor(u), 0, cols - 2).astype(np.int64)
        i = np.clip(np.floor(v), 0, self.rows[net] - 2).astype(np.int64)
        fu = np.clip(u - j, 0.0, 1.0).astype(np.float32)
        fv = np.clip(v - i, 0.0, 1.0).astype(np.float32)
        # Bilinear weights of the corners (0, 0), (0, 1), (1, 0), (1, 1), as (N, 4, 1).
        wu = np.stack([1 - fu, fu], axis=1)
        wv = np.stack([1 - fv, fv], axis=1)
        w = (wv[:, :, None] * wu[:, None, :]).reshape(len(q), 4, 1)
        nodes = (i * cols + j)[:, None] + self.corners[net]  # (N, 4) in each query's own table
        out = np.empty((len(q), 3 * self.latent), dtype=np.float32)
        # One gather per network present (queries sorted by network, each run gathered at once).
        order = np.argsort(net, kind="stable")
        cuts = np.flatnonzero(np.diff(net[order])) + 1
        for run in np.split(order, cuts):
            if len(run):
                out[run] = (w[run] * self.caches[int(net[run[0]])].gather(nodes[run])).sum(axis=1)
        m = self.latent
        return out[:, :m], out[:, m:].reshape(len(q), 2, m)

    def _metric(
        self, zs: npt.NDArray[np.float32], zg: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """T (N,) in normalised units and dT/dzs (N, L)."""
        c = self.model
        d = zs - zg
        a = np.abs(d).reshape(len(d), c.latent_groups, c.group_size) * c.temperature
        amax = a.max(axis=-1, keepdims=True)
        e = np.exp(a - amax)
        s = e.sum(axis=-1, keepdims=True)
        t = c.time_scale * ((np.log(s[..., 0]) + amax[..., 0] - math.log(c.group_size)) / c.temperature).sum(axis=-1)
        w = (e / s).reshape(len(d), -1)
        return t, c.time_scale * w * np.sign(d)

    def normalise(self, q: npt.NDArray[np.float64], net: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        return np.asarray((np.asarray(q, dtype=np.float64) - self.centre[net]) / self.extent[net][:, None])

    def predict_time(
        self, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], net: npt.NDArray[np.int64]
    ) -> npt.NDArray[np.float64]:
        """Predicted travel time [m at unit speed] between points ``a`` and ``b`` [m] in ``net``."""
        a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
        b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
        net = np.asarray(net, dtype=np.int64)
        z, _ = self._encode(np.vstack([self.normalise(a, net), self.normalise(b, net)]), np.concatenate([net, net]))
        t, _ = self._metric(z[: len(a)], z[len(a) :])
        return np.asarray(t * self.extent[net], dtype=np.float64)

    def rollout(
        self,
        starts: npt.NDArray[np.float64],
        goals: npt.NDArray[np.float64],
        net: npt.NDArray[np.int64],
        cfg: RolloutConfig,
        visible: Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64]], npt.NDArray[np.bool_]] | None = None,
        visible_every: int = 4,
    ) -> Rollout:
        """Bidirectional rollouts; query ``i`` in network ``net[i]``.

        ``visible(a, b)`` [m], when given, says per pair whether the straight segment between
        the two fronts is free: the halves then meet at once (checked before the first step and
        every ``visible_every`` steps), which ends most queries in open rooms early.

        Every step reads up to four tiles per front of every query still rolling out, so with
        lazy tables the queries run in groups whose tiles take at most half their pool (by
        network, one group after the other): a batch larger than the pool would otherwise
        evaluate its tiles again at every step.
        """
        starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
        goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        net = np.asarray(net, dtype=np.int64)
        groups = self._groups(net)
        if len(groups) <= 1:
            return self._rollout(starts, goals, net, cfg, visible, visible_every)
        paths: list[npt.NDArray[np.float64]] = [np.zeros((0, 2))] * len(net)
        met = np.zeros(len(net), dtype=bool)
        times = np.zeros(len(net), dtype=np.float64)
        steps = np.zeros(len(net), dtype=np.int64)
        for idx in groups:
            ro = self._rollout(starts[idx], goals[idx], net[idx], cfg, visible, visible_every)
            for k, i in enumerate(idx):
                paths[int(i)] = ro.paths[k]
            met[idx], times[idx], steps[idx] = ro.met, ro.times, ro.steps
        return Rollout(paths=paths, met=met, times=times, steps=steps)

    def _groups(self, net: npt.NDArray[np.int64]) -> list[npt.NDArray[np.int64]]:
        """Query indices in groups of at most ``pages / 16`` (8 tiles a query, half the pool)."""
        pages = self._pages()
        cap = max(pages // 16, 1)
        if not pages or len(net) <= cap:
            return [np.arange(len(net))]
        order = np.argsort(net, kind="stable")
        return [order[s : s + cap] for s in range(0, len(order), cap)]

    def _rollout(
        self,
        starts: npt.NDArray[np.float64],
        goals: npt.NDArray[np.float64],
        net: npt.NDArray[np.int64],
        cfg: RolloutConfig,
        visible: Callable[[npt.NDArray[np.float64], npt.NDArray[np.float64]], npt.NDArray[np.bool_]] | None,
        visible_every: int,
    ) -> Rollout:
        qs = self.normalise(starts, net)
        qg = self.normalise(goals, net)
        n = len(qs)
        h_all = cfg.step / self.extent[net]
        meet_all = cfg.meet_distance / self.extent[net]
        hs, hg = [qs.copy()], [qg.copy()]
        steps = np.zeros(n, dtype=np.int64)
        met = np.sqrt(((qs - qg) ** 2).sum(axis=1)) <= meet_all
        active = ~met
        idx = np.flatnonzero(active)
        ext, ctr = self.extent[net][:, None], self.centre[net]
        for it in range(cfg.max_steps):
            if visible is not None and len(idx) and it % max(visible_every, 1) == 0:
                see = visible(qs[idx] * ext[idx] + ctr[idx], qg[idx] * ext[idx] + ctr[idx])
                met[idx[see]] = True
                idx = idx[~see]
            if not len(idx):
                break
            xs, xg, nn, h = qs[idx], qg[idx], net[idx], h_all[idx]
            z, jac = self._encode(np.vstack([xs, xg]), np.concatenate([nn, nn]))
            m = len(idx)
            _, dz = self._metric(z[:m], z[m:])
            gs = (jac[:m] * dz[:, None, :]).sum(axis=2)
            gg = -(jac[m:] * dz[:, None, :]).sum(axis=2)
            lim = np.minimum(0.5 * np.sqrt(((xs - xg) ** 2).sum(axis=1)), h)
            ns = np.maximum(np.sqrt((gs * gs).sum(axis=1)), 1e-12)
            ng = np.maximum(np.sqrt((gg * gg).sum(axis=1)), 1e-12)
            # Step length h (constant) or h / |grad T| (TDM's speed-scaled rule), capped at half the gap.
            ls = np.minimum(h / ns if cfg.speed_scaled else h, lim) / ns
            lg = np.minimum(h / ng if cfg.speed_scaled else h, lim) / ng
            qs[idx] = xs - gs * ls[:, None]
            qg[idx] = xg - gg * lg[:, None]
            steps[idx] += 1
            d = qs[idx] - qg[idx]
            now = np.sqrt((d * d).sum(axis=1)) <= meet_all[idx]
            met[idx[now]] = True
            idx = idx[~now]
            hs.append(qs.copy())
            hg.append(qg.copy())
        times = self.predict_time(starts, goals, net)
        s_hist = np.stack(hs)
        g_hist = np.stack(hg)
        paths = []
        for i in range(n):
            k = int(steps[i]) + 1
            half = np.vstack([s_hist[:k, i], g_hist[:k, i][::-1]])
            paths.append(half * self.extent[net[i]] + self.centre[net[i]])
        return Rollout(paths=paths, met=met, times=times, steps=steps)


def encode_points(
    model: TimeField,
    pts: npt.NDArray[np.float64],
    centre: tuple[float, float],
    extent: float,
    chunk: int = 2048,
) -> npt.NDArray[np.float32]:
    """(N, 3L) rows z, dz/dx, dz/dy of the encoder at points [m] (normalised units), the
    Jacobian in forward mode per point (``vmap(jacfwd)``: the value once and both directions
    in one pass, a third faster than two ``jvp`` passes with the same numbers), ``chunk``
    points at a time (larger chunks only hold more memory, on one core no faster)."""
    q = torch.as_tensor((pts - np.array(centre)) / extent, dtype=torch.float32)
    dev = next(model.parameters()).device

    def one(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = model.encode(x[None])[0]
        return z, z

    jac_z = torch.func.vmap(torch.func.jacfwd(one, has_aux=True))
    parts = []
    with torch.no_grad():
        for s in range(0, len(q), chunk):
            jac, z = jac_z(q[s : s + chunk].to(dev))  # (n, L, 2), (n, L)
            parts.append(torch.cat([z, jac[..., 0], jac[..., 1]], dim=-1).cpu())
    if not parts:
        return np.zeros((0, 3 * model.cfg.latent_groups * model.cfg.group_size), dtype=np.float32)
    return np.asarray(torch.cat(parts).numpy(), dtype=np.float32)


def build_cache(
    model: TimeField,
    centre: tuple[float, float],
    extent: float,
    bbox: tuple[float, float, float, float],
    options: CacheOptions = CacheOptions(),
    chunk: int = 2048,
) -> FieldCache:
    """Evaluate the encoder and its Jacobian every ``options.resolution`` [m] over ``bbox``.

    ``centre`` and ``extent`` [m] are the network's normalisation (its domain's, saved in the
    checkpoint); ``bbox`` = (xmin, ymin, xmax, ymax) [m] is the region queries will visit.
    """
    resolution = options.resolution
    xs, ys = _axes(bbox, resolution)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    table = encode_points(model, pts, centre, extent, chunk).astype(options.dtype)
    return FieldCache(
        table=table,
        rows=len(ys),
        cols=len(xs),
        origin=(float((xs[0] - centre[0]) / extent), float((ys[0] - centre[1]) / extent)),
        step=resolution / extent,
        model=model.cfg,
        centre=(float(centre[0]), float(centre[1])),
        extent=float(extent),
    )


def cache_for_domain(model: TimeField, dom: Domain, options: CacheOptions = CacheOptions()) -> FieldCache:
    """:func:`build_cache` over the bounding box of a training domain's cells."""
    rows, cols = np.nonzero(dom.mask)
    x0, y0 = dom.grid.cell_to_world(rows.min(), cols.min())
    x1, y1 = dom.grid.cell_to_world(rows.max(), cols.max())
    r = 0.5 * dom.grid.resolution
    bbox = (float(x0) - r, float(y0) - r, float(x1) + r, float(y1) + r)
    return build_cache(model, dom.centre, dom.extent, bbox, options)
