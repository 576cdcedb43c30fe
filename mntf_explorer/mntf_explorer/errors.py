"""Narrow errors of mntf_explorer."""

from __future__ import annotations

from mntf_common.errors import MntfError


class ExplorationError(MntfError):
    """Exploration cannot go on (no map, no reachable frontier, planner unavailable)."""
