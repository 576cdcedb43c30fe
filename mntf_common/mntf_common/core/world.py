"""Read and write ROS ``map_server`` worlds (YAML metadata + PNG/PGM image).

Implements map_server's conventions exactly (nav2_map_server ``map_io``): the image's row 0 is
the top of the map, the YAML ``origin`` is the pose of the lower-left pixel, and a pixel becomes
occupied / free / unknown by comparing its occupancy probability ``p`` with the thresholds, where
``p = (255 - v) / 255`` (``negate: 0``) or ``p = v / 255`` (``negate: 1``) and ``v`` is the mean
of the colour channels. ``mode: trinary`` (default) and ``scale`` are read the same way for
the purposes of this stack (scale's intermediate values map to 1..99 occupancy); ``raw`` takes
the pixel value as the occupancy value.

A world may come with a ground-truth room label image ``NAME_rooms.png`` (16-bit, 0 = no room,
1..N rooms) of the same size; :func:`load_labels` reads it in grid orientation.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt
import yaml

from mntf_common.core.files import atomic_write_bytes
from mntf_common.core.grid import FREE, OCCUPIED, UNKNOWN, GridMap
from mntf_common.errors import WorldError

# Pixel values map_saver writes in trinary mode.
PIXEL_OCCUPIED = 0
PIXEL_FREE = 254
PIXEL_UNKNOWN = 205


@dataclass(frozen=True)
class WorldMeta:
    """The map_server YAML fields, validated."""

    image: Path  # absolute path of the image
    resolution: float  # [m/cell]
    origin: tuple[float, float, float]  # [m, m, rad] pose of the lower-left pixel
    negate: bool
    occupied_thresh: float  # [1] probability above which a pixel is occupied
    free_thresh: float  # [1] probability below which a pixel is free
    mode: str  # trinary | scale | raw


def _fail(path: Path, problem: str) -> WorldError:
    return WorldError(f"{path}: {problem}")


# Cell sizes a world may have [m]: anything else is a unit mistake, and 1e300 m overflows
# every coordinate computed from it.
RESOLUTION_RANGE = (1e-4, 100.0)


def read_meta(yaml_path: str | os.PathLike[str], confine: bool = False) -> WorldMeta:
    """Parse and validate a map_server YAML file.

    ``confine``: the image must lie in the YAML's directory (a world inside a bundle, or any
    world from an untrusted source); map_server itself allows any path."""
    path = Path(yaml_path)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise _fail(path, "world YAML not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(path, f"cannot read world YAML ({exc})") from None
    except yaml.YAMLError as exc:
        raise _fail(path, f"not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(raw, dict):
        raise _fail(path, "world YAML must be a mapping with image, resolution, origin")
    for key in ("image", "resolution", "origin"):
        if key not in raw:
            raise _fail(path, f"world YAML lacks the required key '{key}'")
    if not isinstance(raw["origin"], (list, tuple)):
        raise _fail(path, f"origin must be a list [x, y, yaw], got {raw['origin']!r}")
    if isinstance(raw["resolution"], bool) or not isinstance(raw["image"], str):
        raise _fail(path, "resolution must be a number and image a file name")
    try:
        resolution = float(raw["resolution"])
        origin_list = [float(v) for v in raw["origin"]]
        negate = bool(int(raw.get("negate", 0)))
        occ = float(raw.get("occupied_thresh", 0.65))
        free = float(raw.get("free_thresh", 0.196))
    except (TypeError, ValueError) as exc:
        raise _fail(path, f"malformed numeric field ({exc})") from None
    if not math.isfinite(resolution) or not RESOLUTION_RANGE[0] <= resolution <= RESOLUTION_RANGE[1]:
        raise _fail(
            path,
            f"resolution must be {RESOLUTION_RANGE[0]:g} to {RESOLUTION_RANGE[1]:g} m per cell, got {raw['resolution']}",
        )
    if len(origin_list) != 3 or not all(math.isfinite(v) for v in origin_list):
        raise _fail(path, f"origin must be three finite numbers [x, y, yaw], got {raw['origin']}")
    if abs(origin_list[2]) > 1e-9:
        raise _fail(path, f"origin yaw {origin_list[2]} rad is not supported (only 0)")
    if not (0.0 <= free <= occ <= 1.0):
        raise _fail(path, f"thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1, got {free}, {occ}")
    mode = str(raw.get("mode", "trinary"))
    if mode not in ("trinary", "scale", "raw"):
        raise _fail(path, f"mode must be trinary, scale or raw, got '{mode}'")
    image = Path(str(raw["image"]))
    if not image.is_absolute():
        image = path.parent / image
    if confine and image.resolve().parent != path.parent.resolve():
        raise _fail(path, f"image {raw['image']!r} lies outside the world's directory")
    return WorldMeta(
        image=image,
        resolution=resolution,
        origin=(origin_list[0], origin_list[1], origin_list[2]),
        negate=negate,
        occupied_thresh=occ,
        free_thresh=free,
        mode=mode,
    )


def _read_image(path: Path, flags: int) -> npt.NDArray[Any]:
    if not path.is_file():
        raise _fail(path, "map image not found")
    img = cv2.imread(str(path), flags)
    if img is None:
        raise _fail(path, "not a readable image (PNG, PGM, ...)")
    return np.asarray(img)


def image_to_grid(img: npt.NDArray[Any], meta: WorldMeta) -> npt.NDArray[np.int8]:
    """Convert a map_server image (row 0 at the top) to grid values (row 0 at the bottom)."""
    if img.ndim == 3:
        channels = img[:, :, :3] if img.shape[2] >= 3 else img
        gray = channels.astype(np.float64).mean(axis=2)
    elif img.ndim == 2:
        gray = img.astype(np.float64)
    else:
        raise _fail(meta.image, f"unexpected image shape {img.shape}")
    if img.dtype == np.uint16:
        gray = gray / 257.0
    if meta.mode == "raw":
        raw = np.clip(gray, -1, 100).astype(np.int8)
        raw[gray > 100] = UNKNOWN
        return np.asarray(np.flipud(raw).copy(), dtype=np.int8)
    p = gray / 255.0 if meta.negate else (255.0 - gray) / 255.0
    out = np.full(gray.shape, UNKNOWN, dtype=np.int8)
    out[p > meta.occupied_thresh] = OCCUPIED
    out[p < meta.free_thresh] = FREE
    if meta.mode == "scale":
        mid = (p >= meta.free_thresh) & (p <= meta.occupied_thresh)
        scaled = 99.0 * (p - meta.free_thresh) / max(meta.occupied_thresh - meta.free_thresh, 1e-9)
        out[mid] = np.clip(np.rint(scaled[mid]), 1, 99).astype(np.int8)
    return np.asarray(np.flipud(out).copy(), dtype=np.int8)


@dataclass(frozen=True, eq=False)
class World:
    """A loaded world: the grid plus where it came from."""

    name: str
    grid: GridMap
    meta: WorldMeta
    yaml_path: Path


def load_world(yaml_path: str | os.PathLike[str], confine: bool = False) -> World:
    """Load a map_server world; raises :class:`WorldError` naming the file and the problem.

    ``confine`` as in :func:`read_meta`."""
    meta = read_meta(yaml_path, confine)
    img = _read_image(meta.image, cv2.IMREAD_UNCHANGED)
    if img.size == 0 or min(img.shape[:2]) < 1:
        raise _fail(meta.image, "map image is empty")
    data = image_to_grid(img, meta)
    grid = GridMap(data, meta.resolution, meta.origin[0], meta.origin[1])
    path = Path(yaml_path)
    return World(name=path.stem, grid=grid, meta=meta, yaml_path=path.resolve())


def labels_path_for(yaml_path: str | os.PathLike[str]) -> Path:
    p = Path(yaml_path)
    return p.with_name(p.stem + "_rooms.png")


def load_labels(path: str | os.PathLike[str], shape: tuple[int, int] | None = None) -> npt.NDArray[np.int32]:
    """Read a 16-bit room label image into grid orientation (row 0 at the bottom)."""
    p = Path(path)
    img = _read_image(p, cv2.IMREAD_UNCHANGED)
    if img.ndim != 2:
        raise _fail(p, f"room label image must be single-channel, got shape {img.shape}")
    if shape is not None and img.shape != shape:
        raise _fail(p, f"room label image is {img.shape}, the world is {shape}")
    return np.flipud(img.astype(np.int32)).copy()


def grid_to_image(data: npt.NDArray[np.int8]) -> npt.NDArray[np.uint8]:
    """Grid values to a trinary map_server image (row 0 at the top)."""
    img = np.full(data.shape, PIXEL_UNKNOWN, dtype=np.uint8)
    img[(data >= 0) & (data < 50)] = PIXEL_FREE
    img[data >= 50] = PIXEL_OCCUPIED
    return np.flipud(img).copy()


def _encode_png(img: npt.NDArray[Any], path: Path) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise WorldError(f"{path}: cannot encode PNG")
    return bytes(buf.tobytes())


def save_world(
    grid: GridMap,
    yaml_path: str | os.PathLike[str],
    labels: npt.NDArray[np.integer[Any]] | None = None,
) -> Path:
    """Write ``grid`` as a trinary map_server world (and optional 16-bit labels), atomically."""
    ypath = Path(yaml_path)
    image_path = ypath.with_suffix(".png")
    atomic_write_bytes(image_path, _encode_png(grid_to_image(grid.data), image_path))
    if labels is not None:
        save_labels(labels, labels_path_for(ypath))
    meta = {
        "image": image_path.name,
        "mode": "trinary",
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin_x), float(grid.origin_y), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,  # map_saver: 205 (p = 0.196078) reads back unknown, 254 free
    }
    atomic_write_bytes(ypath, yaml.safe_dump(meta, sort_keys=False).encode("utf-8"))
    return ypath


def save_labels(labels: npt.NDArray[np.integer[Any]], path: str | os.PathLike[str]) -> Path:
    """Write room labels (grid orientation) as a 16-bit PNG (image orientation), atomically."""
    p = Path(path)
    if labels.size and (labels.min() < 0 or labels.max() > 65535):
        raise WorldError(f"{p}: room labels must lie in 0..65535")
    img = np.flipud(labels.astype(np.uint16))
    atomic_write_bytes(p, _encode_png(img, p))
    return p
