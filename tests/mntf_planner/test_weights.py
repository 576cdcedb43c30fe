"""The planner's store of weights received over DDS: only answers for the subnetwork asked
for, with the digest they state, under names the planner makes."""

from __future__ import annotations

from pathlib import Path

import pytest

from mntf_fields.core.checkpoint import MAX_BYTES, checkpoint_bytes, digest, load_checkpoint
from mntf_fields.core.config import FieldConfig, ModelConfig
from mntf_fields.core.model import TimeField
from mntf_planner.core.weights import WeightStore
from mntf_planner.errors import WeightsRefused


def _checkpoint(nid: int = 3) -> bytes:
    cfg = FieldConfig(model=ModelConfig(width=16, fourier_features=8))
    extra = {"subnetwork": nid, "rooms": [1], "centre": [0.0, 0.0], "extent": 4.0}
    return checkpoint_bytes(TimeField(cfg.model, cfg.seed), cfg, extra)


def test_an_answer_with_its_digest_is_kept_under_the_planners_name(tmp_path: Path) -> None:
    data = _checkpoint()
    store = WeightStore(tmp_path)
    sha = digest(data)
    assert store.wanted(3, sha)
    got = store.accept(3, sha, 3, sha, data)
    assert got.path == tmp_path / "subnetwork_003.safetensors" and got.path.read_bytes() == data
    assert not store.wanted(3, sha) and store.wanted(3, "another")
    _model, _cfg, extra = load_checkpoint(got.path)
    assert extra["subnetwork"] == 3
    assert not list(tmp_path.glob("*.tmp"))


def test_a_newer_version_than_the_status_named_is_kept_under_its_own_digest(tmp_path: Path) -> None:
    data = _checkpoint()
    store = WeightStore(tmp_path)
    store.accept(3, "the digest of an older version", 3, digest(data), data)
    assert not store.wanted(3, digest(data))


@pytest.mark.parametrize(
    ("answered_id", "mangle", "problem"),
    [
        (4, lambda d: d, "subnetwork 4's weights"),
        (3, lambda d: d[:-1] + bytes([d[-1] ^ 1]), "do not have the SHA-256"),
        (3, lambda d: b"", "no bytes"),
        (3, lambda d: d + b"\0" * MAX_BYTES, "more than any field checkpoint"),
    ],
)
def test_a_wrong_answer_is_refused_and_its_digest_not_fetched_again(
    tmp_path: Path, answered_id: int, mangle, problem: str
) -> None:  # type: ignore[no-untyped-def]
    data = _checkpoint()
    sha = digest(data)
    store = WeightStore(tmp_path)
    with pytest.raises(WeightsRefused, match=problem):
        store.accept(3, sha, answered_id, sha, mangle(data))
    assert not store.wanted(3, sha) and store.received == {}
    assert list(tmp_path.iterdir()) == []


def test_dropped_weights_are_not_fetched_again(tmp_path: Path) -> None:
    data = _checkpoint()
    store = WeightStore(tmp_path)
    store.accept(3, digest(data), 3, digest(data), data)
    store.drop(3)
    assert 3 not in store.received and not store.wanted(3, digest(data))
