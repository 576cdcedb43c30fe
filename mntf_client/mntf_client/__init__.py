"""What a user's node needs to call the mntf stack: :class:`PlanClient` and :data:`SERVICE`."""

from mntf_client.plan_client import PlanClient
from mntf_client.qos import SERVICE

__all__ = ["SERVICE", "PlanClient"]
