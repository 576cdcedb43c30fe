"""Hierarchical planning core on a real floor plan: roadmap, queries, fallbacks, bundles, A*."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import building, shared_world

from mntf_common.core.grid import OCCUPIED, GridMap
from mntf_common.core.world import load_world
from mntf_fields.core.checkpoint import save_checkpoint
from mntf_fields.core.config import FieldConfig, TrainConfig
from mntf_fields.core.domain import obstacle_transform
from mntf_fields.core.training import checkpoint_extra, train_subnetwork
from mntf_mapping.core.graph import GraphOptions
from mntf_mapping.core.pipeline import RoomGraphBuilder
from mntf_mapping.core.rooms import SegmentationOptions
from mntf_planner.core.astar import plan_astar
from mntf_planner.core.bundle import BundleContent, load_bundle, save_bundle
from mntf_planner.core.clearance import ClearanceMap, path_is_safe, polyline_length, segments_safe
from mntf_planner.core.fmm import plan_fmm
from mntf_planner.core.hierarchical import DoorNode, RoadmapOptions, RoomLayout, align_labels, plan_hierarchical
from mntf_planner.core.models import load_fields, planner_from_bundle
from mntf_planner.core.planner import Planner, PlannerOptions
from mntf_planner.errors import BundleError, BundleNotFound, InvalidBundle, NoNeuralPath, NoRouteInGraph


@pytest.fixture(scope="module")
def freiburg(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """A bundle of ipa_Freiburg52_scan with briefly trained networks (3 s each)."""
    torch.set_num_threads(1)
    grid = load_world(shared_world("ipa_Freiburg52_scan")).grid
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid)
    labels = rg.segmentation.labels.astype(np.int32)
    cfg = FieldConfig(train=TrainConfig(time_budget=3.0))
    tr = obstacle_transform(grid)
    nets: dict[int, list[int]] = {}
    for r, n in rg.subnetworks.items():
        nets.setdefault(n, []).append(r)
    tmp = tmp_path_factory.mktemp("ck")
    cks = {}
    for nid, rooms in sorted(nets.items()):
        st, dom = train_subnetwork(grid, np.isin(labels, rooms), cfg, nid, transform=tr)
        extra = checkpoint_extra(nid, rooms, dom, st)
        cks[nid] = save_checkpoint(tmp / f"subnetwork_{nid:03d}.safetensors", st.model, cfg, extra)
    doors = tuple(DoorNode(d.id, d.x, d.y, d.rooms) for d in rg.doors)
    content = BundleContent(grid, labels, doors, dict(rg.subnetworks), (), cks, {"world": "freiburg"})
    path = save_bundle(tmp_path_factory.mktemp("b") / "bundle", content)
    return grid, path


def test_a_rooms_fallback_domain_is_the_room_dilated_plus_discs_at_its_entries() -> None:
    """Every room of a real plan: its cells dilated by ``room_margin`` 3 x 3 squares, plus a
    disc of ``door_snap / resolution + room_margin`` cells around each of its entry points."""
    from scipy import ndimage

    from mntf_planner.core.hierarchical import build_roadmap

    grid = load_world(shared_world("ipa_Freiburg52_scan")).grid
    rg = RoomGraphBuilder(SegmentationOptions(), GraphOptions()).update(grid)
    labels = rg.segmentation.labels.astype(np.int32)
    layout = RoomLayout(
        labels, tuple(DoorNode(d.id, d.x, d.y, d.rooms) for d in rg.doors), {r: -1 for r in rg.segmentation.rooms}
    )
    options = RoadmapOptions()
    rm = build_roadmap(grid, ClearanceMap(grid, 0.35), layout, [], options)
    k, rad = options.room_margin, int(np.ceil(options.door_snap / grid.resolution)) + options.room_margin
    rows, cols = np.mgrid[0 : grid.rows, 0 : grid.cols]
    checked = 0
    for room in sorted(rm.room_doors):
        w = rm.room_domain(room)
        expected = ndimage.binary_dilation(labels == room, np.ones((3, 3), bool), iterations=k)
        for i in rm.room_doors[room]:
            d = rm.layout.doors[i]
            r, c = (int(v) for v in grid.world_to_cell(d.x, d.y))
            expected |= (rows - r) ** 2 + (cols - c) ** 2 <= rad * rad
        got = np.zeros(labels.shape, bool)
        got[w.box] = w.mask
        assert np.array_equal(got, expected), room
        checked += 1
    assert checked == len(rg.segmentation.rooms)


def test_random_pairs_plan_valid_neural_paths(freiburg) -> None:  # type: ignore[no-untyped-def]
    grid, bundle = freiburg
    planner, b = planner_from_bundle(bundle, PlannerOptions())
    rm = planner.roadmap
    assert rm is not None and rm.subnetworks == len(b.checkpoints) and rm.edge
    cmap = ClearanceMap(grid, 0.30)
    from mntf_eval.core.pairs import sample_pairs

    neural = fallback = segments = timed = 0
    for a, g in sample_pairs(cmap, 40, 1, 1.0):
        out = planner.plan(tuple(a), tuple(g))
        assert path_is_safe(cmap, out.points)
        assert np.allclose(out.points[0], a) and np.allclose(out.points[-1], g)
        geo = plan_fmm(cmap, tuple(a), tuple(g)).geodesic
        assert out.length <= 1.6 * geo + 0.5
        neural += out.planner.startswith("mntf")
        fallback += len(out.fallback_segments)
        segments += out.segment_count
        assert out.room_sequence and out.room_sequence[0] == rm.room_at(*a)
        if not out.fallback_segments:  # all neural: the same answer when asked neural-only
            assert np.allclose(planner.plan(tuple(a), tuple(g), neural_only=True).points, out.points)
        # The travel time is the networks' prediction along the neural segments and the
        # length of the others (which the response names).
        hp = plan_hierarchical(rm, cmap, tuple(a), tuple(g))
        if out.planner != "fmm" or out.segment_count > 1:
            want = sum(
                sg.time if i not in hp.grid_timed_segments else polyline_length(sg.points)
                for i, sg in enumerate(hp.segments)
            )
            assert out.travel_time == pytest.approx(want, rel=1e-6)
            assert set(out.grid_timed_segments) == {i for i, sg in enumerate(hp.segments) if not sg.neural}
            neural_times = [sg.time for sg in hp.segments if sg.neural]
            assert all(np.isfinite(neural_times)) and all(t > 0 for t in neural_times)
            timed += bool(neural_times)
    assert neural >= 36 and fallback <= 0.3 * segments
    assert timed >= 30


def test_rollouts_enter_rooms_at_anchors(freiburg) -> None:  # type: ignore[no-untyped-def]
    grid, bundle = freiburg
    planner, _ = planner_from_bundle(bundle, PlannerOptions())
    rm = planner.roadmap
    assert rm is not None and rm.anchors
    o, cmap = rm.options, rm.cmap
    covered = 0
    for room, idx in rm.room_doors.items():
        for i in idx:
            door = np.array([rm.layout.doors[i].x, rm.layout.doors[i].y])
            a = rm.inner(i, room)
            if (i, room) not in rm.anchors:
                assert np.array_equal(a, door)  # no anchor: the entry point itself
                continue
            covered += 1
            r, c = grid.world_to_cell(*a)
            assert rm.layout.labels[r, c] == room
            assert cmap.clearance_at(a[None])[0] >= cmap.robot_radius + o.anchor_clearance - 1e-9
            stub = rm.stub(i, room)
            assert np.array_equal(stub[0], door) and np.array_equal(stub[-1], a)
            assert path_is_safe(cmap, stub)
            if len(stub) == 2:
                assert np.hypot(*(a - door)) <= o.anchor_reach
            else:  # a wall corner in the way: a grid path
                assert polyline_length(stub) <= o.anchor_path_reach + 2 * grid.resolution
    assert covered >= 0.8 * sum(len(v) for v in rm.room_doors.values())
    # Precomputed segments still run exactly from entry point to entry point.
    for (i, j), seg in rm.edge.items():
        di, dj = rm.layout.doors[i], rm.layout.doors[j]
        assert np.allclose(seg.points[0], (di.x, di.y)) and np.allclose(seg.points[-1], (dj.x, dj.y))
        assert path_is_safe(cmap, seg.points)


def test_an_entry_point_behind_a_wall_corner_reaches_its_anchor_by_a_grid_path() -> None:
    # A room (left) with a narrow doorway in its right wall; the entry point was moved off the
    # doorway into the corridor beside it, where the wall's end hides the room's inside.
    data = np.zeros((60, 100), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[:, 50] = OCCUPIED
    data[25:38, 50] = 0  # doorway: 0.65 m
    grid = GridMap(data, 0.05, 0.0, 0.0)
    labels = np.zeros(data.shape, np.int32)
    labels[1:-1, 1:50] = 1
    labels[1:-1, 51:-1] = 2
    door = DoorNode(0, *(float(v) for v in grid.cell_to_world(42, 58)), rooms=(1, 2))
    layout = RoomLayout(labels, (door,), {1: -1, 2: -1})
    cmap = ClearanceMap(grid, 0.30)
    assert cmap.safe[42, 58] and not segments_safe(cmap, np.array([[door.x, door.y]]), np.array([[1.9, door.y]]))[0]
    planner = Planner(PlannerOptions())
    rm = planner.set_roadmap(grid, layout, [])
    stub = rm.stub(0, 1)
    assert len(stub) > 2 and path_is_safe(cmap, stub)
    r, c = grid.world_to_cell(*stub[-1])
    assert labels[r, c] == 1 and cmap.edt[r, c] >= 0.30 + rm.options.anchor_clearance
    assert polyline_length(stub) <= rm.options.anchor_path_reach + 2 * grid.resolution
    # Straight stubs only: no anchor for that entry point in the room.
    rm_straight = Planner(PlannerOptions(roadmap=RoadmapOptions(anchor_path_reach=0.0))).set_roadmap(grid, layout, [])
    assert (0, 1) not in rm_straight.anchors and len(rm_straight.stub(0, 1)) == 1


def test_a_strip_too_thin_for_the_robot_is_no_way_into_its_room() -> None:
    # Room 2 is a hall (top) and a 1 m passage (left) down beside room 1 (bottom right);
    # segmentation also gave it the 0.3 m strip under the hall's wall, along room 1's top.
    # The contact between room 1 and that strip is not a doorway: the robot fits on no cell
    # of the strip. The real one is the passage's side.
    data = np.zeros((60, 100), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[30, 21:] = OCCUPIED
    grid = GridMap(data, 0.05, 0.0, 0.0)
    labels = np.zeros(data.shape, np.int32)
    labels[1:-1, 1:-1] = 2
    labels[1:24, 21:-1] = 1  # the strip: rows 24-29 of room 2
    strip = DoorNode(0, *(float(v) for v in grid.cell_to_world(23, 60)), rooms=(1, 2))
    side = DoorNode(1, *(float(v) for v in grid.cell_to_world(12, 21)), rooms=(1, 2))
    hall = DoorNode(2, *(float(v) for v in grid.cell_to_world(45, 90)), rooms=(2, 3))
    labels[40:-1, 80:-1] = 3
    layout = RoomLayout(labels, (strip, side, hall), {1: -1, 2: -1, 3: -1})
    cmap = ClearanceMap(grid, 0.30)
    r, c = grid.world_to_cell(strip.x, strip.y)
    assert cmap.safe[r, c] and not cmap.safe[24:30, 21:-1].any()
    rm = Planner(PlannerOptions()).set_roadmap(grid, layout, [])
    assert rm.room_doors[1] == (0, 1) and rm.room_doors[2] == (1, 2) and rm.room_doors[3] == (2,)
    # From room 1 beside the strip into the hall: through the passage, not the strip.
    hp = plan_hierarchical(rm, cmap, (strip.x, strip.y - 0.3), (4.0, 2.5))
    assert path_is_safe(cmap, hp.points) and hp.room_sequence == (1, 2, 3)
    assert hp.points[:, 0].min() < 21 * grid.resolution
    # Without the rule the strip's entry point is a way into room 2.
    rm_all = Planner(PlannerOptions(roadmap=RoadmapOptions(entry_reach=0.0))).set_roadmap(grid, layout, [])
    assert rm_all.room_doors[2] == (0, 1, 2)


def test_failed_rollouts_fall_back_and_are_reported(freiburg) -> None:  # type: ignore[no-untyped-def]
    grid, bundle = freiburg
    b = load_bundle(bundle)
    fields = load_fields(b.checkpoints, grid, b.labels)
    # No rollout step and no visibility meet: no neural segment can reach its end.
    opts = PlannerOptions(roadmap=RoadmapOptions(max_steps=0, visibility_meet=False, meet_distance=0.001))
    planner = Planner(opts)
    rm = planner.set_roadmap(grid, b.layout, fields)
    cmap = ClearanceMap(grid, 0.30)
    from mntf_eval.core.pairs import sample_pairs

    for a, g in sample_pairs(cmap, 10, 2, 3.0):
        hp = plan_hierarchical(rm, cmap, tuple(a), tuple(g))
        assert path_is_safe(cmap, hp.points)
        assert all(not s.neural for s in hp.segments)
        assert hp.fallback_segments == tuple(range(len(hp.segments)))
        assert hp.planner == "fmm"
        assert hp.grid_timed_segments == hp.fallback_segments
        assert hp.travel_cost == pytest.approx(polyline_length(hp.points), rel=1e-6)
        # Asked neural-only, the same failures are refused instead of replaced by FMM.
        assert planner.plan(tuple(a), tuple(g)).planner == "fmm"
        with pytest.raises(NoNeuralPath, match="did not arrive"):
            planner.plan(tuple(a), tuple(g), neural_only=True)


def test_disconnected_rooms_have_no_route() -> None:
    data = np.zeros((40, 81), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = data[:, 40] = OCCUPIED
    grid = GridMap(data, 0.05, 0.0, 0.0)
    labels = np.zeros(data.shape, np.int32)
    labels[1:-1, 1:40] = 1
    labels[1:-1, 41:-1] = 2
    planner = Planner(PlannerOptions())
    planner.set_roadmap(grid, RoomLayout(labels, (), {1: -1, 2: -1}), [])
    with pytest.raises(NoRouteInGraph):
        planner.plan((1.0, 1.0), (3.0, 1.0))
    out = planner.plan((0.5, 1.0), (1.5, 1.0))  # same room: planned on the grid in the room
    assert out.planner == "fmm" and out.room_sequence == (1,)


def test_bundle_round_trip_and_atomic_replace(freiburg, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    grid, bundle = freiburg
    b = load_bundle(bundle)
    dest = save_bundle(tmp_path / "copy", b)
    again = load_bundle(dest)
    assert np.array_equal(again.labels, b.labels) and np.array_equal(again.grid.data, b.grid.data)
    assert sorted(again.checkpoints) == sorted(b.checkpoints) and again.doors == b.doors
    # A failing write leaves the existing bundle untouched and no temporary folder behind.
    broken = replace(b, checkpoints={1: tmp_path / "missing.safetensors"})
    with pytest.raises(OSError):
        save_bundle(dest, broken)
    assert load_bundle(dest).checkpoints.keys() == b.checkpoints.keys()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
    # Replacing works and leaves nothing aside.
    save_bundle(dest, b)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["copy"]


def test_bad_bundles_are_refused_with_their_error(tmp_path: Path, freiburg) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(BundleNotFound):
        load_bundle(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InvalidBundle, match="manifest"):
        load_bundle(tmp_path / "empty")
    _, bundle = freiburg
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(bundle, bad)
    m = json.loads((bad / "manifest.json").read_text())
    m["format"] = 99
    (bad / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InvalidBundle, match="format"):
        load_bundle(bad)
    shutil.copytree(bundle, tmp_path / "bad2")
    next((tmp_path / "bad2" / "subnetworks").iterdir()).write_bytes(b"not a checkpoint")
    with pytest.raises(InvalidBundle, match="SHA-256"):
        load_bundle(tmp_path / "bad2")
    # A checkpoint the manifest vouches for but that is not one is still refused by name.
    b = load_bundle(bundle)
    with pytest.raises(BundleError):
        load_fields({1: tmp_path / "bad2" / "manifest.json"}, b.grid, b.labels)


@pytest.mark.parametrize("dtype", [np.int32, np.uint16])
def test_align_labels_shifts_by_the_origin_offset(dtype: type[np.integer]) -> None:
    """In the labels' own dtype (a RoomLabels message's uint16 is kept as it is)."""
    grid = GridMap(np.zeros((10, 10), np.int8), 0.1, -0.5, -0.5)
    lab = np.arange(1, 26, dtype=dtype).reshape(5, 5)
    out = align_labels(lab, (0.0, 0.0), 0.1, grid)  # labels start 5 cells in
    assert out.dtype == dtype and np.array_equal(out[5:, 5:], lab) and not out[:5].any()
    with pytest.raises(ValueError):
        align_labels(lab, (0.0, 0.0), 0.05, grid)
    placed = np.arange(100, dtype=dtype).reshape(10, 10)
    assert align_labels(placed, (-0.5, -0.5), 0.1, grid) is placed  # already on the grid: no copy


def test_segments_safe_agrees_with_path_is_safe() -> None:
    grid = load_world(building("office")).grid
    cmap = ClearanceMap(grid, 0.3)
    rng = np.random.default_rng(0)
    cells = np.argwhere(cmap.safe)
    a = np.column_stack(grid.cell_to_world(*cells[rng.integers(len(cells), size=200)].T))
    b = a + rng.normal(0, 1.0, a.shape)
    got = segments_safe(cmap, a, b)
    want = np.array([path_is_safe(cmap, np.array([p, q])) for p, q in zip(a, b, strict=True)])
    assert np.array_equal(got, want) and got.any() and not got.all()


def test_astar_is_a_shortest_8_connected_path() -> None:
    data = np.zeros((60, 60), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    data[10:50, 30] = OCCUPIED
    grid = GridMap(data, 0.05, 0.0, 0.0)
    cmap = ClearanceMap(grid, 0.1)
    path = plan_astar(cmap, (0.5, 1.5), (2.5, 1.5))
    assert path_is_safe(cmap, path)
    length = float(np.hypot(*np.diff(path, axis=0).T).sum())
    geo = plan_fmm(cmap, (0.5, 1.5), (2.5, 1.5), smooth=False).geodesic
    # 8-connected paths are at most 8 % longer than the Euclidean geodesic.
    assert geo - 0.05 <= length <= 1.09 * geo


def test_table1_planning_columns_on_a_saved_bundle(freiburg) -> None:  # type: ignore[no-untyped-def]
    from mntf_eval.core.table1 import modular_success

    _, bundle = freiburg
    m = modular_success(bundle, 30, 0)
    assert m["pairs"] == 30 and m["success_rate"] == 1.0
    assert 0.8 <= m["neural_success_rate"] <= m["success_rate"]
    assert m["plan_time_median_s"] is not None and m["plan_time_median_s"] < 1.0
    # Every pair that was not strictly neural has one reason, and the rooms named are the map's.
    nn = m["not_neural"]
    reasons = sum(nn["planning_error"].values()) + nn["unsafe"] + nn["grid_route"] + nn["grid_segments"]
    assert reasons == round(30 * (1.0 - m["neural_success_rate"]))
    named = set(nn["fallback_rooms"]) | set(nn["no_network_rooms"])
    assert bool(named) == (nn["grid_segments"] > 0) and named == set(nn["room_subnet"])


@pytest.mark.parametrize("seed", range(6))
def test_entry_points_snap_to_a_nearest_safe_cell_within_the_limit(seed: int) -> None:
    from scipy import ndimage

    from mntf_planner.core.hierarchical import _snap_doors

    rng = np.random.default_rng(seed)
    blobs = ndimage.binary_dilation(rng.random((60, 80)) < 0.03, iterations=int(rng.integers(1, 3)))
    data = np.where(blobs, OCCUPIED, 0).astype(np.int8)
    grid = GridMap(data, 0.05, -1.0, 0.5)
    cmap = ClearanceMap(grid, 0.05)
    cells = rng.integers((0, 0), (60, 80), size=(40, 2))
    xs, ys = grid.cell_to_world(cells[:, 0], cells[:, 1])
    layout = RoomLayout(
        np.zeros(data.shape, np.int32),
        tuple(DoorNode(k, float(x), float(y), (1, 2)) for k, (x, y) in enumerate(zip(xs, ys, strict=True))),
        {},
    )
    limit = 0.1  # [m] two cells
    out = _snap_doors(grid, cmap, layout, limit)
    # Reference: the whole-map distance transform to the nearest safe cell.
    dist = ndimage.distance_transform_edt(~cmap.safe) * grid.resolution
    kinds = {"safe": 0, "too far": 0, "snapped": 0}
    for (r, c), before, after in zip(cells.tolist(), layout.doors, out.doors, strict=True):
        if cmap.safe[r, c] or dist[r, c] > limit + 1e-9:
            kinds["safe" if cmap.safe[r, c] else "too far"] += 1
            assert (after.x, after.y) == (before.x, before.y)
            continue
        kinds["snapped"] += 1
        ar, ac = (int(v) for v in grid.world_to_cell(after.x, after.y))
        assert cmap.safe[ar, ac]
        assert np.hypot(ar - r, ac - c) * grid.resolution == pytest.approx(dist[r, c])
    assert min(kinds.values()) >= 1  # every case met
    assert _snap_doors(grid, cmap, RoomLayout(layout.labels, (), {}), limit).doors == ()
