"""Planner error codes: Nav2's numbering (nav2_msgs ComputePathToPose) extended above 208.

Mirrors the constants of mntf_msgs/srv/PlanPath; a test checks the two never drift.
"""

from __future__ import annotations

from enum import IntEnum


class PlanErrorCode(IntEnum):
    NONE = 0
    UNKNOWN = 200
    INVALID_PLANNER = 201
    TF_ERROR = 202
    START_OUTSIDE_MAP = 203
    GOAL_OUTSIDE_MAP = 204
    START_OCCUPIED = 205
    GOAL_OCCUPIED = 206
    TIMEOUT = 207
    NO_VALID_PATH = 208
    START_UNKNOWN = 209
    GOAL_UNKNOWN = 210
    INVALID_REQUEST = 211
    NO_ROUTE_IN_GRAPH = 212
    EMPTY_GRAPH = 213
    NO_NEURAL_PATH = 214
