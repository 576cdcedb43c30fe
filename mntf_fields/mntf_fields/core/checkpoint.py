"""Checkpoints: weights + the run's config + the domain's normalisation, written atomically.

Format 2 is a safetensors file: the network's tensors, and in its string metadata the format
number, the training config and the extra entries (subnetwork id, rooms, ``centre``,
``extent``, iterations, ...) as JSON. Neither part can carry code, so a checkpoint from a
message, a service request or a downloaded bundle is safe to open; the pickled format 1
(``.pt``, read with ``torch.load``) is refused by name, never unpickled.

A checkpoint written with one configuration refuses to load into a model of another (the
shapes would not match, or worse, silently would): the saved config must equal the expected.

The file's bytes are the checkpoint's wire form too (:func:`checkpoint_bytes`): the trainer
serves them over DDS to a planner on another machine, named by their SHA-256 (:func:`digest`),
and the planner checks that digest and then reads them like any file (:func:`read_checkpoint`).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save

from mntf_common.core.files import atomic_write_bytes
from mntf_fields.core.config import FieldConfig
from mntf_fields.core.model import TimeField
from mntf_fields.errors import CheckpointError

FORMAT = 2
SUFFIX = ".safetensors"
# Largest checkpoint read: a subnetwork's network is about 0.5 MB; anything far larger is not one.
MAX_BYTES = 64 * 1024 * 1024


def _plain(value: Any) -> Any:
    """JSON for numpy scalars and arrays in ``extra``."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def checkpoint_bytes(model: TimeField, cfg: FieldConfig, extra: dict[str, Any]) -> bytes:
    """``model`` with ``cfg`` and ``extra`` (JSON-serialisable) as a format 2 checkpoint's bytes."""
    tensors = {k: v.detach().to("cpu").contiguous() for k, v in model.state_dict().items()}
    meta = {
        "mntf_format": str(FORMAT),
        "config": json.dumps(cfg.to_dict()),
        "extra": json.dumps(extra, default=_plain),
    }
    return save(tensors, metadata=meta)


def digest(data: bytes) -> str:
    """The SHA-256 of a checkpoint's bytes, hex: what names one version of a network's weights."""
    return hashlib.sha256(data).hexdigest()


def save_checkpoint(path: str | os.PathLike[str], model: TimeField, cfg: FieldConfig, extra: dict[str, Any]) -> Path:
    """Write ``model`` with ``cfg`` and ``extra`` (JSON-serialisable) to ``path``, atomically."""
    return atomic_write_bytes(path, checkpoint_bytes(model, cfg, extra))


def read_checkpoint(path: str | os.PathLike[str]) -> tuple[dict[str, torch.Tensor], FieldConfig, dict[str, Any]]:
    """The tensors, config and extra entries of a checkpoint file; CheckpointError otherwise."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except FileNotFoundError:
        raise CheckpointError(f"{p}: checkpoint not found") from None
    except OSError as exc:
        raise CheckpointError(f"{p}: unreadable checkpoint ({exc.strerror})") from None
    if not p.is_file():
        raise CheckpointError(f"{p}: not a regular file")
    if size > MAX_BYTES:
        raise CheckpointError(f"{p}: {size} bytes, more than any field checkpoint ({MAX_BYTES})")
    try:
        with safe_open(str(p), framework="pt", device="cpu") as f:
            meta = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 - safe_open is not a mapping
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        with open(p, "rb") as fh:
            head = fh.read(2)
        # torch.save writes a zip ('PK'), older torch and pickle.dump a pickle (protocol byte 0x80).
        if head == b"PK" or head[:1] == b"\x80":
            raise CheckpointError(
                f"{p}: a pickled (torch.save) checkpoint; mntf reads only safetensors checkpoints "
                "(format 2) and never unpickles: rebuild the bundle with this version"
            ) from None
        raise CheckpointError(f"{p}: unreadable checkpoint ({type(exc).__name__}: {exc})") from None
    if meta.get("mntf_format") != str(FORMAT):
        raise CheckpointError(f"{p}: not an mntf field checkpoint (format {meta.get('mntf_format')!r})")
    try:
        cfg = FieldConfig.from_dict(json.loads(meta["config"]))
        extra = json.loads(meta.get("extra", "{}"))
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"{p}: malformed checkpoint metadata ({type(exc).__name__}: {exc})") from None
    if not isinstance(extra, dict):
        raise CheckpointError(f"{p}: malformed checkpoint metadata (extra is not an object)")
    m = cfg.model
    sizes = (m.fourier_features, m.width, m.blocks, m.latent_groups, m.group_size)
    # The model is built from this config before the weights are checked against it: sizes
    # that a 64 MB file cannot hold would only exhaust memory.
    if not all(isinstance(v, int) and 0 < v <= 4096 for v in sizes):
        raise CheckpointError(f"{p}: implausible model config {json.dumps(cfg.to_dict()['model'])}")
    return tensors, cfg, extra


def load_checkpoint(
    path: str | os.PathLike[str], expected: FieldConfig | None = None, device: str = "cpu"
) -> tuple[TimeField, FieldConfig, dict[str, Any]]:
    """A checkpoint as a model on ``device``; CheckpointError naming the file and the problem."""
    p = Path(path)
    tensors, cfg, extra = read_checkpoint(p)
    if expected is not None and cfg.model != expected.model:
        raise CheckpointError(
            f"{p}: written with model config {json.dumps(cfg.to_dict()['model'])}, expected {json.dumps(expected.to_dict()['model'])}"
        )
    try:
        model = TimeField(cfg.model, cfg.seed)
        model.load_state_dict(tensors)
    except (RuntimeError, ValueError, TypeError) as exc:
        raise CheckpointError(f"{p}: weights do not fit the saved config ({exc})") from None
    if not all(bool(torch.isfinite(t).all()) for t in tensors.values() if t.is_floating_point()):
        raise CheckpointError(f"{p}: weights hold NaN or infinite values")
    return model.to(device), cfg, extra
