"""Kept segments (SegmentStore): reused across roadmap builds, carried by bundles, checked
before use, and lazy encoder tables built only when a query needs them (core, no DDS)."""

from __future__ import annotations

import io
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from test_live_map import RES, _checkpoint, four_rooms

from mntf_common.core.files import sha256_file
from mntf_common.core.grid import GridMap
from mntf_fields.core.cache import CacheOptions, LazyCache
from mntf_planner.core.bundle import (
    SEGMENTS,
    BundleContent,
    load_bundle,
    save_bundle,
    segments_from_arrays,
    segments_to_arrays,
)
from mntf_planner.core.clearance import ClearanceMap, path_is_safe
from mntf_planner.core.hierarchical import SegmentStore
from mntf_planner.core.models import FieldLoader, planner_from_bundle
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import InvalidBundle

OPTIONS = PlannerOptions(robot_radius=0.2)


def _world(tmp_path: Path):  # type: ignore[no-untyped-def]
    """Four rooms in a row, each with an (untrained) network of its own."""
    grid, layout = four_rooms()
    layout = replace(layout, room_subnet={k: k for k in range(1, 5)})
    cks = {k: _checkpoint(tmp_path / f"n{k}.safetensors", k, [k], (41 * (k - 0.5) * RES, 1.05)) for k in range(1, 5)}
    return grid, layout, cks


def _fields(loader: FieldLoader, grid, layout, cks):  # type: ignore[no-untyped-def]
    return [loader.field(p, grid, layout.labels) for p in cks.values()]


def _pool_builds(loader: FieldLoader) -> int:
    """Tiles the loader's pools evaluated."""
    assert loader.pool is not None
    return sum(p.builds for p in loader.pool.pools)


def test_a_second_build_from_the_kept_store_rolls_nothing_out(tmp_path: Path) -> None:
    grid, layout, cks = _world(tmp_path)
    first_loader = FieldLoader(CacheOptions())
    planner = Planner(OPTIONS)
    first = planner.set_roadmap(grid, layout, _fields(first_loader, grid, layout, cks))
    assert _pool_builds(first_loader) > 0 and planner.segments.pairs
    # Another planner (a restart) starting from the store: same roadmap, no table evaluated.
    loader = FieldLoader(CacheOptions())
    again = Planner(OPTIONS, planner.segments).set_roadmap(grid, layout, _fields(loader, grid, layout, cks))
    assert _pool_builds(loader) == 0
    assert first.edge.keys() == again.edge.keys()
    for k, seg in first.edge.items():
        assert np.array_equal(seg.points, again.edge[k].points) and seg.neural == again.edge[k].neural
    # New weights for one network: only its room is rolled out again.
    _checkpoint(cks[2], 2, [2], (41 * 1.5 * RES, 1.2))
    fresh = FieldLoader(CacheOptions())
    fields = _fields(fresh, grid, layout, cks)
    Planner(OPTIONS, planner.segments).set_roadmap(grid, layout, fields)
    assert _pool_builds(fresh) > 0
    assert [f.cache.resident for f in fields] == [False, True, False, False]  # type: ignore[union-attr]


