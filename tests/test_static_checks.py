"""ruff over the repository and mypy --strict over every package's core/ (pyproject.toml)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff() -> None:
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "."], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_mypy_strict_on_core() -> None:
    cores = sorted(str(p.relative_to(ROOT)) for p in ROOT.glob("mntf_*/mntf_*/core"))
    out = subprocess.run([sys.executable, "-m", "mypy", *cores], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
