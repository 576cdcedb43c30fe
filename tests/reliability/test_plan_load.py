"""Reliability suite: the planner answers every request of 100 concurrent clients.

Runs ``benchmarks/plan_load.py`` (real planner and client processes over DDS) on a generated
building: 100 clients x 10 requests with the QoS and the resend of the product's PlanClient,
and a burst. Every request must be answered and the planner's memory must stay flat.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[2]


def test_100_clients_x_10_requests_and_a_burst_are_all_answered(tmp_path: Path) -> None:
    world = generated_world(tmp_path, "small", rooms=3, seed=4)
    out = tmp_path / "rows.json"
    r = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "plan_load.py"),
            "--world",
            str(world),
            "--scenarios",
            "100x10",
            "burst500",
            "--processes",
            "4",
            "--client-qos",
            "mntf",
            "--give-up",
            "30",
            # As PlanClient does: right after discovery Fast DDS can drop a response to a client
            # whose reader the server's writer has not matched yet; a resend recovers it.
            "--resend",
            "5",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=os.environ.copy(),
    )
    assert out.exists(), r.stdout + r.stderr
    rows = {row["scenario"]: row for row in json.loads(out.read_text())}
    for name, want in (("100x10", 1000), ("burst500", 500)):
        row = rows[name]
        assert (row["answered"], row["lost"]) == (want, 0), row
        assert row["errors"] == 0, row
        assert row["rss_after_mb"] < row["rss_before_mb"] + 50.0, row
    assert r.returncode == 0, r.stdout + r.stderr
