"""Encoder grid cache: interpolated latents, closed-form metric gradient, batched rollouts."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mntf_fields.core.cache import CacheOptions, FieldBank, LazyCache, TablePool, build_cache
from mntf_fields.core.config import ModelConfig, RolloutConfig
from mntf_fields.core.model import TimeField


def _cache(seed: int = 0, res: float = 0.05, dtype: str = "float32"):  # type: ignore[no-untyped-def]
    model = TimeField(ModelConfig(), seed=seed)
    return model, build_cache(model, (2.0, 1.5), 5.0, (0.0, 0.0, 4.0, 3.0), CacheOptions(res, dtype))


def test_cached_time_and_gradient_match_the_network() -> None:
    model, cache = _cache()
    rng = np.random.default_rng(0)
    a = rng.uniform([0.2, 0.2], [3.8, 2.8], (50, 2))
    b = rng.uniform([0.2, 0.2], [3.8, 2.8], (50, 2))
    qa = torch.tensor((a - 2.0 * np.array([1, 0.75])) / 5.0, dtype=torch.float32, requires_grad=True)
    qb = torch.tensor((b - 2.0 * np.array([1, 0.75])) / 5.0, dtype=torch.float32)
    t = model(qa, qb)
    (g,) = torch.autograd.grad(t.sum(), [qa])
    bank = FieldBank([cache])
    net = np.zeros(50, dtype=np.int64)
    t_cache = bank.predict_time(a, b, net) / 5.0
    assert np.allclose(t_cache, t.detach().numpy(), rtol=0.02, atol=2e-3)
    z, jac = bank._encode(bank.normalise(a, net), net)
    zb, _ = bank._encode(bank.normalise(b, net), net)
    _, dz = bank._metric(z, zb)
    g_cache = (jac * dz[:, None, :]).sum(axis=2)  # jac: (N, 2, L)
    cos = (g_cache * g.numpy()).sum(1) / (np.linalg.norm(g_cache, axis=1) * np.linalg.norm(g.numpy(), axis=1))
    assert np.median(cos) > 0.99


def test_bank_batches_queries_of_different_networks() -> None:
    _, c0 = _cache(0, 0.1)
    _, c1 = _cache(1, 0.1)
    bank = FieldBank([c0, c1])
    a = np.array([[1.0, 1.0], [1.0, 1.0]])
    b = np.array([[3.0, 2.0], [3.0, 2.0]])
    cfg = RolloutConfig(step=0.1, meet_distance=0.15, max_steps=200)
    both = bank.rollout(a, b, np.array([0, 1]), cfg)
    alone0 = c0.rollout(a[:1], b[:1], cfg)
    alone1 = c1.rollout(a[1:], b[1:], cfg)
    assert np.allclose(both.paths[0], alone0.paths[0]) and np.allclose(both.paths[1], alone1.paths[0])
    for p, s, g in zip(both.paths, a, b, strict=True):
        assert np.allclose(p[0], s) and np.allclose(p[-1], g)


def test_visibility_meets_at_once_in_the_open() -> None:
    _, cache = _cache()
    bank = FieldBank([cache])
    a, b = np.array([[0.5, 0.5]]), np.array([[3.5, 2.5]])
    cfg = RolloutConfig(step=0.1, meet_distance=0.15, max_steps=300)
    seen = bank.rollout(a, b, np.zeros(1, dtype=np.int64), cfg, lambda p, q: np.ones(len(p), bool))
    assert seen.met[0] and seen.steps[0] == 0 and len(seen.paths[0]) == 2
    blind = bank.rollout(a, b, np.zeros(1, dtype=np.int64), cfg, lambda p, q: np.zeros(len(p), bool))
    assert blind.steps[0] > 0


def test_interleaved_networks_gather_from_their_own_tables() -> None:
    _, c0 = _cache(0, 0.1)
    _, c1 = _cache(1, 0.1)
    bank = FieldBank([c0, c1])
    rng = np.random.default_rng(3)
    a = rng.uniform([0.2, 0.2], [3.8, 2.8], (8, 2))
    b = rng.uniform([0.2, 0.2], [3.8, 2.8], (8, 2))
    net = np.array([1, 0, 0, 1, 1, 0, 1, 0])
    mixed = bank.predict_time(a, b, net)
    for k in (0, 1):
        alone = (c0, c1)[k].predict_time(a[net == k], b[net == k])
        assert np.allclose(mixed[net == k], alone)


def test_half_precision_tables_keep_times_and_paths() -> None:
    _, full = _cache(0, 0.1)
    _, half = _cache(0, 0.1, "float16")
    assert half.table.dtype == np.float16 and half.nbytes * 2 == full.nbytes
    rng = np.random.default_rng(1)
    a = rng.uniform([0.2, 0.2], [3.8, 2.8], (40, 2))
    b = rng.uniform([0.2, 0.2], [3.8, 2.8], (40, 2))
    assert np.allclose(half.predict_time(a, b), full.predict_time(a, b), rtol=5e-3, atol=5e-3)
    cfg = RolloutConfig(step=0.1, meet_distance=0.15, max_steps=200)
    rf, rh = full.rollout(a, b, cfg), half.rollout(a, b, cfg)
    assert (rf.met == rh.met).mean() >= 0.95


@pytest.mark.parametrize(("resolution", "dtype"), [(0.0, "float32"), (float("nan"), "float32"), (0.1, "int8")])
def test_cache_options_refuse_bad_values(resolution: float, dtype: str) -> None:
    with pytest.raises(ValueError, match="cache"):
        CacheOptions(resolution, dtype)


def _pool(tables: float = 0, tile: int = 16) -> TablePool:
    """A pool for the test networks; ``tables``: its budget in whole test tables (0: room for all)."""
    _, probe = _cache(0, 0.1, "float16")
    budget_mb = 64.0 if not tables else tables * probe.nbytes / 2**20
    m = ModelConfig()
    return TablePool(CacheOptions(0.1, budget_mb=budget_mb, tile=tile), 3 * m.latent_groups * m.group_size)


def _lazy(pool: TablePool, seed: int = 0) -> LazyCache:
    opts = CacheOptions(0.1, budget_mb=pool.options.budget_mb, tile=pool.tile)
    return LazyCache(TimeField(ModelConfig(), seed=seed), (2.0, 1.5), 5.0, (0.0, 0.0, 4.0, 3.0), opts, pool)


def test_a_lazy_cache_answers_as_the_built_one_and_builds_only_the_tiles_it_needs() -> None:
    pool = _pool()
    lazy = _lazy(pool)
    built = lazy.build()
    assert (lazy.rows, lazy.cols, lazy.origin, lazy.step) == (built.rows, built.cols, built.origin, built.step)
    assert lazy.nbytes == 0 and len(pool) == 0 and not lazy.resident
    rng = np.random.default_rng(2)
    a = rng.uniform([0.2, 0.2], [3.8, 2.8], (20, 2))
    b = rng.uniform([0.2, 0.2], [3.8, 2.8], (20, 2))
    net = np.zeros(20, dtype=np.int64)
    assert np.allclose(FieldBank([lazy]).predict_time(a, b, net), FieldBank([built]).predict_time(a, b, net), atol=1e-6)
    tr, tc = lazy.tiles
    assert 0 < pool.builds <= tr * tc and lazy.resident
    before = pool.builds
    FieldBank([lazy]).predict_time(a, b, net)
    assert pool.builds == before  # kept
    # One point: only the tiles of its cell's four corners.
    one = _lazy(_pool())
    FieldBank([one]).predict_time(a[:1], a[:1], np.zeros(1, dtype=np.int64))
    assert 1 <= one.pool.builds <= 4 and one.nbytes == one.pool.builds * one.pool.page_bytes
    # Every tile built: the same table, node for node.
    whole = _lazy(_pool())
    nodes = np.arange(whole.rows * whole.cols)
    assert np.array_equal(whole.gather(nodes), built.table)


def test_the_pool_reuses_the_least_recently_used_pages_beyond_its_budget() -> None:
    pool = _pool(tables=1.5, tile=4)
    c = [_lazy(pool, seed=k) for k in range(3)]
    everything = np.arange(c[0].rows * c[0].cols)
    c[0].gather(everything)
    assert pool.evictions == 0 and pool.nbytes <= pool.budget
    c[1].gather(everything[: 14 * c[1].cols])  # four rows of tiles of network 1: more than is free
    assert pool.evictions > 0 and c[1].resident and c[0].resident
    assert pool.nbytes <= pool.budget and pool.held(c[0]) + pool.held(c[1]) == pool.pages
    assert np.array_equal(c[0].gather(everything), c[0].build().table)  # rebuilt as needed
    pool.retain([c[0]])
    assert not c[1].resident and pool.held(c[0]) > 0
    with pytest.raises(ValueError, match="budget"):
        TablePool(CacheOptions(budget_mb=0), 192)
    with pytest.raises(ValueError, match="tile"):
        CacheOptions(tile=1)


def test_rollouts_over_more_tiles_than_the_pool_holds_run_in_groups_with_the_same_answer() -> None:
    small = _pool(tables=0.25, tile=4)
    big = _pool()
    rng = np.random.default_rng(4)
    n = 16 * small.pages  # several groups
    a = rng.uniform([0.5, 0.5], [3.5, 2.5], (n, 2))
    b = rng.uniform([0.5, 0.5], [3.5, 2.5], (n, 2))
    net = np.arange(n) % 4
    cfg = RolloutConfig(step=0.1, meet_distance=0.15, max_steps=40)
    grouped = FieldBank([_lazy(small, seed=k) for k in range(4)]).rollout(a, b, net, cfg)
    whole = FieldBank([_lazy(big, seed=k) for k in range(4)]).rollout(a, b, net, cfg)
    assert small.nbytes <= small.budget
    assert np.array_equal(grouped.met, whole.met) and np.array_equal(grouped.steps, whole.steps)
    assert all(np.allclose(p, q, atol=1e-9) for p, q in zip(grouped.paths, whole.paths, strict=True))


def test_warming_fills_free_pages_and_drops_nothing() -> None:
    import threading

    pool = _pool(tables=1.5, tile=4)
    c = [_lazy(pool, seed=k) for k in range(3)]
    built = pool.warm(c)
    assert built == pool.pages and pool.evictions == 0 and c[0].resident and c[1].resident
    assert not c[2].resident
    stop = threading.Event()
    stop.set()
    assert _pool().warm([_lazy(_pool())], stop) == 0
