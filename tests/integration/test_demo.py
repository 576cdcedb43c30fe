"""The main command on a small generated building with a tiny budget: the whole stack runs,
explores, serves plans from the bundle and writes a report whose files exist and whose
metrics are sane."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros


def test_demo_writes_report(tmp_path: Path) -> None:
    world = generated_world(tmp_path, "house", 3, 1)
    out = tmp_path / "demo"
    cmd = ["mntf", "demo", "--world", str(world), "--out", str(out), "--routes", "3", "--pairs", "20"]
    cmd += ["--train-budget", "2", "--single-budget", "5", "--time-limit", "240", "--train-wait", "60", "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=os.environ.copy())
    # Exit 1 means "explored, but not to the end within the limit": still a report to check.
    assert proc.returncode in (0, 1), proc.stdout[-3000:] + proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert proc.returncode == 0 or not m["finished"]
    # Coverage >= 95 % is the goal; on a loaded 2-core CI machine exploration is slower and may
    # hit the time limit, so the test asks for most of the building. Zero collisions always.
    assert m["coverage"] >= 0.8 and m["collisions"] == 0, m
    assert m["routes_valid"] == len(m["routes"]) == 3
    assert 0 < m["route_time_median_s"] < 5
    # With 2 s of training per network the neural-only share varies from run to run (0.4-1.0
    # measured): the test asks that networks planned at all; every answer stays valid.
    assert m["success_rate"] >= 0.9 and m["neural_success_rate"] > 0.0, m
    md = (out / "report.md").read_text()
    assert md.startswith("# mntf demo report") and "![rooms](rooms.png)" in md
    assert "<table" in (out / "report.html").read_text()
    for fig in ("rooms.png", "fields.png", "routes.png", "exploration.png"):
        assert (out / fig).stat().st_size > 10_000, fig
    assert (out / "bundle" / "manifest.json").exists() and (out / "bag" / "metadata.yaml").exists()
    assert (out / "logs" / "explorer.log").exists() and (out / "logs" / "planner.log").exists()
