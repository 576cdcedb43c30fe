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
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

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

    def __post_init__(self) -> None:
        if not (self.resolution > 0 and math.isfinite(self.resolution)):
            raise ValueError(f"cache resolution must be a positive number of metres, got {self.resolution}")
        if self.dtype not in TABLE_DTYPES:
            raise ValueError(f"cache dtype must be one of {TABLE_DTYPES}, got {self.dtype!r}")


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

    def predict_time(self, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Predicted travel time [m at unit speed] between points ``a`` and ``b`` [m]."""
        return FieldBank([self]).predict_time(a, b, np.zeros(len(np.reshape(a, (-1, 2))), dtype=np.int64))

    def rollout(self, starts: npt.NDArray[np.float64], goals: npt.NDArray[np.float64], cfg: RolloutConfig) -> Rollout:
        n = len(np.reshape(starts, (-1, 2)))
        return FieldBank([self]).rollout(starts, goals, np.zeros(n, dtype=np.int64), cfg)


class FieldBank:
    """Several networks' caches in one table, so that queries in different networks roll out
    together as one batch (each query carries the index of its network)."""

    def __init__(self, caches: list[FieldCache]) -> None:
        if not caches:
            raise ValueError("a FieldBank needs at least one cache")
        m = caches[0].model
        if any(c.model != m for c in caches):
            raise ValueError("all caches of a bank must share one model configuration")
        self.model = m
        self.caches = tuple(caches)
        self.latent = m.latent_groups * m.group_size
        # The tables stay the caches' own (no stacked copy): a live planner keeps each cache
        # between roadmap builds, and a copy per bank would double what it holds.
        self.tables = tuple(c.table for c in caches)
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
        return sum(int(t.nbytes) for t in self.tables)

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
        out = np.empty((len(q), self.tables[0].shape[1]), dtype=np.float32)
        # One gather per network present (queries sorted by network, each run gathered at once).
        order = np.argsort(net, kind="stable")
        cuts = np.flatnonzero(np.diff(net[order])) + 1
        for run in np.split(order, cuts):
            if len(run):
                out[run] = (w[run] * self.tables[int(net[run[0]])][nodes[run]]).sum(axis=1)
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
        """
        starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
        goals = np.asarray(goals, dtype=np.float64).reshape(-1, 2)
        net = np.asarray(net, dtype=np.int64)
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


def build_cache(
    model: TimeField,
    centre: tuple[float, float],
    extent: float,
    bbox: tuple[float, float, float, float],
    options: CacheOptions = CacheOptions(),
    chunk: int = 8192,
) -> FieldCache:
    """Evaluate the encoder and its Jacobian every ``options.resolution`` [m] over ``bbox``.

    ``centre`` and ``extent`` [m] are the network's normalisation (its domain's, saved in the
    checkpoint); ``bbox`` = (xmin, ymin, xmax, ymax) [m] is the region queries will visit.
    """
    x0, y0, x1, y1 = bbox
    resolution = options.resolution
    pad = resolution
    xs = np.arange(x0 - pad, x1 + pad + resolution, resolution)
    ys = np.arange(y0 - pad, y1 + pad + resolution, resolution)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    q = torch.as_tensor((pts - np.array(centre)) / extent, dtype=torch.float32)
    dev = next(model.parameters()).device
    parts = []
    with torch.no_grad():
        for s in range(0, len(q), chunk):
            qc = q[s : s + chunk].to(dev)
            ex = torch.zeros_like(qc)
            ex[:, 0] = 1.0
            ey = torch.zeros_like(qc)
            ey[:, 1] = 1.0
            z, jx = torch.func.jvp(model.encode, (qc,), (ex,))[:2]
            jy = torch.func.jvp(model.encode, (qc,), (ey,))[1]
            parts.append(torch.cat([z, jx, jy], dim=-1).cpu())
    table = torch.cat(parts).numpy().astype(options.dtype)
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
