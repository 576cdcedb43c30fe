"""The main command, with a tiny budget: it runs the stack and writes a sane report."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros


def test_demo_writes_report(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.run(
        ["mntf", "demo", "--out", str(out), "--pairs", "4", "--time-budget", "120"],
        capture_output=True,
        text=True,
        timeout=300,
        env=os.environ.copy(),
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["pairs"] == 4
    assert metrics["success_rate"] == 1.0
    assert 0 < metrics["planning_time_median_s"] < 5
    assert (out / "report.md").read_text().startswith("# mntf demo report")
    assert (out / "paths.png").stat().st_size > 10_000
    assert (out / "logs" / "planner.log").exists()
