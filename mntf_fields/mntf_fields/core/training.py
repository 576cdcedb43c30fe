"""Self-supervised training of a time field on the Eikonal equation (paper Eqs. 3-6, TDM).

For a batch of pairs with ground-truth speeds and normals at both ends:

* Eikonal ``L_E = (sqrt(S* |grad T|) - 1)^2`` at each end (``S = 1 / |grad T|``, autograd);
* temporal difference ``L_TD = (T - T(q', other) - dt / S*)^2`` with ``q' = q - dt S* grad T``
  (one step along the optimal policy, the target without gradient), zero where ``T < dt/S*``;
* normal alignment ``L_N = (1 - S*) |S* grad T - N*|^2``, with ``N*`` pointing to the obstacle
  (near a wall the arrival time grows towards it: the sign the prototype and the field agree on);
* causality weight ``L_C = exp(-c T)`` (detached), so short pairs are learned first;
``L = mean[(l_E L_E + l_TD L_TD + l_N L_N) L_C]``.

The loop is seeded, bounded by iterations and training time (:func:`training_clock`), keeps in-memory snapshots and rolls
back (halving the learning rate) when the loss jumps above ``rollback_factor`` x the recent
best or turns NaN; training continues from the current weights when called again (a room grew).
Every ``validate_every`` steps the network rolls out held-out pairs of its domain (Sec. IV.C's
success criterion: the halves meet, the path stays in C-free); the best weights on them are
kept, and training stops once it has :func:`converged` (every pair succeeded in
``converge_validations`` validations in a row).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import torch

from mntf_common.core.grid import GridMap
from mntf_fields.core.config import FieldConfig, LossConfig
from mntf_fields.core.domain import Domain, ObstacleTransform, PairBatch, build_domain, sample_pairs
from mntf_fields.core.model import TimeField


def pick_device(name: str) -> torch.device:
    if name.startswith("cuda") and torch.cuda.is_available():
        return torch.device(name)
    return torch.device("cpu")


def loss_terms(model: TimeField, b: dict[str, torch.Tensor], cfg: LossConfig) -> tuple[torch.Tensor, dict[str, float]]:
    n = b["qs"].shape[0]
    # One encoder pass for both ends (and one more for both TD steps): the encoder dominates.
    q = torch.cat([b["qs"], b["qg"]]).requires_grad_(True)
    z = model.encode(q)
    zs, zg = z[:n], z[n:]
    t = model.metric(zs, zg)
    (grad,) = torch.autograd.grad(t.sum(), [q], create_graph=True)
    gs, gg = grad[:n], grad[n:]
    ss, sg = b["ss"], b["sg"]
    le = (torch.sqrt(ss * gs.norm(dim=-1) + 1e-9) - 1.0) ** 2 + (torch.sqrt(sg * gg.norm(dim=-1) + 1e-9) - 1.0) ** 2
    total = cfg.eikonal * le
    ltd = torch.zeros_like(le)
    if cfg.use_td:
        with torch.no_grad():
            q_next = torch.cat([b["qs"] - cfg.dt * ss[:, None] * gs, b["qg"] - cfg.dt * sg[:, None] * gg])
            zn = model.encode(q_next)
            tgt_s = model.metric(zn[:n], zg) + cfg.dt / ss
            tgt_g = model.metric(zs, zn[n:]) + cfg.dt / sg
        ltd = torch.where(t > cfg.dt / sg, (t - tgt_g) ** 2, 0.0) + torch.where(t > cfg.dt / ss, (t - tgt_s) ** 2, 0.0)
        total = total + cfg.td * ltd
    lno = torch.zeros_like(le)
    if cfg.use_normal:
        lno = (1.0 - ss) * ((ss[:, None] * gs - b["ns"]) ** 2).sum(-1) + (1.0 - sg) * (
            (sg[:, None] * gg - b["ng"]) ** 2
        ).sum(-1)
        total = total + cfg.normal * lno
    if cfg.causality > 0:
        total = total * torch.exp(-cfg.causality * t.detach())
    loss = total.mean()
    parts = {
        "eikonal": float(le.detach().mean()),
        "td": float(ltd.detach().mean()),
        "normal": float(lno.detach().mean()),
    }
    return loss, parts


@dataclass
class TrainState:
    """What a trainer keeps per subnetwork between training slices."""

    model: TimeField
    optimiser: torch.optim.Optimizer
    iterations: int = 0
    train_time: float = 0.0  # [s]
    loss: float = math.nan
    lr: float = 0.0
    rollbacks: int = 0
    history: list[float] = field(default_factory=list)
    validation: float = math.nan  # [1] share of validation rollouts that met without collision
    best_validation: float = -1.0
    best_weights: dict[str, torch.Tensor] | None = None
    perfect_streak: int = 0  # [1] validations in a row at which every rollout succeeded


def new_state(cfg: FieldConfig) -> TrainState:
    torch.manual_seed(cfg.seed)
    model = TimeField(cfg.model, cfg.seed).to(pick_device(cfg.train.device))
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.train.lr, weight_decay=cfg.train.weight_decay)
    return TrainState(model=model, optimiser=opt, lr=cfg.train.lr)


def _to_torch(batch: PairBatch, idx: np.ndarray, device: torch.device) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(getattr(batch, k)[idx]).to(device) for k in ("qs", "qg", "ss", "sg", "ns", "ng")}


def converged(state: TrainState, cfg: FieldConfig) -> bool:
    """Whether ``state`` has converged: its last ``TrainConfig.converge_validations``
    validations all succeeded on every pair. Measured on kth_50010535_PLAN1 (docs/benchmarks.md,
    "Training until converged"), held-out success did not rise after that point, while training
    on to the whole area-scaled budget took two thirds of a bundle's time."""
    k = cfg.train.converge_validations
    return k > 0 and cfg.train.validate_pairs > 0 and state.perfect_streak >= k


