"""Narrow errors of mntf_eval."""

from __future__ import annotations

from mntf_common.errors import MntfError


class EvalError(MntfError):
    """An evaluation cannot be run on this map (no room for the robot, no pairs, ...)."""