def test_a_kept_segment_that_no_longer_fits_the_map_is_planned_again(tmp_path: Path) -> None:
    grid, layout, cks = _world(tmp_path)
    planner = Planner(OPTIONS)
    first = planner.set_roadmap(grid, layout, _fields(FieldLoader(), grid, layout, cks))
    # Every kept segment replaced by a straight line through the walls of its room's corners.
    store = planner.segments
    for key, seg in list(store.pairs.items()):
        if seg is not None:
            bad = np.vstack([seg.points[0], [0.0, 0.0], seg.points[-1]])
            store.pairs[key] = replace(seg, points=bad)
    rebuilt = Planner(OPTIONS, store).set_roadmap(grid, layout, _fields(FieldLoader(), grid, layout, cks))
    cmap = ClearanceMap(grid, 0.2)
    assert rebuilt.edge.keys() == first.edge.keys()
    assert all(path_is_safe(cmap, s.points) for s in rebuilt.edge.values())
    # A kept segment that does not run between its two entry points is not used either.
    for key, seg in list(store.pairs.items()):
        if seg is not None:
            store.pairs[key] = replace(seg, points=seg.points[: max(len(seg.points) // 2, 1)])
    shifted = Planner(OPTIONS, store).set_roadmap(grid, layout, _fields(FieldLoader(), grid, layout, cks))
    for k, seg in shifted.edge.items():
        assert np.allclose(seg.points[[0, -1]], first.edge[k].points[[0, -1]])


def test_stubs_are_kept_by_the_cells_around_their_entry_point() -> None:
    """A second build takes every stub from the store, the same points; a wall put next to
    one entry point makes that entry point's stubs be found again, and only those."""
    from mntf_common.core.grid import OCCUPIED
    from mntf_planner.core.hierarchical import RoadmapOptions, build_roadmap

    grid, layout = four_rooms()
    options = RoadmapOptions()
    store = SegmentStore()
    cmap = ClearanceMap(grid, 0.2)
    first = build_roadmap(grid, cmap, layout, [], options, store)
    assert first.stubs and len(store.stubs) >= len(first.stubs)
    kept = dict(store.stubs)
    again = build_roadmap(grid, cmap, layout, [], options, store)
    assert store.stubs.keys() == kept.keys()
    assert again.stubs.keys() == first.stubs.keys()
    assert all(np.array_equal(v, first.stubs[k]) for k, v in again.stubs.items())
    # A wall cell in the box of the first entry point only (the boxes reach 2.5 m, the entry
    # points are 2 m apart): on its far side.
    d = layout.doors[0]
    r, c = (int(v) for v in grid.world_to_cell(d.x, d.y))
    data = grid.data.copy()
    data[r + 6, c - 30] = OCCUPIED
    moved = grid.with_data(data)
    build_roadmap(moved, ClearanceMap(moved, 0.2), layout, [], options, store)
    new_keys = store.stubs.keys() - kept.keys()
    assert len(new_keys) == 2  # that entry point's stubs, one per room it joins
    assert len(kept.keys() - store.stubs.keys()) == len(new_keys)


def test_only_segments_near_cells_no_longer_safe_are_checked_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """After a build the store knows which kept segments passed the check on its map; on the
    next map only those near a cell that was safe and is not any more are checked again (and
    planned anew where they fail), the rest are taken as they are; a map placed so that the
    last one is not inside it gets every segment checked."""
    from mntf_common.core.grid import OCCUPIED
    from mntf_planner.core import hierarchical
    from mntf_planner.core.hierarchical import RoadmapOptions, build_roadmap

    grid, layout = four_rooms()
    options, store = RoadmapOptions(), SegmentStore()
    build_roadmap(grid, ClearanceMap(grid, 0.2), layout, [], options, store)
    assert store.checked is not None and len(store.valid) == len(store.grid) > 0
    checked: list[int] = []
    real = hierarchical.paths_safe

    def counting(cmap, paths):  # type: ignore[no-untyped-def]
        checked.append(len(paths))
        return real(cmap, paths)

    monkeypatch.setattr(hierarchical, "paths_safe", counting)
    build_roadmap(grid, ClearanceMap(grid, 0.2), layout, [], options, store)
    assert checked[0] == 0  # the same map: nothing to check again
    # A post in room 2 on its segment's line: that one segment is checked, fails, is planned anew.
    seg2 = next(v for v in store.grid.values() if v is not None and v[:, 0].mean() < 41 * 2 * RES)
    x, y = (seg2[0] + seg2[-1]) / 2  # the middle of room 2, 1 m from either doorway
    r, c = (int(v) for v in grid.world_to_cell(x, y))
    data = grid.data.copy()
    data[r - 1 : r + 2, c - 1 : c + 2] = OCCUPIED
    posted = grid.with_data(data)
    checked.clear()
    rm = build_roadmap(posted, ClearanceMap(posted, 0.2), layout, [], options, store)
    assert checked[0] == 1
    cm = ClearanceMap(posted, 0.2)
    assert all(path_is_safe(cm, seg.points) for seg in rm.edge.values())
    # The same cells one cell further along: the grid's placement moved, the old map is not inside.
    shifted = GridMap(data, RES, RES, 0.0)
    kept = sum(v is not None for v in store.grid.values())
    checked.clear()
    build_roadmap(shifted, ClearanceMap(shifted, 0.2), layout, [], options, store)
    assert kept == 2 and checked[0] == kept


def _bundle(tmp_path: Path) -> tuple[Path, Planner]:
    grid, layout, cks = _world(tmp_path)
    planner = Planner(OPTIONS)
    rm = planner.set_roadmap(grid, layout, _fields(FieldLoader(), grid, layout, cks))
    content = BundleContent(grid, layout.labels, rm.layout.doors, layout.room_subnet, (), cks, {}, planner.segments)
    return save_bundle(tmp_path / "bundle", content), planner


def test_a_bundle_carries_its_segments_and_loads_without_evaluating_a_network(tmp_path: Path) -> None:
    path, planner = _bundle(tmp_path)
    b = load_bundle(path)
    assert b.segments is not None
    assert b.segments.grid.keys() == planner.segments.grid.keys()
    assert b.segments.pairs.keys() == planner.segments.pairs.keys()
    served, _ = planner_from_bundle(path, OPTIONS)
    rm = served.roadmap
    assert rm is not None and rm.bank is not None
    pool = next(c.pool for c in rm.bank.caches if isinstance(c, LazyCache))
    assert pool.builds == 0 and rm.edge.keys() == planner.roadmap.edge.keys()  # type: ignore[union-attr]
    out = served.plan((0.5, 1.05), (7.7, 1.05))  # rooms 1 to 4: tiles of the two end rooms only
    assert path_is_safe(ClearanceMap(rm.grid, 0.2), out.points)
    assert pool.builds > 0 and [c.resident for c in rm.bank.caches] == [True, False, False, True]  # type: ignore[union-attr]


def test_bad_segment_files_are_refused_by_name(tmp_path: Path) -> None:
    path, planner = _bundle(tmp_path)
    manifest = json.loads((path / "manifest.json").read_text())

    def write(arrays: dict[str, np.ndarray], pickled: bool = False) -> None:
        buf = io.BytesIO()
        np.savez(buf, allow_pickle=pickled, **arrays)
        (path / SEGMENTS).write_bytes(buf.getvalue())
        manifest["segments"]["sha256"] = sha256_file(path / SEGMENTS)  # the attacker vouches for it
        (path / "manifest.json").write_text(json.dumps(manifest))

    good = segments_to_arrays(planner.segments)
    (path / SEGMENTS).write_bytes((path / SEGMENTS).read_bytes()[:-10])
    with pytest.raises(InvalidBundle, match="SHA-256"):
        load_bundle(path)
    write({**good, "pair_offsets": good["pair_offsets"][::-1].copy()})
    with pytest.raises(InvalidBundle, match="segments.npz: pair_offsets"):
        load_bundle(path)
    write({**good, "pair_points": np.full_like(good["pair_points"], np.nan)})
    with pytest.raises(InvalidBundle, match="finite"):
        load_bundle(path)
    write({k: v for k, v in good.items() if k != "pair_cost"})
    with pytest.raises(InvalidBundle, match="pair_cost"):
        load_bundle(path)
    write({**good, "pair_room": np.array([object()] * len(good["pair_room"]), dtype=object)}, pickled=True)
    with pytest.raises(InvalidBundle, match="segments.npz"):
        load_bundle(path)
    (path / SEGMENTS).unlink()
    (path / SEGMENTS).symlink_to(tmp_path / "n1.safetensors")
    with pytest.raises(InvalidBundle, match="outside the bundle"):
        load_bundle(path)
    # What it wrote reads back as it was.
    store = segments_from_arrays(good)
    assert store.pairs.keys() == planner.segments.pairs.keys() and isinstance(store, SegmentStore)


@pytest.mark.parametrize("name", ["ipa_lab_c_scan", "ipa_office_d"])
def test_fields_kept_per_goal_give_the_segments_of_one_march_per_pair(name: str) -> None:
    """A build with a store solves one FMM field per entry of a room and reuses it for every
    pair bound there; the segments are those of one march per pair (a build without a store),
    point for point, on real plans with rooms of many entries."""
    from conftest import shared_world

    from mntf_common.core.world import load_world
    from mntf_mapping.core.graph import GraphOptions
    from mntf_mapping.core.pipeline import RoomGraphBuilder
    from mntf_mapping.core.rooms import SegmentationOptions
    from mntf_planner.core.hierarchical import DoorNode, RoadmapOptions, RoomLayout, build_roadmap

    grid = load_world(shared_world(name)).grid
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid)
    layout = RoomLayout(
        rg.segmentation.labels.astype(np.int32),
        tuple(DoorNode(d.id, d.x, d.y, d.rooms) for d in rg.doors),
        {r: -1 for r in rg.segmentation.rooms},
    )
    cmap = ClearanceMap(grid, 0.35)
    plain = build_roadmap(grid, cmap, layout, [], RoadmapOptions())
    store = SegmentStore()
    kept = build_roadmap(grid, cmap, layout, [], RoadmapOptions(), store)
    assert max(len(v) for v in kept.room_doors.values()) >= 4  # rooms where fields are shared
    assert plain.edge.keys() == kept.edge.keys() and len(store.grid) > 10
    for k, seg in plain.edge.items():
        assert np.array_equal(seg.points, kept.edge[k].points), k
    assert np.array_equal(plain.dist, kept.dist)