def best_so_far(state: TrainState) -> TimeField:
    """A copy of the model holding the weights that scored best on the validation rollouts so
    far (the current ones when they are at least as good, or before any validation): what the
    planner uses of a network still learning."""
    model = copy.deepcopy(state.model)
    if state.best_weights is not None and state.best_validation > state.validation:
        model.load_state_dict(state.best_weights)
    return model


def restore_best(state: TrainState) -> None:
    """Keep the weights that scored best on the validation rollouts (if better than the last)."""
    if state.best_weights is not None and state.best_validation > state.validation:
        state.model.load_state_dict(state.best_weights)
        state.validation = state.best_validation


def validation_score(model: TimeField, dom: Domain, cfg: FieldConfig, pairs: tuple[np.ndarray, np.ndarray]) -> float:
    """Share of rollouts that meet and keep the robot in C-free (the planner's success, cheaply)."""
    from mntf_fields.core.rollout import rollout

    a, b = pairs
    ro = rollout(model, dom, a, b, cfg.rollout)
    ok = [bool(ro.met[i]) and float(dom.clearance(ro.paths[i]).min()) >= -1e-6 for i in range(len(a))]
    return float(np.mean(ok))


def training_clock(device: torch.device) -> Callable[[], float]:
    """[s] the clock training budgets are measured on: the training thread's CPU time on the
    CPU, so that other processes sharing the cores (the whole stack, during exploration) do
    not cut a network short: under that load a 10 s wall budget bought 200 steps, not 1200.
    On a GPU the work happens off-thread, so wall time."""
    return time.thread_time if device.type == "cpu" else time.perf_counter


