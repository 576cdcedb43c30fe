"""map_server world I/O: conventions, the shared worlds, and every bad-input error."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import SHARED_WORLD_NAMES, shared_world

from mntf_common.core.grid import FREE, OCCUPIED, UNKNOWN, GridMap
from mntf_common.core.world import labels_path_for, load_labels, load_world, save_world
from mntf_common.errors import WorldError


def write_world(tmp: Path, img: np.ndarray, **meta: object) -> Path:
    cv2.imwrite(str(tmp / "w.png"), img)
    fields = {
        "image": "w.png",
        "resolution": 0.05,
        "origin": [1.0, -2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    }
    fields.update(meta)
    text = "\n".join(f"{k}: {v}" for k, v in fields.items())
    (tmp / "w.yaml").write_text(text)
    return tmp / "w.yaml"


def test_origin_is_the_lower_left_pixel(tmp_path: Path) -> None:
    img = np.full((4, 6), 254, np.uint8)
    img[0, 0] = 0  # top-left pixel: the highest row of the grid
    img[3, 5] = 205  # bottom-right pixel: grid row 0
    w = load_world(write_world(tmp_path, img))
    g = w.grid
    assert g.data.shape == (4, 6)
    assert g.data[3, 0] == OCCUPIED
    assert g.data[0, 5] == UNKNOWN
    assert g.data[1, 1] == FREE
    # The centre of grid cell (row 3, col 0) sits 3.5 cells above the origin.
    x, y = g.cell_to_world(3, 0)
    assert (float(x), float(y)) == pytest.approx((1.025, -2.0 + 3.5 * 0.05))
    r, c = g.world_to_cell(1.01, -2.0 + 0.01)
    assert (int(r), int(c)) == (0, 0)


def test_negate_inverts_occupancy(tmp_path: Path) -> None:
    img = np.array([[0, 254]], np.uint8)
    g = load_world(write_world(tmp_path, img, negate=1)).grid
    assert g.data.tolist() == [[FREE, OCCUPIED]]


def test_thresholds_are_probabilities(tmp_path: Path) -> None:
    # p = (255 - v) / 255: v=100 -> 0.61 (between thresholds: unknown), v=80 -> 0.69 (occupied)
    img = np.array([[100, 80, 210]], np.uint8)
    g = load_world(write_world(tmp_path, img)).grid
    assert g.data.tolist() == [[UNKNOWN, OCCUPIED, FREE]]


def test_colour_images_use_the_channel_mean(tmp_path: Path) -> None:
    img = np.zeros((1, 2, 3), np.uint8)
    img[0, 1] = (254, 254, 254)
    g = load_world(write_world(tmp_path, img)).grid
    assert g.data.tolist() == [[OCCUPIED, FREE]]


@pytest.mark.parametrize("name", SHARED_WORLD_NAMES)
def test_shared_worlds_load_with_labels(name: str) -> None:
    path = shared_world(name)
    w = load_world(path)
    labels = load_labels(labels_path_for(path), w.grid.data.shape)
    assert w.grid.resolution == pytest.approx(0.05)
    assert labels.max() >= 10
    # Labels mark free space: nearly every labelled cell is free in the map.
    assert np.mean(w.grid.data[labels > 0] == FREE) > 0.95


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    data = rng.choice(np.array([UNKNOWN, FREE, OCCUPIED], np.int8), size=(30, 40))
    grid = GridMap(data, 0.1, -3.0, 4.5)
    labels = rng.integers(0, 5, size=(30, 40))
    path = save_world(grid, tmp_path / "x.yaml", labels=labels)
    back = load_world(path)
    assert np.array_equal(back.grid.data, data)
    assert (back.grid.origin_x, back.grid.origin_y, back.grid.resolution) == (-3.0, 4.5, 0.1)
    assert np.array_equal(load_labels(labels_path_for(path)), labels)
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    ("meta", "problem"),
    [
        ({"resolution": -0.05}, "resolution must be 0.0001 to 100 m per cell"),
        ({"resolution": 1e300}, "resolution must be 0.0001 to 100 m per cell"),
        ({"origin": "100"}, "origin must be a list"),
        ({"image": ["a.png"]}, "image a file name"),
        ({"resolution": "abc"}, "malformed numeric field"),
        ({"origin": [0, 0]}, "origin must be three finite numbers"),
        ({"origin": [0, 0, 1.0]}, "yaw"),
        ({"image": "missing.png"}, "map image not found"),
        ({"mode": "fancy"}, "mode must be"),
        ({"free_thresh": 0.9}, "thresholds"),
    ],
)
def test_bad_worlds_give_one_line_errors(tmp_path: Path, meta: dict, problem: str) -> None:
    path = write_world(tmp_path, np.full((3, 3), 254, np.uint8), **meta)
    with pytest.raises(WorldError) as err:
        load_world(path)
    msg = str(err.value)
    assert problem in msg
    assert "\n" not in msg
    assert str(tmp_path) in msg


def test_unreadable_image_and_missing_yaml(tmp_path: Path) -> None:
    path = write_world(tmp_path, np.full((3, 3), 254, np.uint8))
    (tmp_path / "w.png").write_bytes(b"this is not a png")
    with pytest.raises(WorldError, match="not a readable image"):
        load_world(path)
    with pytest.raises(WorldError, match="world YAML not found"):
        load_world(tmp_path / "nope.yaml")
    (tmp_path / "bad.yaml").write_text("image: [unclosed")
    with pytest.raises(WorldError, match="not valid YAML"):
        load_world(tmp_path / "bad.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(WorldError, match="must be a mapping"):
        load_world(tmp_path / "list.yaml")
