"""Reliability suite: a careless command line gets one line naming the problem, never a
traceback; exit 2 for usage, 1 for failure. Values reach the node as the declared type."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from mntf_bringup.core.stack import typed_override
from mntf_bringup.errors import UsageError

pytestmark = pytest.mark.ros


def _run(*args: str, cwd: Path | None = None, timeout: float = 90.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["mntf", *args], capture_output=True, text=True, timeout=timeout, cwd=cwd, env=os.environ.copy()
    )


@pytest.mark.parametrize(
    ("args", "code", "problem"),
    [
        (("replay", "x", "--rate", "0"), 2, "must be greater than 0"),
        (("replay", "x", "--rate", "-1"), 2, "must be greater than 0"),
        (("replay", "x", "--rate", "nan"), 2, "not a finite number"),
        (("bundle", "w.yaml", "--out", "b", "--jobs", "0"), 2, "must be 1 or more"),
        (("launch", "planner", "--param", "planner.no_such:=1"), 2, "has no parameter 'no_such'"),
        (("launch", "planner", "--param", "planner.timeout:=soon"), 2, "planner.timeout:=soon: expected float"),
        (("replay", "/nonexistent/bag", "--info"), 1, "bag not found"),
    ],
)
def test_bad_command_lines_are_one_line(args: tuple[str, ...], code: int, problem: str) -> None:
    r = _run(*args)
    assert r.returncode == code, r.stdout + r.stderr
    assert problem in r.stderr and "Traceback" not in r.stderr + r.stdout


def test_a_world_with_an_absurd_resolution_is_one_line(tmp_path: Path) -> None:
    (tmp_path / "w.pgm").write_bytes(b"P5 2 2 255\n" + bytes(4))
    (tmp_path / "w.yaml").write_text("image: w.pgm\nresolution: 1.0e+300\norigin: [0, 0, 0]\n")
    r = _run("segment", str(tmp_path / "w.yaml"), "--out", str(tmp_path / "x.png"))
    assert r.returncode == 1 and "resolution must be" in r.stderr and "Traceback" not in r.stderr


def test_values_reach_the_node_as_their_declared_type() -> None:
    hints = {"time_budget": float, "output": str, "iterations": int, "smooth": bool, "topics": tuple[str, ...]}
    assert typed_override("trainer", "time_budget", "8", hints) == "8.0"
    assert typed_override("recorder", "output", "2024", hints) == "'2024'"
    assert typed_override("recorder", "output", "it's", hints) == "'it''s'"
    assert typed_override("trainer", "iterations", "5", hints) == "5"
    assert typed_override("x", "smooth", "true", hints) == "true"
    assert typed_override("x", "topics", "['a','b']", hints) == "['a','b']"
    for key, value in (("iterations", "5.5"), ("smooth", "1"), ("time_budget", "true"), ("topics", "a")):
        with pytest.raises(UsageError):
            typed_override("x", key, value, hints)


def test_record_into_a_numeric_name_records(tmp_path: Path) -> None:
    r = _run("record", "/rosout", "--out", "2024", "--duration", "3", cwd=tmp_path, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Traceback" not in r.stdout + r.stderr
    assert (tmp_path / "2024" / "metadata.yaml").exists()


def test_an_int_for_a_float_parameter_starts_the_node(tmp_path: Path) -> None:
    from conftest import generated_world

    world = generated_world(tmp_path, "w", rooms=3, seed=1)
    r = _run(
        "launch", "known_map", "--world", str(world), "--param", "planner.timeout:=8", "--duration", "8", timeout=60
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "planner ready" in r.stdout and "Traceback" not in r.stdout + r.stderr
