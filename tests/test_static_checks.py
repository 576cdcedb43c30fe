"""ruff over the repository; mypy, strict (pyproject.toml), over every package: cores, nodes, CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff() -> None:
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "."], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_mypy_strict_on_every_package() -> None:
    packages = sorted(str(p.relative_to(ROOT)) for p in ROOT.glob("mntf_*/mntf_*") if (p / "__init__.py").is_file())
    assert len(packages) >= 9, packages
    out = subprocess.run([sys.executable, "-m", "mypy", *packages], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_no_type_ignore_in_packages() -> None:
    """Typing problems are fixed, not silenced."""
    hits = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in sorted(ROOT.glob("mntf_*/mntf_*/**/*.py"))
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if "type: ignore" in line
    ]
    assert not hits, hits
