"""Narrow errors of mntf_sim."""

from __future__ import annotations

from mntf_common.errors import MntfError


class SimError(MntfError):
    """The simulator cannot start or step (bad world, start pose in a wall, ...)."""


class BagError(MntfError):
    """A bag cannot be written or read (missing, truncated, unknown types); names the file."""
