"""docs/parameters.md is exactly what the declarations generate (no drift)."""

from __future__ import annotations

from pathlib import Path

from mntf_bringup.reference import render

ROOT = Path(__file__).resolve().parents[2]


def test_parameter_reference_matches_the_code() -> None:
    doc = (ROOT / "docs" / "parameters.md").read_text()
    assert doc == render(ROOT / "mntf_bringup" / "config" / "stack.yaml"), (
        "docs/parameters.md is stale: run `python -m mntf_bringup.reference > docs/parameters.md`"
    )
    for name in ("planner", "explorer", "trainer", "room_segmenter", "simulator"):
        assert f"## {name} (" in doc
