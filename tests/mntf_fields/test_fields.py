"""Neural time fields: metric properties, ground truth, training, rollout, checkpoints."""

from __future__ import annotations

import math
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from mntf_common.core.grid import OCCUPIED, GridMap
from mntf_fields.core.checkpoint import checkpoint_bytes, load_checkpoint, save_checkpoint
from mntf_fields.core.config import FieldConfig, ModelConfig, SamplingConfig, SpeedConfig, TrainConfig
from mntf_fields.core.domain import build_domain, sample_pairs
from mntf_fields.core.model import TimeField
from mntf_fields.core.rollout import predict_time, rollout
from mntf_fields.core.training import new_state, train, training_clock
from mntf_fields.errors import CheckpointError, EmptyDomain
from mntf_planner.core.clearance import ClearanceMap, path_is_safe


def room(w: int = 80, h: int = 60) -> GridMap:
    data = np.zeros((h, w), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    return GridMap(data, 0.05, 0.0, 0.0)


def test_metric_is_symmetric_zero_on_diagonal_and_triangular() -> None:
    m = TimeField(ModelConfig(), seed=1)
    q = torch.rand(64, 3, 2) - 0.5
    a, b, c = q[:, 0], q[:, 1], q[:, 2]
    with torch.no_grad():
        assert torch.allclose(m(a, a), torch.zeros(64), atol=1e-6)
        assert torch.allclose(m(a, b), m(b, a), atol=1e-6)
        # Smooth max overestimates by at most ln(k)/tau per group, so allow that slack.
        slack = m.cfg.time_scale * m.cfg.latent_groups * math.log(m.cfg.group_size) / m.cfg.temperature
        assert bool(torch.all(m(a, c) <= m(a, b) + m(b, c) + slack))


def test_seeded_model_is_reproducible() -> None:
    q = torch.rand(8, 2) - 0.5
    a, b = TimeField(ModelConfig(), seed=3), TimeField(ModelConfig(), seed=3)
    with torch.no_grad():
        assert torch.equal(a(q, q.flip(0)), b(q, q.flip(0)))


def test_ground_truth_speed_and_normals() -> None:
    g = room()
    mask = g.data == 0
    dom = build_domain(g, mask, SpeedConfig(robot_radius=0.3, d_min=0.05, d_max=0.6))
    s, n = dom.ground_truth(np.array([[2.0, 1.5], [2.0, 0.45]]))
    assert s[0] == pytest.approx(1.0)  # 1.5 m from the walls: full speed
    # nearest wall cell centre at y = 0.025: clearance = 0.425 - half a cell - radius = 0.1 m
    assert s[1] == pytest.approx(0.1 / 0.6, abs=0.005)
    assert n[1] == pytest.approx([0.0, -1.0], abs=0.07)  # points to the wall below (its nearest cell centre)
    assert abs(dom.normalise(np.array([[2.0, 1.5]]))).max() <= 0.5
    with pytest.raises(EmptyDomain):
        build_domain(g, np.zeros_like(mask), SpeedConfig())


def test_a_domain_holds_only_its_crop_with_the_whole_maps_ground_truth() -> None:
    """A 4 x 3 m room in a 60 x 40 m map with walls and a pillar outside the room: the domain's
    arrays cover its normalised square, not the map, and read the whole map's nearest
    obstacles, those outside the crop included."""
    from mntf_fields.core.domain import obstacle_transform

    data = np.zeros((800, 1200), np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    r0, c0 = 300, 500
    data[r0, c0 : c0 + 80] = data[r0 + 60, c0 : c0 + 80] = OCCUPIED
    data[r0 : r0 + 61, c0] = OCCUPIED
    data[r0 : r0 + 25, c0 + 80] = data[r0 + 45 : r0 + 61, c0 + 80] = OCCUPIED  # a 1 m doorway
    data[r0 + 28 : r0 + 33, c0 + 84 : c0 + 88] = OCCUPIED  # a pillar just outside it
    g = GridMap(data, 0.05, -3.0, 2.0)
    mask = np.zeros(data.shape, bool)
    mask[r0 + 1 : r0 + 60, c0 + 1 : c0 + 80] = True
    speed = SpeedConfig(robot_radius=0.3, d_min=0.05, d_max=0.6)
    dom = build_domain(g, mask, speed)
    assert dom.mask.size < 0.02 * mask.size and dom.nearest_r.shape == dom.mask.shape == dom.grid.data.shape
    assert dom.mask.sum() == mask.sum()
    # The normalised square lies inside the crop.
    corners = dom.denormalise(np.array([[-0.5, -0.5], [0.5, 0.5]]))
    assert dom.grid.in_bounds(*dom.grid.world_to_cell(corners[:, 0], corners[:, 1])).all()
    # Ground truth equal to the whole map's at random points of the square.
    t = obstacle_transform(g)
    q = dom.denormalise(np.random.default_rng(0).uniform(-0.5, 0.5, (2000, 2)))
    r, c = g.world_to_cell(q[:, 0], q[:, 1])
    bx, by = g.cell_to_world(t.nearest_r[r, c], t.nearest_c[r, c])
    clear = np.hypot(bx - q[:, 0], by - q[:, 1]) - 0.5 * g.resolution - speed.robot_radius
    assert dom.clearance(q) == pytest.approx(clear)
    s, _ = dom.ground_truth(q)
    assert s == pytest.approx(np.clip(clear, speed.d_min, speed.d_max) / speed.d_max)
    # Outside the crop no point belongs to the domain.
    assert dom.clearance(np.array([[25.0, 30.0]]))[0] == -np.inf


@pytest.mark.parametrize("reach", [None, 20])
@pytest.mark.parametrize(
    "box",
    [
        (100, 140, 100, 160),  # among the scattered obstacles
        (0, 30, 0, 50),  # on the map's corner: no edge beyond there
        (430, 470, 520, 580),  # in the open square: with no reach the margin doubles several times
        (0, 600, 0, 700),  # the whole map
    ],
)
def test_a_windowed_obstacle_transform_equals_the_whole_maps_on_its_box(
    box: tuple[int, int, int, int], reach: int | None
) -> None:
    """Exact where the nearest obstacle lies within ``reach`` (everywhere with none); farther,
    it names an obstacle at least ``reach`` away."""
    from mntf_fields.core.domain import obstacle_transform

    rng = np.random.default_rng(3)
    data = np.zeros((600, 700), np.int8)
    data[rng.random(data.shape) < 0.002] = OCCUPIED
    data[rng.random(data.shape) < 0.001] = -1  # unknown counts as obstacle
    data[300:600, 350:700] = 0  # a 15 x 17 m open square, walled only far away
    data[599, 350:] = OCCUPIED
    g = GridMap(data, 0.05, -1.0, 2.0)
    whole = obstacle_transform(g)
    part = obstacle_transform(g, box, reach)
    r0, r1, c0, c1 = box
    assert part.covers(r0, r1, c0, c1)
    o_r, o_c = part.offset
    here = np.s_[r0 - o_r : r1 - o_r, c0 - o_c : c1 - o_c]
    rr, cc = np.mgrid[r0:r1, c0:c1]
    named = np.hypot(part.nearest_r[here] - rr, part.nearest_c[here] - cc)
    truth = whole.edt[r0:r1, c0:c1]
    assert np.allclose(named, part.edt[here])
    near = truth < (reach if reach is not None else np.inf)
    # Ties may name another obstacle cell, never a farther one.
    assert np.array_equal(part.edt[here][near], truth[near])
    assert (part.edt[here][~near] >= reach).all() if reach is not None else not (~near).any()


def test_a_domain_refuses_a_transform_that_does_not_cover_its_crop() -> None:
    from mntf_fields.core.domain import obstacle_transform

    g = room(400, 300)
    mask = np.zeros(g.data.shape, bool)
    mask[200:280, 300:380] = True
    with pytest.raises(ValueError, match="does not cover"):
        build_domain(g, mask, SpeedConfig(), transform=obstacle_transform(g, (0, 50, 0, 50)))


@pytest.mark.parametrize(
    ("cells", "window"),
    [
        ((200, 280, 150, 230), (190, 300, 130, 245)),  # a window a little larger than the room
        ((200, 280, 150, 230), (200, 280, 150, 230)),  # the room's own box
        ((0, 40, 0, 60), (0, 40, 0, 60)),  # on the map's corner: the square is clipped there
        ((350, 400, 20, 300), (340, 400, 0, 300)),  # against the map's last row and column
    ],
)
def test_a_domain_from_a_window_of_the_mask_equals_the_whole_masks(
    cells: tuple[int, int, int, int], window: tuple[int, int, int, int]
) -> None:
    g = room(300, 400)  # 400 rows, 300 columns
    mask = np.zeros(g.data.shape, bool)
    r0, r1, c0, c1 = cells
    mask[r0:r1, c0:c1] = True
    mask[r0 + 5 : r0 + 9, c0 + 3 : c1 - 3] = False  # not a plain rectangle
    speed = SpeedConfig()
    whole = build_domain(g, mask, speed)
    w0, w1, v0, v1 = window
    part = build_domain(g, mask[w0:w1, v0:v1].copy(), speed, mask_offset=(w0, v0))
    assert part.offset == whole.offset and part.extent == whole.extent and part.centre == whole.centre
    for name in ("mask", "valid", "nearest_r", "nearest_c", "component"):
        assert np.array_equal(getattr(part, name), getattr(whole, name)), name


@pytest.mark.parametrize("offset", [(-1, 0), (0, -3), (300, 0), (0, 250)])
def test_a_mask_window_outside_the_map_is_refused(offset: tuple[int, int]) -> None:
    g = room(300, 400)
    with pytest.raises(ValueError, match="outside the map"):
        build_domain(g, np.ones((101, 51), bool), SpeedConfig(), mask_offset=offset)


@pytest.mark.parametrize(
    ("area", "reference", "expected"),
    [(10.0, 50.0, 1.0), (50.0, 50.0, 1.0), (125.0, 50.0, 2.5), (330.0, 50.0, 6.0), (330.0, 0.0, 1.0)],
)
def test_budget_grows_with_the_domain_area(area: float, reference: float, expected: float) -> None:
    assert TrainConfig(area_reference=reference, max_scale=6.0).scale(area) == pytest.approx(expected)


def test_training_budget_counts_only_the_training_threads_own_time() -> None:
    # During exploration the whole stack shares the cores; a network's budget must buy the same
    # steps however busy the machine is, so time spent off the CPU does not count.
    clock = training_clock(torch.device("cpu"))
    t0 = clock()
    time.sleep(0.3)
    assert clock() - t0 < 0.05
    spent: list[float] = []

    def busy() -> None:
        t = clock()
        give_up = time.perf_counter() + 20.0
        while clock() - t < 0.2 and time.perf_counter() < give_up:
            pass
        spent.append(clock() - t)

    worker = threading.Thread(target=busy)
    worker.start()
    worker.join()
    assert spent[0] >= 0.2  # the working thread's own time is counted
    assert clock() - t0 < 0.05  # and not charged to this one


def test_trainer_finishes_confirmed_networks_one_at_a_time() -> None:
    # Only finished networks are planned on: confirmed ones train first, the one nearest its
    # budget first, and a room still growing gets what is left.
    from mntf_fields.core.trainer import TRAINED, SubnetTrainer

    g = room(120, 40)
    labels = np.zeros(g.data.shape, np.int32)
    labels[1:-1, 1:40], labels[1:-1, 40:80], labels[1:-1, 80:-1] = 1, 2, 3
    cfg = FieldConfig(
        sampling=SamplingConfig(pool_pairs=2000),
        train=TrainConfig(iterations=40, time_budget=600.0, batch_pairs=32, validate_pairs=0),
    )
    trainer = SubnetTrainer(cfg, slice_seconds=600.0)
    trainer.update(g, labels, {1: (1, True), 2: (2, True), 3: (3, False)}, {})
    trainer.nets[2].since_change = 10  # further along than network 1
    order = []
    for _ in range(3):
        net = trainer.step()
        assert net is not None
        order.append((net.id, net.status))
    assert order[:2] == [(2, TRAINED), (1, TRAINED)]
    assert order[2][0] == 3 and order[2][1] != TRAINED  # unconfirmed: trained, never finished


@pytest.mark.parametrize(
    ("changed_cells", "keeps"),
    [(3, True), (60, False)],  # of 39 x 38 = 1482 free cells: 0.2 % and 4 % (limit 2 %)
)
def test_small_map_changes_keep_a_finished_network(changed_cells: int, keeps: bool) -> None:
    # Online the map changes inside a confirmed room whenever a scan sees into it; a finished
    # network keeps its state then, unless the change is large.
    from mntf_fields.core.trainer import TRAINED, TRAINING, SubnetTrainer

    g = room(80, 40)
    labels = np.zeros(g.data.shape, np.int32)
    labels[1:-1, 1:40], labels[1:-1, 40:-1] = 1, 2
    cfg = FieldConfig(
        sampling=SamplingConfig(pool_pairs=2000),
        train=TrainConfig(iterations=30, time_budget=600.0, batch_pairs=32, validate_pairs=0),
    )
    trainer = SubnetTrainer(cfg, slice_seconds=600.0)
    rooms = {1: (1, True), 2: (2, True)}
    trainer.update(g, labels, rooms, {})
    net = trainer.step()
    assert net is not None and net.id in (1, 2) and net.status == TRAINED
    done = net.id
    data = g.data.copy()
    cols = 10 if done == 1 else 50
    data[5, cols : cols + changed_cells // 2] = OCCUPIED  # a chair seen at last
    data[20, cols : cols + changed_cells - changed_cells // 2] = -1  # cells gone undecided
    trainer.update(GridMap(data, g.resolution, g.origin_x, g.origin_y), labels, rooms, {})
    net = trainer.nets[done]
    assert (net.status == TRAINED) == keeps
    assert (net.since_change > 0) == keeps
    assert net.domain is not None
    (r0, c0), (h, w) = net.domain.offset, net.domain.grid.data.shape
    if keeps:  # finished: nothing trains on it again, it keeps the domain it finished on
        assert (net.domain.grid.data == g.data[r0 : r0 + h, c0 : c0 + w]).all()
    else:
        assert net.status == TRAINING and (net.domain.grid.data == data[r0 : r0 + h, c0 : c0 + w]).all()


def three_rooms(pad_left: int = 0) -> tuple[GridMap, np.ndarray]:
    """12 x 3 m in three rooms of 4 m (80 cells each), ``pad_left`` unknown columns added on
    the left with the origin moved by as much (the same world, the map grown)."""
    g = room(240, 60)
    labels = np.zeros(g.data.shape, np.int32)
    labels[1:-1, 1:80], labels[1:-1, 80:160], labels[1:-1, 160:-1] = 1, 2, 3
    data = np.pad(g.data, ((0, 0), (pad_left, 0)), constant_values=-1)
    labels = np.pad(labels, ((0, 0), (pad_left, 0)))
    return GridMap(data, 0.05, -pad_left * 0.05, 0.0), labels


def test_an_update_looks_again_only_where_the_map_changed() -> None:
    # A scan changes the map near the robot: the domains far from it are not checked again,
    # and what the checked ones come to is what checking every one gives.
    from mntf_fields.core.trainer import SubnetTrainer

    cfg = FieldConfig(sampling=SamplingConfig(pool_pairs=2000))
    rooms = {1: (1, True), 2: (2, True), 3: (3, False)}
    g, labels = three_rooms()
    trainer = SubnetTrainer(cfg)
    trainer.update(g, labels, rooms, {})
    assert trainer.looked_at == 3
    trainer.update(g, labels, rooms, {})
    assert trainer.looked_at == 0  # the same map again

    data = g.data.copy()
    data[30, 200:230] = OCCUPIED  # furniture seen in room 3
    changed = g.with_data(data)
    before = {nid: net.signature for nid, net in trainer.nets.items()}
    trainer.update(changed, labels, rooms, {})
    assert trainer.looked_at == 1
    assert trainer.nets[3].signature != before[3]
    assert trainer.nets[3].domain is not None and (trainer.nets[3].domain.grid.data == OCCUPIED).sum() > 0

    grown, grown_labels = three_rooms(pad_left=100)  # room 1 grows into the new columns
    grown_labels[1:-1, 60:101] = 1
    grown.data[1:-1, 60:100] = 0
    grown.data[0, 60:100] = grown.data[-1, 60:100] = grown.data[:, 59] = OCCUPIED
    grown.data[30, 300:330] = OCCUPIED  # as before, in room 3's cells
    trainer.update(grown, grown_labels, {**rooms, 1: (1, False)}, {})
    assert trainer.looked_at == 1  # room 1: its box changed; rooms 2 and 3 stayed where they were

    fresh = SubnetTrainer(cfg)
    fresh.update(grown, grown_labels, {**rooms, 1: (1, False)}, {})
    for nid, net in fresh.nets.items():
        assert trainer.nets[nid].signature == net.signature
        assert trainer.nets[nid].mask_key == net.mask_key
        assert trainer.nets[nid].confirmed == net.confirmed


def test_every_domain_is_looked_at_when_the_resolution_changes() -> None:
    from mntf_fields.core.trainer import SubnetTrainer

    g, labels = three_rooms()
    trainer = SubnetTrainer(FieldConfig(sampling=SamplingConfig(pool_pairs=2000)))
    rooms = {1: (1, True), 2: (2, True), 3: (3, True)}
    trainer.update(g, labels, rooms, {})
    trainer.update(GridMap(g.data, 0.1, 0.0, 0.0), labels, rooms, {})
    assert trainer.looked_at == 3


def split_room() -> GridMap:
    """4 x 2 m with a wall across it: two pieces no path joins."""
    g = room(80, 40)
    data = g.data.copy()
    data[:, 38:42] = OCCUPIED
    return g.with_data(data)


def test_pairs_stay_in_one_piece_of_a_split_room() -> None:
    g = split_room()
    dom = build_domain(g, g.data == 0, SpeedConfig())
    assert set(np.unique(dom.component)) == {0, 1}
    left = dom.valid[:, 0] < 2.0
    assert (dom.component[left] == dom.component[left][0]).all()
    assert (dom.component[~left] != dom.component[left][0]).all()
    i, j = dom.same_piece_pairs(np.random.default_rng(0), 500)
    assert (dom.component[i] == dom.component[j]).all()
    assert 0.3 < left[i].mean() < 0.7  # both pieces are drawn
    first = np.flatnonzero(~left)[:3]
    i, j = dom.same_piece_pairs(np.random.default_rng(1), 3, first)
    assert (i == first).all() and not left[j].any()


def test_training_stops_once_converged_and_online_networks_wait_for_confirmation() -> None:
    # Held-out success does not rise once every validation pair succeeds: training stops
    # there; online, a network converged on an unconfirmed room waits (nothing to learn until
    # the room changes) and is finished by the first step after its room is confirmed.
    from mntf_fields.core.trainer import TRAINED, TRAINING, SubnetTrainer
    from mntf_fields.core.training import converged

    g = room(60, 40)  # 3 x 2 m, empty: straight lines are the paths
    cfg = FieldConfig(
        sampling=SamplingConfig(pool_pairs=2000),
        train=TrainConfig(iterations=5000, time_budget=600.0, batch_pairs=64, validate_pairs=20, validate_every=25),
    )
    dom = build_domain(g, g.data == 0, cfg.speed)
    state = new_state(cfg)
    train(state, dom, cfg)
    assert converged(state, cfg) and state.perfect_streak == 2
    assert state.iterations < 5000 and state.iterations % 25 == 0
    before = state.iterations
    train(state, dom, cfg)
    assert state.iterations == before  # nothing more to learn
    assert not converged(state, replace(cfg, train=replace(cfg.train, converge_validations=0)))

    labels = np.where(g.data == 0, 1, 0).astype(np.int32)
    trainer = SubnetTrainer(cfg, slice_seconds=600.0)
    trainer.update(g, labels, {1: (1, False)}, {})
    net = trainer.step()
    assert net is not None and net.status == TRAINING and net.state is not None
    assert converged(net.state, cfg) and net.since_change < 5000
    assert trainer.step() is None  # converged and unconfirmed: not trained on
    trainer.update(g, labels, {1: (1, True)}, {})
    net = trainer.step()
    assert net is not None and net.status == TRAINED and net.since_change == before
    # The room grows: its network learns again.
    grown = room(80, 40)
    trainer.update(grown, np.where(grown.data == 0, 1, 0).astype(np.int32), {1: (1, False)}, {})
    assert trainer.nets[1].state is not None and trainer.nets[1].state.perfect_streak == 0
    assert trainer.pending() == [trainer.nets[1]]


def test_sampling_mix() -> None:
    g = room()
    dom = build_domain(g, g.data == 0, SpeedConfig())
    pb = sample_pairs(dom, SamplingConfig(pool_pairs=2000), np.random.default_rng(0))
    assert pb.qs.shape == (2000, 2) and np.all(np.abs(pb.qs) <= 0.5)
    assert np.mean(pb.ss < 1.0) > 0.3  # many starts near the walls


def test_training_reduces_loss_and_rollouts_reach_the_goal(tmp_path: Path) -> None:
    g = room(120, 80)  # 6 x 4 m
    data = g.data.copy()
    data[25:55, 58:62] = OCCUPIED  # an interior wall; 1.2 m gaps above and below it
    g = g.with_data(data)
    cfg = FieldConfig(sampling=SamplingConfig(pool_pairs=8000), train=TrainConfig(converge_validations=0), seed=0)
    dom = build_domain(g, g.data == 0, cfg.speed)
    state = new_state(cfg)
    train(state, dom, cfg, iterations=600, time_budget=600.0)  # a step count, whatever the load
    assert state.iterations == 600
    assert np.mean(state.history[-50:]) < np.mean(state.history[:50])
    # Across the wall, both ways, and along it.
    starts = np.array([[1.5, 2.0], [4.5, 2.0], [1.5, 3.4]])
    goals = np.array([[4.5, 2.0], [1.5, 2.0], [1.5, 0.6]])
    ro = rollout(state.model, dom, starts, goals, cfg.rollout)
    cm = ClearanceMap(g, cfg.speed.robot_radius)
    for i in range(3):
        assert ro.met[i], f"query {i}: halves did not meet"
        assert path_is_safe(cm, ro.paths[i]), f"query {i} collides"  # around the wall, not through it
        assert np.allclose(ro.paths[i][0], starts[i], atol=1e-5)
    t = predict_time(state.model, dom, starts[:1], goals[:1])
    assert t[0] > 3.0  # the straight distance is 3 m; around the wall is longer and slower
    # Checkpoints: atomic round trip, and a clear refusal for another model config.
    path = save_checkpoint(tmp_path / "net.safetensors", state.model, cfg, {"subnetwork": 1})
    model, cfg2, extra = load_checkpoint(path, expected=cfg)
    assert cfg2 == cfg and extra == {"subnetwork": 1}
    with torch.no_grad():
        q = torch.zeros(1, 2)
        assert torch.allclose(model(q, q + 0.1), state.model(q, q + 0.1))
    with pytest.raises(CheckpointError, match="expected"):
        load_checkpoint(path, expected=replace(cfg, model=ModelConfig(width=32)))
    (tmp_path / "bad.safetensors").write_bytes(b"junk")
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(tmp_path / "bad.safetensors")
    assert not list(tmp_path.glob("*.tmp"))


def test_checkpoint_bytes_hold_what_save_checkpoint_writes(tmp_path: Path) -> None:
    # The trainer serves these bytes over DDS; the planner reads them as a file.
    from mntf_fields.core.checkpoint import read_checkpoint

    cfg = FieldConfig(model=ModelConfig(width=16, fourier_features=8))
    model = TimeField(cfg.model, cfg.seed)
    extra = {"subnetwork": 1, "rooms": [2, 3]}
    saved = read_checkpoint(save_checkpoint(tmp_path / "a.safetensors", model, cfg, extra))
    (tmp_path / "b.safetensors").write_bytes(checkpoint_bytes(model, cfg, extra))
    sent = read_checkpoint(tmp_path / "b.safetensors")
    assert saved[1] == sent[1] == cfg and saved[2] == sent[2] == extra
    assert saved[0].keys() == sent[0].keys() and all(torch.equal(saved[0][k], sent[0][k]) for k in saved[0])
