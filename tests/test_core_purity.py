"""The algorithm modules (each package's core/) never import rclpy or a message package."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE_FILES = sorted(ROOT.glob("mntf_*/mntf_*/core/*.py"))
FORBIDDEN_PREFIXES = ("rclpy", "rosidl", "builtin_interfaces", "rcl_interfaces")


def _forbidden(name: str) -> bool:
    top = name.split(".")[0]
    return top.startswith(FORBIDDEN_PREFIXES) or top.endswith("_msgs") or top.endswith("_srvs")


@pytest.mark.parametrize("path", CORE_FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_ros_imports_in_core_source(path: Path) -> None:
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for name in names:
            assert not _forbidden(name), f"{path}: imports {name}"


def test_no_ros_modules_loaded_by_core_transitively() -> None:
    modules = [".".join(p.relative_to(p.parents[2]).with_suffix("").parts) for p in CORE_FILES]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0].startswith(('rclpy', 'rosidl')) "
        "or m.split('.')[0].endswith(('_msgs', '_srvs')))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"core modules pull in {out.stdout.strip()}"
    assert len(modules) >= 8
