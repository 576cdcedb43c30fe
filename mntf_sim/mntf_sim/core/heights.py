"""Obstacle heights for the 3-D simulator: ``NAME_heights.png`` beside a world (16-bit, mm).

A world without a heights image gets walls of ``default_height`` on every occupied cell (and
the unknown outside of a building, which the simulator treats as solid).
"""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_common.core.world import save_labels
from mntf_common.errors import WorldError


def heights_path_for(yaml_path: str | os.PathLike[str]) -> Path:
    p = Path(yaml_path)
    return p.with_name(p.stem + "_heights.png")


def save_heights(heights: npt.NDArray[np.floating], yaml_path: str | os.PathLike[str]) -> Path:
    mm = np.clip(np.rint(np.asarray(heights) * 1000.0), 0, 65535).astype(np.int64)
    return save_labels(mm, heights_path_for(yaml_path))


def load_heights(
    grid: GridMap, yaml_path: str | os.PathLike[str] | None, default_height: float
) -> npt.NDArray[np.float32]:
    """[m] obstacle height per cell (grid orientation); 0 on free cells."""
    solid = (grid.data >= 50) | (grid.data < 0)
    heights = np.where(solid, np.float32(default_height), np.float32(0.0)).astype(np.float32)
    if yaml_path is None:
        return heights
    p = heights_path_for(yaml_path)
    if not p.is_file():
        return heights
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None or img.ndim != 2 or img.shape != grid.data.shape:
        raise WorldError(f"{p}: heights image unreadable or not the world's size {grid.data.shape}")
    h = np.flipud(img.astype(np.float32) / 1000.0)
    # Unknown outside cells stay solid at the default height.
    return np.where(grid.data < 0, heights, np.where(solid, np.where(h > 0, h, default_height), 0.0)).astype(np.float32)
