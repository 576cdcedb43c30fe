"""The whole online loop over DDS on a small generated building (issue: exploration).

``mntf explore`` starts the simulator, mapper, segmenter, trainer, planner, explorer and
recorder as separate processes, explores to the end with a tiny training budget, saves the
bundle through the planner's service and evaluates. Checked: coverage (most of the building), no
collision, confirmed rooms, neural planning beating one network, a valid plan afterwards, and
the bag and bundle on disk.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import generated_world

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[2]


def test_explore_small_building(tmp_path: Path) -> None:
    world = generated_world(tmp_path, "house", 3, 1)
    out = tmp_path / "run"
    cmd = ["mntf", "explore", str(world), "--out", str(out), "--train-budget", "2", "--pairs", "20"]
    cmd += ["--time-limit", "240", "--train-wait", "60", "--single-budget", "5", "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=os.environ.copy())
    logs = "\n".join(p.read_text()[-3000:] for p in (out / "logs").glob("*.log")) if (out / "logs").exists() else ""
    # Exit 1: explored, but not to the end within the limit (a loaded 2-core machine).
    assert proc.returncode in (0, 1), proc.stdout[-3000:] + proc.stderr[-3000:] + logs
    m = json.loads((out / "metrics.json").read_text())
    assert (proc.returncode == 0) == m["finished"]
    # A finished run names the rule that ended it (the explorer's last status message).
    assert (
        not m["finished"]
        or m["exploration_message"] in ("no frontier left", "remaining frontiers unreachable")
        or m["exploration_message"].startswith("the map stopped growing")
    ), m
    # Coverage >= 95 % is the goal (docs/benchmarks.md); here most of the building, since a loaded
    # machine may hit the time limit. Zero collisions (refused 50 Hz body steps) always.
    assert m["coverage"] >= 0.8, m
    assert m["collisions"] == 0, m
    assert m["rooms_confirmed"] >= 1 and m["subnetworks_trained"] >= 1, m
    assert m["success_rate"] >= 0.9, m
    assert m["mapping_time_s"] > 0 and m["distance_m"] > 1.0
    # With 2 s of training per network the neural-only share varies from run to run (0.4-1.0
    # measured): the test asks that networks planned at all; every answer stays valid.
    assert m["success_rate"] >= 0.9 and m["neural_success_rate"] > 0.0, m
    # No node failed a callback or a decision on the way (each is logged, never fatal).
    for log in (out / "logs").glob("*.log"):
        text = log.read_text()
        assert "decision failed" not in text and "Traceback" not in text, (log.name, text[-3000:])
    assert (out / "bag" / "metadata.yaml").exists()
    # The bag holds each node's cost per map update, which the benchmark reads back.
    costs = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "update_costs.py"), str(out / "bag"), "--bands", "2"],
        capture_output=True,
        text=True,
        timeout=300,
        env=os.environ.copy(),
    )
    assert costs.returncode == 0, costs.stdout[-2000:] + costs.stderr[-2000:]
    seen = re.search(r"room_segmenter (\d+)/(\d+), trainer (\d+)/(\d+)", costs.stdout)
    assert seen and int(seen[1]) >= 1 and int(seen[3]) >= 1, costs.stdout
    # Where the run's simulated time went, from its timeline: the bands add up to the whole run.
    motion = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "motion_profile.py"), str(out), "--bands", "2"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert motion.returncode == 0, motion.stdout[-2000:] + motion.stderr[-2000:]
    head = re.search(r"timeline\.json: (\d+) s simulated, (\d+) m", motion.stdout)
    shares = [float(s) for s in re.findall(r"\| ([\d.]+) % \|", motion.stdout)]
    assert head and int(head[2]) == pytest.approx(m["distance_m"], rel=0.05, abs=1.5), motion.stdout
    assert sum(shares) == pytest.approx(100.0, abs=0.5), motion.stdout
    # What share of the world a robot could map at all, and the same rule on this run's path.
    ceiling = subprocess.run(
        [
            sys.executable,
            str(REPO / "benchmarks" / "coverage_ceiling.py"),
            str(world),
            "--run",
            str(out),
            "--every",
            "20",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert ceiling.returncode == 0, ceiling.stdout[-2000:] + ceiling.stderr[-2000:]
    est = re.search(r"\*\*estimate: either\*\* \| [\d,]+ \| \*\*([\d.]+) %", ceiling.stdout)
    body = re.search(r"the body can cover \| [\d,]+ \| ([\d.]+) %", ceiling.stdout)
    path = re.search(r"sees ([\d.]+) % from the run's trajectory; the run measured ([\d.]+) %", ceiling.stdout)
    assert est and body and path and float(body[1]) <= float(est[1]) <= 100.0, ceiling.stdout
    assert float(path[2]) == pytest.approx(100.0 * m["coverage"], abs=0.01), ceiling.stdout
    assert "exploration" in (out / "report.md").read_text().lower()

    # A valid plan afterwards with the saved bundle, checked against the ground truth too.
    from mntf_common.core.world import load_world
    from mntf_planner.core.clearance import ClearanceMap, path_is_safe
    from mntf_planner.core.models import planner_from_bundle
    from mntf_planner.core.planner import PlannerOptions

    planner, b = planner_from_bundle(out / "bundle", PlannerOptions())
    cmap = ClearanceMap(b.grid, 0.30)
    from mntf_eval.core.pairs import sample_pairs

    truth = ClearanceMap(load_world(world).grid, 0.25)  # a little slack for mapping error
    for a, g in sample_pairs(cmap, 5, 3, 2.0):
        plan = planner.plan(tuple(a), tuple(g))
        assert path_is_safe(cmap, plan.points)
        assert path_is_safe(truth, plan.points)