def train(
    state: TrainState,
    dom: Domain,
    cfg: FieldConfig,
    iterations: int | None = None,
    time_budget: float | None = None,
    pairs: PairBatch | None = None,
    final_validation: bool = True,
    progress: Callable[[TrainState, float], None] | None = None,
) -> TrainState:
    """Train ``state`` in place for at most ``iterations`` steps / ``time_budget`` seconds
    (defaults: the config's, scaled by :meth:`TrainConfig.scale` of the domain's area).
    ``progress(state, seconds)`` is called every ``snapshot_every`` iterations."""
    tc = cfg.train
    torch.set_num_threads(tc.threads)
    device = next(state.model.parameters()).device
    rng = np.random.default_rng(cfg.seed + state.iterations)
    pool = pairs if pairs is not None else sample_pairs(dom, cfg.sampling, rng)
    steps, seconds = tc.limits(dom.area)  # explicit limits are taken as given
    n_iter = steps if iterations is None else iterations
    budget = seconds if time_budget is None else time_budget
    snapshot = (copy.deepcopy(state.model.state_dict()), copy.deepcopy(state.optimiser.state_dict()))
    best = math.inf
    # Rollout success does not fall monotonically with the loss (saddles appear and vanish as
    # the field trains), so the weights kept are the best on held-out rollouts.
    val_pairs = None
    if tc.validate_pairs > 0 and len(dom.valid) > 1:
        # Pairs a path joins: a pair across two pieces of C-free fails on every network.
        vi, vj = dom.same_piece_pairs(np.random.default_rng(cfg.seed + 7), tc.validate_pairs)
        val_pairs = (dom.valid[vi], dom.valid[vj])
    ema = math.nan
    clock = training_clock(device)
    t0 = clock()
    val_cost = 0.0  # [s] of one validation: kept inside the budget
    for _ in range(n_iter):
        if clock() - t0 > budget - (val_cost if final_validation else 0.0) or converged(state, cfg):
            break
        idx = rng.integers(len(pool.qs), size=tc.batch_pairs)
        loss, _ = loss_terms(state.model, _to_torch(pool, idx, device), cfg.loss)
        value = float(loss.detach())
        if not math.isfinite(value) or (math.isfinite(best) and value > tc.rollback_factor * max(best, 1e-12) * 4):
            # NaN or a blow-up: back to the last snapshot with half the learning rate.
            state.model.load_state_dict(snapshot[0])
            state.optimiser.load_state_dict(snapshot[1])
            state.lr *= 0.5
            for grp in state.optimiser.param_groups:
                grp["lr"] = state.lr
            state.rollbacks += 1
            continue
        state.optimiser.zero_grad(set_to_none=True)
        loss.backward()
        state.optimiser.step()
        state.iterations += 1
        ema = value if not math.isfinite(ema) else 0.9 * ema + 0.1 * value
        state.history.append(value)
        if val_pairs is not None and state.iterations % tc.validate_every == 0:
            tv = clock()
            score = validation_score(state.model, dom, cfg, val_pairs)
            val_cost = clock() - tv
            state.validation = score
            state.perfect_streak = state.perfect_streak + 1 if score >= 1.0 else 0
            if score >= state.best_validation:
                state.best_validation, state.best_weights = score, copy.deepcopy(state.model.state_dict())
        if state.iterations % tc.snapshot_every == 0:
            if ema <= tc.rollback_factor * best or not math.isfinite(best):
                snapshot = (copy.deepcopy(state.model.state_dict()), copy.deepcopy(state.optimiser.state_dict()))
            best = min(best, ema)
            if progress is not None:
                progress(state, clock() - t0)
    if val_pairs is not None and final_validation and not converged(state, cfg):
        state.validation = validation_score(state.model, dom, cfg, val_pairs)
        restore_best(state)
    state.train_time += clock() - t0
    state.loss = ema
    return state


def train_subnetwork(
    grid: GridMap,
    mask: npt.NDArray[np.bool_],
    cfg: FieldConfig,
    subnetwork: int,
    entries: npt.NDArray[np.float64] | None = None,
    transform: ObstacleTransform | None = None,
) -> tuple[TrainState, Domain]:
    """One subnetwork trained offline to its budget (a bundle's): its domain on ``mask``'s
    cells of ``grid``, a network seeded with ``cfg.seed + subnetwork``, trained with ``cfg``."""
    dom = build_domain(grid, mask, cfg.speed, entries, transform=transform)
    state = new_state(replace(cfg, seed=cfg.seed + subnetwork))
    train(state, dom, cfg)
    return state, dom


def checkpoint_extra(subnetwork: int, rooms: list[int], dom: Domain, state: TrainState) -> dict[str, object]:
    """What a checkpoint records beside the weights for the planner to use it: the subnetwork,
    its rooms and the domain's normalisation (``centre``, ``extent``)."""
    return {
        "subnetwork": subnetwork,
        "rooms": [int(r) for r in rooms],
        "centre": [float(v) for v in dom.centre],
        "extent": float(dom.extent),
        "iterations": state.iterations,
    }
