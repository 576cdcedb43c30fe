"""Narrow planning errors; each carries the PlanPath error code the node answers with."""

from __future__ import annotations

from mntf_common.errors import MntfError
from mntf_planner.core.codes import PlanErrorCode


class PlanningError(MntfError):
    code: PlanErrorCode = PlanErrorCode.UNKNOWN


class InvalidRequest(PlanningError):
    code = PlanErrorCode.INVALID_REQUEST


class NoMap(PlanningError):
    code = PlanErrorCode.INVALID_PLANNER


class WrongFrame(PlanningError):
    code = PlanErrorCode.TF_ERROR


class StartOutsideMap(PlanningError):
    code = PlanErrorCode.START_OUTSIDE_MAP


class GoalOutsideMap(PlanningError):
    code = PlanErrorCode.GOAL_OUTSIDE_MAP


class StartOccupied(PlanningError):
    code = PlanErrorCode.START_OCCUPIED


class GoalOccupied(PlanningError):
    code = PlanErrorCode.GOAL_OCCUPIED


class StartUnknown(PlanningError):
    code = PlanErrorCode.START_UNKNOWN


class GoalUnknown(PlanningError):
    code = PlanErrorCode.GOAL_UNKNOWN


class PlanTimeout(PlanningError):
    code = PlanErrorCode.TIMEOUT


class NoValidPath(PlanningError):
    code = PlanErrorCode.NO_VALID_PATH


class NoRouteInGraph(PlanningError):
    code = PlanErrorCode.NO_ROUTE_IN_GRAPH


class EmptyGraph(PlanningError):
    code = PlanErrorCode.EMPTY_GRAPH


class NoNeuralPath(PlanningError):
    """A neural-only request whose route needs a network's rollout that did not arrive within
    the step budget or failed the clearance check (the grid would have replaced it)."""

    code = PlanErrorCode.NO_NEURAL_PATH


class BundleError(MntfError):
    """A map bundle cannot be written or read; subclasses say why (LoadMap error codes)."""


class BundleNotFound(BundleError):
    pass


class InvalidBundle(BundleError):
    pass


class IncompatibleModel(BundleError):
    pass


class RefusedPath(BundleError):
    """A save path that would replace something this product did not write, or the served bundle."""


class WeightsRefused(MntfError):
    """Weights answered by ``get_weights`` that are not kept: wrong subnetwork, too large, or
    bytes that do not have the SHA-256 the answer states."""
