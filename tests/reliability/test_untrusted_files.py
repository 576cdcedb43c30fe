"""Reliability suite: checkpoints, bundles and worlds from untrusted sources.

A crafted file must never run code, never make the reader touch a file outside the bundle,
and never replace something this product did not write. Each case names its error.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from mntf_common.core.files import inside
from mntf_common.core.grid import FREE, OCCUPIED, GridMap
from mntf_common.core.world import load_world, save_world
from mntf_common.errors import PathError, WorldError
from mntf_fields.core.checkpoint import load_checkpoint, save_checkpoint
from mntf_fields.core.config import FieldConfig, ModelConfig
from mntf_fields.core.model import TimeField
from mntf_fields.errors import CheckpointError
from mntf_planner.core.bundle import BundleContent, load_bundle, save_bundle
from mntf_planner.core.hierarchical import DoorNode
from mntf_planner.errors import InvalidBundle, RefusedPath


class _Payload:
    """Pickling this object calls ``os.system`` on load: what a malicious checkpoint carries."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):  # type: ignore[no-untyped-def]
        return (os.system, (f"touch {self.marker}",))


def _small_model() -> tuple[TimeField, FieldConfig]:
    cfg = FieldConfig(model=ModelConfig(width=8, fourier_features=4, latent_groups=2, group_size=2))
    return TimeField(cfg.model, 0), cfg


def _bundle(tmp: Path) -> Path:
    data = np.full((40, 60), FREE, np.int8)
    data[0, :] = data[-1, :] = data[:, 0] = data[:, -1] = OCCUPIED
    grid = GridMap(data, 0.05, 0.0, 0.0)
    labels = np.zeros(data.shape, np.int32)
    labels[1:-1, 1:-1] = 1
    model, cfg = _small_model()
    extra = {"subnetwork": 1, "rooms": [1], "centre": [1.5, 1.0], "extent": 1.5}
    ck = save_checkpoint(tmp / "src" / "subnetwork_001.safetensors", model, cfg, extra)
    content = BundleContent(grid, labels, (DoorNode(0, 1.0, 1.0, (1,)),), {1: 1}, (), {1: ck}, {"world": "t"})
    return save_bundle(tmp / "bundle", content)


@pytest.mark.parametrize("protocol", [2, pickle.HIGHEST_PROTOCOL])
def test_a_pickled_checkpoint_is_refused_and_never_runs(tmp_path: Path, protocol: int) -> None:
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.safetensors"
    path.write_bytes(pickle.dumps({"format": 1, "x": _Payload(marker)}, protocol=protocol))
    with pytest.raises(CheckpointError, match="pickled"):
        load_checkpoint(path)
    assert not marker.exists()


