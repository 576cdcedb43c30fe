"""Offline tools as users run them: mntf segment, mntf world, mntf fields-bench (tiny budget)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from conftest import building

from mntf_common.core.world import labels_path_for, load_labels, load_world


def test_segment_writes_a_label_png_like_the_ground_truth(tmp_path: Path) -> None:
    world = building("office")
    out = tmp_path / "labels.png"
    r = subprocess.run(["mntf", "segment", str(world), "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    w = load_world(world)
    pred = load_labels(out, w.grid.data.shape)
    gt = load_labels(labels_path_for(world), w.grid.data.shape)
    assert pred.shape == gt.shape and pred.max() >= 8
    assert set(np.unique(pred)) == set(range(pred.max() + 1))  # ids 0..N without gaps
    assert np.all(pred[w.grid.data != 0] == 0)


def test_bad_world_is_one_clear_line(tmp_path: Path) -> None:
    (tmp_path / "w.yaml").write_text("image: nope.png\nresolution: -1\norigin: [0, 0, 0]\n")
    r = subprocess.run(
        ["mntf", "segment", str(tmp_path / "w.yaml"), "--out", str(tmp_path / "x.png")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 1
    assert "resolution must be" in r.stderr and "Traceback" not in r.stderr


def test_world_generate_and_fields_bench(tmp_path: Path) -> None:
    world = tmp_path / "tiny.yaml"
    r = subprocess.run(
        ["mntf", "world", "generate", "--rooms", "3", "--seed", "2", "--out", str(world)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    r = subprocess.run(
        [
            "mntf",
            "fields-bench",
            str(world),
            "--out",
            str(tmp_path / "fb"),
            "--pairs",
            "20",
            "--time-budget",
            "4",
            "--max-subnetworks",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    doc = json.loads((tmp_path / "fb" / "results.json").read_text())
    s = doc["summary"]
    assert {"train_s_median", "success_rate", "length_ratio_median", "time_error_median"} <= set(s)
    assert s["errors"] == 0 and 0.0 <= s["success_rate"] <= 1.0
    assert 3.0 < s["train_s_median"] < 30.0
    assert doc["config"]["train"]["time_budget"] == 4.0
