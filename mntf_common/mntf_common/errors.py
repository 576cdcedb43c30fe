"""Narrow error types of mntf_common; callers translate them at their boundary."""

from __future__ import annotations


class MntfError(Exception):
    """Base of every error the mntf packages raise on purpose."""


class WorldError(MntfError):
    """A map_server world (YAML + image) cannot be read or is malformed.

    The message names the file and the problem in one line.
    """


class GridError(MntfError):
    """A grid map has an impossible shape, resolution or content."""


class ConfigError(MntfError):
    """A configuration value is out of range or of the wrong type."""


class MessageError(MntfError):
    """A received message is malformed (missing fields, inconsistent sizes, ...).

    ``cause`` is a short key for what is wrong (counted and throttled per key)."""

    def __init__(self, message: str, cause: str = "malformed") -> None:
        super().__init__(message)
        self.cause = cause


class PathError(MntfError):
    """A path named by a message, request or manifest leaves the directory it belongs to."""


class TransformError(MntfError):
    """A transform is missing, too old, or malformed (names the frames and the stamp)."""
