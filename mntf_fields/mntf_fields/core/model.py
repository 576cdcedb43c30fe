"""The neural arrival-time field T(qs, qg) = D(f(qs), f(qg)) (TDM, paper Sec. IV.B.2).

Encoder ``f = g(gamma(q))``: random Fourier features ``gamma(q) = [sin, cos](2 pi q B)`` with
``B`` drawn once from a normal truncated at +-2 (times ``fourier_scale``), then a PirateNet-style
gated residual MLP: gates ``u = sin(U gamma)``, ``v = sin(V gamma)``, per block
``f = u * sin(W1 x) + v * (1 - sin(W1 x))``, the same with ``W2`` on ``f``, ``h = sin(W3 g)``,
``x <- x + a (h - x)`` with ``a`` initialised at 0 (every block starts as the identity), a final
linear layer to the latent code, normalised per sample.

Metric ``D``: the latent difference is split into groups; ``T = time_scale * sum_groups
smoothmax_j |zs - zg|_j``, where the smooth max is a log-sum-exp at ``temperature`` minus
``ln(group_size) / temperature`` (zero on the diagonal). A sum (L1) over groups of smooth
L_inf norms: symmetric and zero on the diagonal by construction.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from mntf_fields.core.config import ModelConfig


class TimeField(nn.Module):
    def __init__(self, cfg: ModelConfig, seed: int = 0) -> None:
        super().__init__()
        self.cfg = cfg
        gen = torch.Generator().manual_seed(seed)
        b = torch.empty(2, cfg.fourier_features)
        # Truncated normal by rejection, with the seeded generator.
        flat = torch.randn(4 * b.numel(), generator=gen)
        flat = flat[flat.abs() <= 2.0][: b.numel()]
        self.B: torch.Tensor
        self.register_buffer("B", flat.reshape(b.shape) * cfg.fourier_scale)
        n_in = 2 * cfg.fourier_features
        w = cfg.width
        torch.manual_seed(seed)
        self.u = nn.Linear(n_in, w)
        self.v = nn.Linear(n_in, w)
        self.inp = nn.Linear(n_in, w)
        self.w1 = nn.ModuleList([nn.Linear(w, w) for _ in range(cfg.blocks)])
        self.w2 = nn.ModuleList([nn.Linear(w, w) for _ in range(cfg.blocks)])
        self.w3 = nn.ModuleList([nn.Linear(w, w) for _ in range(cfg.blocks)])
        self.alpha = nn.Parameter(torch.zeros(cfg.blocks))
        self.out = nn.Linear(w, cfg.latent_groups * cfg.group_size)
        for lin in [self.u, self.v, self.inp, self.out, *self.w1, *self.w2, *self.w3]:
            nn.init.xavier_normal_(lin.weight)
            nn.init.zeros_(lin.bias)

    def encode(self, q: torch.Tensor) -> torch.Tensor:
        proj = 2.0 * math.pi * q @ self.B
        gamma = torch.cat([torch.sin(proj), torch.cos(proj)], dim=-1)
        u = torch.sin(self.u(gamma))
        v = torch.sin(self.v(gamma))
        x = torch.sin(self.inp(gamma))
        for k in range(self.cfg.blocks):
            s1 = torch.sin(self.w1[k](x))
            f = u * s1 + v * (1.0 - s1)
            s2 = torch.sin(self.w2[k](f))
            g = u * s2 + v * (1.0 - s2)
            h = torch.sin(self.w3[k](g))
            x = x + self.alpha[k] * (h - x)
        z = self.out(x)
        return torch.nn.functional.layer_norm(z, z.shape[-1:])

    def metric(self, zs: torch.Tensor, zg: torch.Tensor) -> torch.Tensor:
        c = self.cfg
        d = (zs - zg).abs().reshape(*zs.shape[:-1], c.latent_groups, c.group_size)
        smax = (torch.logsumexp(c.temperature * d, dim=-1) - math.log(c.group_size)) / c.temperature
        return c.time_scale * smax.sum(dim=-1)

    def forward(self, qs: torch.Tensor, qg: torch.Tensor) -> torch.Tensor:
        return self.metric(self.encode(qs), self.encode(qg))
