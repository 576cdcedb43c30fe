"""The Markdown report of an exploration run (mntf_eval.core.table1.report_markdown)."""

from __future__ import annotations

from mntf_eval.core.table1 import report_markdown


def _metrics(mt_s: float | None, mt_wall_s: float | None) -> dict[str, object]:
    return {
        "world": "w",
        "finished": True,
        "coverage": 0.99,
        "reachable_free_area_m2": 100.0,
        "collisions": 0,
        "distance_m": 50.0,
        "neural_success_rate": 0.98,
        "success_rate": 1.0,
        "train_time_total_s": 300.0,
        "subnetworks": 10,
        "subnetworks_trained": 10,
        "ft_s": 0.1,
        "frame_train_s_mean": 0.2,
        "mt_s": mt_s,
        "mt_wall_s": mt_wall_s,
        "mapping_time_s": 2000.0,
        "mapping_wall_s": 1000.0,
        "rtf": 2.0,
        "azimuth_step_deg": 1.0,
        "rooms_found": 10,
        "rooms_confirmed": 10,
        "pairs": 200,
        "single_network": {"success_rate": 0.16, "train_s": 340.0, "iterations": 15000},
    }


def test_mt_on_one_clock_for_both_systems() -> None:
    """TDM's offline training has no simulated clock: the wall row puts both on one clock."""
    md = report_markdown(_metrics(2550.0, 1280.0))
    wall = next(line for line in md.splitlines() if line.startswith("| MT, wall clock"))
    assert "| 1280 s |" in wall and "1340 s (exploring + offline training)" in wall
    sim = next(line for line in md.splitlines() if line.startswith("| MT (until explored"))
    assert "| 2550 s |" in sim and "2340 s (exploring simulated + offline training wall)" in sim


def test_unconverged_run_has_no_mt() -> None:
    md = report_markdown(_metrics(None, None))
    wall = next(line for line in md.splitlines() if line.startswith("| MT, wall clock"))
    assert wall.startswith("| MT, wall clock (one clock for both) | - |")


def test_report_says_why_pairs_were_not_neural() -> None:
    m = _metrics(2550.0, 1280.0)
    m["not_neural"] = {
        "planning_error": {"NoValidPath": 1},
        "unsafe": 0,
        "grid_route": 2,
        "grid_segments": 3,
        "fallback_rooms": {"7": 3, "4": 1},
        "no_network_rooms": {},
        "room_subnet": {"4": 2, "7": 5},
    }
    why = next(line for line in report_markdown(m).splitlines() if line.startswith("Not strictly neural"))
    assert "NoValidPath 1" in why and "2 without a graph route" in why
    assert "room 7 (subnetwork 5) 3, room 4 (subnetwork 2) 1" in why and "without a network" not in why


def test_report_says_which_rule_ended_the_exploration() -> None:
    m = _metrics(2550.0, 1280.0)
    m["exploration_message"] = "no frontier left"
    assert report_markdown(m).splitlines()[2].startswith("Finished: True (no frontier left). Coverage")
    assert report_markdown(_metrics(None, None)).splitlines()[2].startswith("Finished: True. Coverage")


def test_report_of_older_metrics_has_no_reasons() -> None:
    assert "Not strictly neural" not in report_markdown(_metrics(None, None))