def test_a_torch_save_zip_checkpoint_is_refused_and_never_runs(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pt"
    torch.save({"format": 1, "x": _Payload(marker)}, path)
    with pytest.raises(CheckpointError, match="pickled"):
        load_checkpoint(path)
    assert not marker.exists()


def test_checkpoint_round_trip_keeps_weights_config_and_extra(tmp_path: Path) -> None:
    model, cfg = _small_model()
    extra = {"subnetwork": 3, "rooms": [1, 2], "centre": [np.float32(1.5), 2.0], "extent": np.float64(4.0)}
    path = save_checkpoint(tmp_path / "a.safetensors", model, cfg, extra)
    back, cfg2, extra2 = load_checkpoint(path, expected=cfg)
    assert cfg2 == cfg and extra2 == {"subnetwork": 3, "rooms": [1, 2], "centre": [1.5, 2.0], "extent": 4.0}
    for k, v in model.state_dict().items():
        assert torch.equal(v, back.state_dict()[k])
    assert [p.name for p in tmp_path.iterdir()] == ["a.safetensors"]  # no temporary file left


@pytest.mark.parametrize(
    ("mutate", "problem"),
    [
        (lambda m: m.update(mntf_format="1"), "not an mntf field checkpoint"),
        (lambda m: m.update(config="{"), "malformed checkpoint metadata"),
        (lambda m: m.update(extra="[1]"), "extra is not an object"),
        (lambda m: m.update(config=m["config"].replace('"width": 8', '"width": 100000000')), "implausible"),
    ],
)
def test_checkpoints_with_bad_metadata_name_the_problem(tmp_path: Path, mutate, problem: str) -> None:  # type: ignore[no-untyped-def]
    from safetensors import safe_open
    from safetensors.torch import save_file

    model, cfg = _small_model()
    good = save_checkpoint(tmp_path / "good.safetensors", model, cfg, {})
    with safe_open(str(good), framework="pt") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 - safe_open is not a mapping
    mutate(meta)
    save_file(tensors, str(tmp_path / "bad.safetensors"), metadata=meta)
    with pytest.raises(CheckpointError, match=problem):
        load_checkpoint(tmp_path / "bad.safetensors")


def test_nan_weights_and_wrong_shapes_are_refused(tmp_path: Path) -> None:
    from safetensors.torch import save_file

    model, cfg = _small_model()
    good = save_checkpoint(tmp_path / "good.safetensors", model, cfg, {})
    from safetensors import safe_open

    with safe_open(str(good), framework="pt") as f:
        meta = dict(f.metadata())
        tensors = {k: f.get_tensor(k) for k in f.keys()}  # noqa: SIM118 - safe_open is not a mapping
    name = next(k for k, v in tensors.items() if v.is_floating_point() and v.numel() > 1)
    nan = dict(tensors)
    nan[name] = torch.full_like(tensors[name], float("nan"))
    save_file(nan, str(tmp_path / "nan.safetensors"), metadata=meta)
    with pytest.raises(CheckpointError, match="NaN"):
        load_checkpoint(tmp_path / "nan.safetensors")
    wrong = dict(tensors)
    wrong[name] = torch.zeros(3, 3)
    save_file(wrong, str(tmp_path / "shape.safetensors"), metadata=meta)
    with pytest.raises(CheckpointError, match="do not fit"):
        load_checkpoint(tmp_path / "shape.safetensors")
    (tmp_path / "junk.safetensors").write_bytes(b"junk" * 10)
    with pytest.raises(CheckpointError, match="unreadable"):
        load_checkpoint(tmp_path / "junk.safetensors")


@pytest.mark.parametrize("name", ["../outside/x.safetensors", "/etc/passwd", "subnetworks/../../x.safetensors"])
def test_a_manifest_may_not_name_checkpoints_outside_its_bundle(tmp_path: Path, name: str) -> None:
    bundle = _bundle(tmp_path)
    (tmp_path / "outside").mkdir()
    shutil.copy(bundle / "subnetworks" / "subnetwork_001.safetensors", tmp_path / "outside" / "x.safetensors")
    m = json.loads((bundle / "manifest.json").read_text())
    m["subnetworks"][0]["checkpoint"] = name
    (bundle / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InvalidBundle, match="outside subnetworks/"):
        load_bundle(bundle)


def test_a_symlinked_checkpoint_leaving_the_bundle_is_refused(tmp_path: Path) -> None:
    bundle = _bundle(tmp_path)
    ck = bundle / "subnetworks" / "subnetwork_001.safetensors"
    shutil.move(ck, tmp_path / "elsewhere.safetensors")
    ck.symlink_to(tmp_path / "elsewhere.safetensors")
    with pytest.raises(InvalidBundle, match="outside subnetworks/"):
        load_bundle(bundle)


def test_a_swapped_checkpoint_fails_the_manifest_digest(tmp_path: Path) -> None:
    bundle = _bundle(tmp_path)
    model, cfg = _small_model()
    torch.manual_seed(5)
    other = TimeField(cfg.model, 7)
    save_checkpoint(bundle / "subnetworks" / "subnetwork_001.safetensors", other, cfg, {"subnetwork": 1})
    with pytest.raises(InvalidBundle, match="SHA-256"):
        load_bundle(bundle)
    assert load_bundle(_bundle(tmp_path / "again")).checkpoints  # the untouched one loads


def test_a_format_1_bundle_is_refused_with_the_reason(tmp_path: Path) -> None:
    bundle = _bundle(tmp_path)
    m = json.loads((bundle / "manifest.json").read_text())
    m["format"] = 1
    (bundle / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(InvalidBundle, match="pickled checkpoints"):
        load_bundle(bundle)


def test_a_bundle_map_image_outside_the_bundle_is_refused(tmp_path: Path) -> None:
    bundle = _bundle(tmp_path)
    shutil.copy(bundle / "map.png", tmp_path / "map.png")
    text = (bundle / "map.yaml").read_text().replace("image: map.png", "image: ../map.png")
    (bundle / "map.yaml").write_text(text)
    with pytest.raises(InvalidBundle, match="outside the world's directory"):
        load_bundle(bundle)
    # The same world outside a bundle is a user's own file and loads as map_server would.
    assert load_world(bundle / "map.yaml").grid.rows == 40


def test_save_refuses_a_directory_that_is_not_a_bundle_and_keeps_its_files(tmp_path: Path) -> None:
    bundle = _bundle(tmp_path)
    b = load_bundle(bundle)
    precious = tmp_path / "home"
    precious.mkdir()
    (precious / "thesis.tex").write_text("years of work")
    with pytest.raises(RefusedPath, match="not a bundle written by mntf"):
        save_bundle(precious, b)
    assert (precious / "thesis.tex").read_text() == "years of work"
    (tmp_path / "file").write_text("x")
    with pytest.raises(RefusedPath, match="not a directory"):
        save_bundle(tmp_path / "file", b)
    # An mntf bundle is replaced; an empty new path is created.
    assert save_bundle(bundle, b) == bundle.resolve()
    assert load_bundle(save_bundle(tmp_path / "new", b)).checkpoints


def test_save_refuses_the_served_bundle_and_paths_outside_its_root(tmp_path: Path) -> None:
    bundle = _bundle(tmp_path)
    b = load_bundle(bundle)
    for target in (bundle, bundle / "subnetworks", bundle / "subnetworks" / "x", tmp_path):
        with pytest.raises(RefusedPath, match="bundle being served"):
            save_bundle(target, b, protected=(bundle,))
    assert load_bundle(bundle).checkpoints.keys() == {1}
    root = tmp_path / "saves"
    root.mkdir()
    with pytest.raises(RefusedPath, match="outside the save root"):
        save_bundle(tmp_path / "elsewhere", b, root=root)
    with pytest.raises(RefusedPath, match="outside the save root"):
        save_bundle(root / ".." / "escape", b, root=root)
    assert save_bundle(root / "ok", b, root=root).parent == root.resolve()


def test_inside_resolves_symlinks_and_dots(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "link").symlink_to(tmp_path)
    assert inside(tmp_path / "d", "a/../b") == (tmp_path / "d" / "b").resolve()
    for bad in ("../x", "/etc/passwd", "link/x"):
        with pytest.raises(PathError):
            inside(tmp_path / "d", bad)


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ("origin: '100'", "origin must be a list"),
        ("resolution: 1.0e+300", "resolution must be"),
        ("resolution: .nan", "resolution must be"),
    ],
)
def test_malformed_world_fields_name_the_problem(tmp_path: Path, line: str, problem: str) -> None:
    grid = GridMap(np.zeros((4, 4), np.int8), 0.05, 0.0, 0.0)
    path = save_world(grid, tmp_path / "w.yaml")
    fields = {"image": "w.png", "resolution": "0.05", "origin": "[0.0, 0.0, 0.0]"}
    key, value = line.split(": ", 1)
    fields[key] = value
    path.write_text("".join(f"{k}: {v}\n" for k, v in fields.items()))
    with pytest.raises(WorldError, match=problem):
        load_world(path)


def test_checkpoint_with_replaced_config_is_refused_when_expected_differs(tmp_path: Path) -> None:
    model, cfg = _small_model()
    path = save_checkpoint(tmp_path / "a.safetensors", model, cfg, {})
    with pytest.raises(CheckpointError, match="expected"):
        load_checkpoint(path, expected=replace(cfg, model=replace(cfg.model, width=16)))
