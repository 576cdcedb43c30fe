"""Narrow errors of mntf_fields."""

from __future__ import annotations

from mntf_common.errors import MntfError


class FieldError(MntfError):
    """A neural time field cannot be built, trained or used."""


class EmptyDomain(FieldError):
    """The subnetwork's domain has no cell the robot fits in."""


class CheckpointError(FieldError):
    """A checkpoint is missing, unreadable, or was written with another configuration."""
