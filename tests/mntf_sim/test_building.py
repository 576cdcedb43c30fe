"""Procedural buildings: seeded, 3 to 60+ rooms, doorways in range, labels consistent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from mntf_common.core.grid import FREE
from mntf_common.core.world import labels_path_for, load_labels, load_world
from mntf_planner.core.clearance import ClearanceMap
from mntf_sim.core.building import BuildingOptions, generate_building
from mntf_sim.core.heights import load_heights

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("rooms", [3, 10, 24, 64])
def test_rooms_are_labelled_and_reachable(rooms: int) -> None:
    b = generate_building(BuildingOptions(rooms=rooms, seed=rooms))
    free = b.grid.data == FREE
    assert b.room_count >= rooms + 2  # rooms + at least one corridor + the spine
    assert set(np.unique(b.labels[free])) == set(range(1, b.room_count + 1))
    assert not b.labels[~free].any()
    # Every free cell is reachable from every other by the B1 (radius 0.3 m) except furniture nooks.
    safe = ClearanceMap(b.grid, 0.3).safe
    lab, n = ndimage.label(safe)
    sizes = np.bincount(lab.ravel())[1:]
    assert sizes.max() / safe.sum() > 0.99
    # Every room has some cell the robot can stand on.
    for rid in range(1, b.room_count + 1):
        assert (safe & (b.labels == rid)).any(), f"room {rid} is too small for the robot"


def test_seeded_and_deterministic() -> None:
    a = generate_building(BuildingOptions(rooms=8, seed=3))
    b = generate_building(BuildingOptions(rooms=8, seed=3))
    c = generate_building(BuildingOptions(rooms=8, seed=4))
    assert np.array_equal(a.grid.data, b.grid.data) and np.array_equal(a.labels, b.labels)
    assert not np.array_equal(a.grid.data, c.grid.data)


def test_doorways_are_between_08_and_12_m() -> None:
    b = generate_building(BuildingOptions(rooms=12, seed=7, furniture_per_room=(0, 0)))
    # A doorway shows as a run of free cells through a wall row: measure horizontal-wall openings.
    data = b.grid.data
    widths = []
    for r in range(1, data.shape[0] - 1):
        row_wall = (data[r - 1] == FREE) & (data[r + 1] == FREE) & (b.labels[r - 1] != b.labels[r + 1])
        opening = row_wall & (data[r] == FREE)
        lab, n = ndimage.label(opening)
        widths += [float(np.sum(lab == i)) * b.grid.resolution for i in range(1, n + 1)]
    assert widths
    assert min(widths) >= 0.8 - 1e-6 and max(widths) <= 1.2 + 1e-6


def test_shipped_default_world_is_what_the_generator_makes(tmp_path: Path) -> None:
    shipped = ROOT / "mntf_sim" / "worlds" / "default.yaml"
    w = load_world(shipped)
    b = generate_building(BuildingOptions(rooms=8, seed=0))
    assert np.array_equal(w.grid.data, b.grid.data)
    assert np.array_equal(load_labels(labels_path_for(shipped)), b.labels)
    h = load_heights(w.grid, shipped, 2.5)
    assert np.isclose(h[b.heights > 0], b.heights[b.heights > 0], atol=1e-3).all()
