"""Path rollout by following the arrival-time gradient from both ends (TDM's bidirectional rule).

Every query moves its start and its goal at once, ``q <- q - h S(q)^2 grad_q T`` with
``S = 1 / |grad_q T|`` (a step of ``h S`` along the descent direction: slower near walls), until
the two are within ``meet_distance``; the path is the start half followed by the reversed goal
half, in metres in the map frame. All queries of a call advance together as one batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch

from mntf_fields.core.config import RolloutConfig
from mntf_fields.core.domain import Domain
from mntf_fields.core.model import TimeField


@dataclass(frozen=True, eq=False)
class Rollout:
    paths: list[npt.NDArray[np.float64]]  # [m] (N_i, 2) per query, start first
    met: npt.NDArray[np.bool_]  # halves met within the step cap
    times: npt.NDArray[np.float64]  # [m at unit speed] T predicted between the endpoints
    steps: npt.NDArray[np.int64]


def predict_time(
    model: TimeField, dom: Domain, a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Predicted travel time [s at 1 m/s, i.e. metres of unit-speed travel] between points [m]."""
    dev = next(model.parameters()).device
    with torch.no_grad():
        qa = torch.as_tensor(dom.normalise(a), dtype=torch.float32, device=dev)
        qb = torch.as_tensor(dom.normalise(b), dtype=torch.float32, device=dev)
        t = model(qa, qb).cpu().numpy().astype(np.float64)
    return np.asarray(t * dom.extent, dtype=np.float64)


def rollout(
    model: TimeField, dom: Domain, starts: npt.NDArray[np.float64], goals: npt.NDArray[np.float64], cfg: RolloutConfig
) -> Rollout:
    dev = next(model.parameters()).device
    n = len(starts)
    qs = torch.as_tensor(dom.normalise(starts), dtype=torch.float32, device=dev)
    qg = torch.as_tensor(dom.normalise(goals), dtype=torch.float32, device=dev)
    h = cfg.step / dom.extent
    meet = cfg.meet_distance / dom.extent
    hs, hg = [qs.clone()], [qg.clone()]
    active = torch.ones(n, dtype=torch.bool, device=dev)
    steps = torch.zeros(n, dtype=torch.int64, device=dev)
    met = (qs - qg).norm(dim=-1) <= meet
    active &= ~met
    for _ in range(cfg.max_steps):
        if not bool(active.any()):
            break
        a = active
        xs = qs[a].clone().requires_grad_(True)
        xg = qg[a].clone().requires_grad_(True)
        t = model(xs, xg)
        gs, gg = torch.autograd.grad(t.sum(), [xs, xg])
        with torch.no_grad():
            if cfg.speed_scaled:
                # TDM's rule: h S^2 grad T = h S * unit direction (short steps where slow).
                ds = gs / gs.norm(dim=-1, keepdim=True).clamp_min(1e-9) ** 2
                dg = gg / gg.norm(dim=-1, keepdim=True).clamp_min(1e-9) ** 2
            else:
                # Constant step length along the descent direction: near walls the field is
                # slow, and speed-scaled steps would need many times the step budget there.
                ds = gs / gs.norm(dim=-1, keepdim=True).clamp_min(1e-9)
                dg = gg / gg.norm(dim=-1, keepdim=True).clamp_min(1e-9)
            gap = (xs - xg).norm(dim=-1, keepdim=True)
            lim = (0.5 * gap).clamp_max(h)
            step_s = ds * h
            step_g = dg * h
            step_s = step_s * (lim / step_s.norm(dim=-1, keepdim=True).clamp_min(1e-12)).clamp_max(1.0)
            step_g = step_g * (lim / step_g.norm(dim=-1, keepdim=True).clamp_min(1e-12)).clamp_max(1.0)
            new_s = xs - step_s
            new_g = xg - step_g
            qs[a] = new_s
            qg[a] = new_g
            steps[a] += 1
            now_met = (qs - qg).norm(dim=-1) <= meet
            met |= now_met & a
            active &= ~now_met
        hs.append(qs.clone())
        hg.append(qg.clone())
    times = predict_time(model, dom, starts, goals)
    s_hist = torch.stack(hs).cpu().numpy()  # (steps+1, n, 2)
    g_hist = torch.stack(hg).cpu().numpy()
    steps_np = steps.cpu().numpy()
    paths = []
    for i in range(n):
        k = int(steps_np[i]) + 1
        half_s = s_hist[:k, i]
        half_g = g_hist[:k, i][::-1]
        paths.append(dom.denormalise(np.vstack([half_s, half_g])))
    return Rollout(paths=paths, met=met.cpu().numpy(), times=times, steps=steps_np)
