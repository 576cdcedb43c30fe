"""One configuration per training run (jaxpi style): frozen, saved with every checkpoint."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import Any

from mntf_common.core.robot import ROBOT_RADIUS


@dataclass(frozen=True)
class ModelConfig:
    fourier_features: int = 64  # [1] random frequencies (2x as many sin/cos features)
    fourier_scale: float = 1.0  # [1] std of the frequency matrix in normalised coordinates
    width: int = 64  # [1] hidden width of the gated residual MLP
    blocks: int = 2  # [1] PirateNet blocks
    latent_groups: int = 8  # [1] groups of the latent code (L1 over groups ...)
    group_size: int = 8  # [1] ... of smooth L_inf inside a group
    temperature: float = 10.0  # [1] log-sum-exp temperature of the smooth max
    time_scale: float = 0.2  # [1] multiplies the metric (TDM's 0.2)


@dataclass(frozen=True)
class SpeedConfig:
    robot_radius: float = ROBOT_RADIUS  # [m] C-space = free space eroded by this
    d_min: float = 0.05  # [m] clearance at and below which speed is minimal
    d_max: float = 0.60  # [m] clearance at and above which speed is 1


@dataclass(frozen=True)
class LossConfig:
    eikonal: float = 1e-2  # [1] weight of L_E (paper Eq. 3)
    td: float = 1e-3  # [1] weight of L_TD (Eq. 4)
    normal: float = 1e-3  # [1] weight of L_N (Eq. 5)
    causality: float = 0.5  # [1] L_C = exp(-causality * T); 0 disables
    dt: float = 0.03  # [normalised] TD step
    use_td: bool = True
    use_normal: bool = True


@dataclass(frozen=True)
class SamplingConfig:
    pool_pairs: int = 40_000  # [1] pairs drawn per (re)sampling
    near_fraction: float = 0.5  # [1] pairs whose start lies near an obstacle (paper IV.B.1)
    span_fraction: float = 0.25  # [1] pairs spanning the room (doorway to anywhere, anywhere to anywhere)
    sigma: float = 0.15  # [normalised] std of the goal offset length for near pairs


@dataclass(frozen=True)
class TrainConfig:
    iterations: int = 1500  # [1] optimiser steps at most (the online trainer's; bundles pass 3000)
    time_budget: float = 20.0  # [s] training time limit (the thread's CPU time on cpu: training_clock)
    batch_pairs: int = 256  # [1] (on 2 cores, 256 pairs at 15 ms beat 512 at 40 ms per step)
    lr: float = 1e-3  # [1] AdamW learning rate
    weight_decay: float = 1e-4  # [1]
    rollback_factor: float = 1.5  # [1] a loss this much above the recent best restores a checkpoint
    snapshot_every: int = 100  # [1] iterations between in-memory snapshots
    validate_pairs: int = 100  # [1] rollout pairs scored to keep the best weights (0: off)
    validate_every: int = 250  # [1] iterations between validations
    # Training stops once this many validations in a row succeeded on every pair (0: always
    # the whole budget); online, such a network counts as finished once its rooms are confirmed.
    converge_validations: int = 2  # [1]
    threads: int = 1  # [1] torch CPU threads (two are slower than one for these small tensors)
    device: str = "cpu"  # "cpu" or "cuda" (used when present)
    # Large domains (a ring corridor of several hundred m^2) need more steps than a room of
    # 40 m^2: the budget and the step limit grow with the area up to ``max_scale`` times.
    area_reference: float = 50.0  # [m^2] a domain up to this size gets the plain budget (0: no scaling)
    max_scale: float = 6.0  # [1]
    # A domain whose cells stay the same while at most this share of its free cells change on
    # the map (a scan seeing behind a chair, an undecided cell flipping) keeps its training
    # progress: online, the map changes inside almost every room whenever the robot passes by,
    # and restarting each time would leave few confirmed networks ever finished. Larger
    # changes start the budget again, from the current weights.
    retrain_fraction: float = 0.02  # [1]

    def scale(self, area: float) -> float:
        """[1] budget factor for a domain of ``area`` [m^2]."""
        if self.area_reference <= 0:
            return 1.0
        return float(min(max(area / self.area_reference, 1.0), self.max_scale))

    def limits(self, area: float) -> tuple[int, float]:
        """(steps [1], time [s]) for a domain of ``area`` [m^2]: both scaled by :meth:`scale`."""
        k = self.scale(area)
        return int(self.iterations * k), self.time_budget * k


@dataclass(frozen=True)
class RolloutConfig:
    step: float = 0.05  # [m] step length at full speed
    max_steps: int = 600  # [1] per half
    meet_distance: float = 0.10  # [m] the halves meet within this
    speed_scaled: bool = False  # True: TDM's step h * S; False: constant step h along -grad T


@dataclass(frozen=True)
class FieldConfig:
    model: ModelConfig = dataclasses.field(default_factory=ModelConfig)
    speed: SpeedConfig = dataclasses.field(default_factory=SpeedConfig)
    loss: LossConfig = dataclasses.field(default_factory=LossConfig)
    sampling: SamplingConfig = dataclasses.field(default_factory=SamplingConfig)
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    rollout: RolloutConfig = dataclasses.field(default_factory=RolloutConfig)
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @staticmethod
    def from_dict(d: dict[str, Any]) -> FieldConfig:
        return FieldConfig(
            model=ModelConfig(**d["model"]),
            speed=SpeedConfig(**d["speed"]),
            loss=LossConfig(**d["loss"]),
            sampling=SamplingConfig(**d["sampling"]),
            train=TrainConfig(**d["train"]),
            rollout=RolloutConfig(**d["rollout"]),
            seed=int(d["seed"]),
        )
