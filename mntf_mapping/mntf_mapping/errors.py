"""Narrow errors of mntf_mapping."""

from __future__ import annotations

from mntf_common.errors import MntfError


class MappingError(MntfError):
    """A sensor message or map cannot be used; the message is skipped, nothing is lost."""


class MapTooLarge(MappingError):
    """A sweep would grow the grid beyond its size limit; the sweep is skipped."""
