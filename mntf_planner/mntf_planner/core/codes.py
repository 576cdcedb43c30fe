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


# nav2_msgs/action/ComputePathToPose knows the codes up to NO_VALID_PATH (208); the planner's
# own refinements are reported there as the Nav2 code a behaviour tree reacts to the same way.
_NAV2_FOR = {
    PlanErrorCode.START_UNKNOWN: PlanErrorCode.START_OCCUPIED,
    PlanErrorCode.GOAL_UNKNOWN: PlanErrorCode.GOAL_OCCUPIED,
    PlanErrorCode.INVALID_REQUEST: PlanErrorCode.UNKNOWN,
    PlanErrorCode.NO_ROUTE_IN_GRAPH: PlanErrorCode.NO_VALID_PATH,
    PlanErrorCode.EMPTY_GRAPH: PlanErrorCode.INVALID_PLANNER,
    PlanErrorCode.NO_NEURAL_PATH: PlanErrorCode.NO_VALID_PATH,
}


def nav2_code(code: PlanErrorCode) -> int:
    """The ComputePathToPose error code for ``code`` (identical up to 208)."""
    return int(_NAV2_FOR.get(code, code))
