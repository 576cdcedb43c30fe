"""Checkpoints: weights + the run's config + the domain's normalisation, written atomically.

A checkpoint written with one configuration refuses to load into a model of another (the
shapes would not match, or worse, silently would): the saved config must equal the expected.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from mntf_fields.core.config import FieldConfig
from mntf_fields.core.model import TimeField
from mntf_fields.errors import CheckpointError

FORMAT = 1


def save_checkpoint(path: str | os.PathLike[str], model: TimeField, cfg: FieldConfig, extra: dict[str, Any]) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "config": cfg.to_dict(), "state_dict": model.state_dict(), "extra": extra}
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    os.close(fd)
    try:
        torch.save(payload, tmp)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p


def load_checkpoint(
    path: str | os.PathLike[str], expected: FieldConfig | None = None, device: str = "cpu"
) -> tuple[TimeField, FieldConfig, dict[str, Any]]:
    p = Path(path)
    try:
        payload = torch.load(p, map_location=device, weights_only=False)
    except FileNotFoundError:
        raise CheckpointError(f"{p}: checkpoint not found") from None
    except Exception as exc:  # noqa: BLE001 - torch raises many types for a corrupt file
        raise CheckpointError(f"{p}: unreadable checkpoint ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(
            f"{p}: not an mntf field checkpoint (format {payload.get('format') if isinstance(payload, dict) else '?'})"
        )
    cfg = FieldConfig.from_dict(payload["config"])
    if expected is not None and cfg.model != expected.model:
        raise CheckpointError(
            f"{p}: written with model config {json.dumps(cfg.to_dict()['model'])}, expected {json.dumps(expected.to_dict()['model'])}"
        )
    model = TimeField(cfg.model, cfg.seed)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise CheckpointError(f"{p}: weights do not fit the saved config ({exc})") from None
    return model.to(device), cfg, payload.get("extra", {})
