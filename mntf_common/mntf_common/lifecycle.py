"""Managed (lifecycle) nodes, as Nav2's lifecycle_manager drives them.

:class:`ManagedNode` is rclpy's LifecycleNode with two additions. A ``change_state`` request
for a transition the current state does not have (activate while unconfigured) made rclpy's
service callback raise RCLError and killed the node; any DDS participant may send one, so the
request is answered ``success: false`` with a log line naming the transition and the state.
:meth:`ManagedNode.autostart` walks the node to active without a manager (``mntf launch``, the
launch file) and turns a failed configure into a ConfigError, which ``run_node`` reports in one
line with exit code 2.
"""

from __future__ import annotations

from typing import Any

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from mntf_common.errors import ConfigError

_TRANSITIONS = {
    v: k.removeprefix("TRANSITION_").lower() for k, v in vars(Transition).items() if k.startswith("TRANSITION_")
}


class ManagedNode(LifecycleNode):
    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.configure_error = ""  # why the last configure failed, for the autostart message
        service = self._service_change_state
        handler = service.callback

        def guarded(request: ChangeState.Request, response: ChangeState.Response) -> ChangeState.Response:
            try:
                return handler(request, response)
            except _rclpy.RCLError:
                name = request.transition.label or _TRANSITIONS.get(request.transition.id, str(request.transition.id))
                state = self._state_machine.current_state[1]
                self.get_logger().warn(f"transition '{name}' refused: not available from state '{state}'")
                response.success = False
                return response

        service.callback = guarded

    @property
    def lifecycle_state(self) -> str:
        return str(self._state_machine.current_state[1])

    def autostart(self) -> None:
        """Configure and activate now; ConfigError naming the cause when configure fails."""
        if self.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise ConfigError(f"{self.get_name()}: configure failed: {self.configure_error or 'see the log'}")
        if self.trigger_activate() != TransitionCallbackReturn.SUCCESS:
            raise ConfigError(f"{self.get_name()}: activate failed")
