"""Narrow errors of mntf_bringup."""

from __future__ import annotations

from mntf_common.errors import MntfError


class StackError(MntfError):
    """The stack definition or a launch request is invalid (unknown node, bad remap, ...)."""


class NodeDied(MntfError):
    """A supervised node process exited without being asked to."""


class UsageError(StackError):
    """The command line itself is wrong (unknown node, malformed override): exit code 2."""
