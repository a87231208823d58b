"""Managed nodes: the lifecycle (rclpy.lifecycle) every node of the package follows.

Each node is a LifecycleNode with the standard states and the standard services
(`ros2 lifecycle get/set/nodes`, lifecycle_msgs). What each state means here:

- unconfigured (after start-up with autostart false, or after cleanup): the node's
  parameters are declared and checked (an invalid start-up value still refuses the start),
  its services, action and topics are in the graph, and it serves nothing: every service
  answers the typed code NOT_ACTIVE (restart_trajectory: success false), every goal is
  rejected at goal time, no topic but /diagnostics is published.
- inactive (after configure, or deactivate): the same, with the node's work prepared.
- active (after activate): the node serves, streams and publishes.
- finalized (after shutdown): as unconfigured; once every node of a process is finalized,
  the process exits with code 0.

configure loads the mechanism a node serves (its `mechanism` parameter): a bad name or file
fails the transition with one logged line naming the file's field, and with autostart the
process's start-up refuses with that line (exit 2).

What the transitions do and release is each node's (`configure_work`, `activate_work`,
`deactivate_work`, `cleanup_work`): the trajectory node starts its stream at activate and
stops it at deactivate, the optimiser aborts a running goal at deactivate (its client told
why) and closes its Dask cluster at cleanup. /diagnostics shows each node's state
('lifecycle state'), at level WARN while it is not active.

With the parameter `autostart` true (the default) a node configures and activates itself
at start-up, so that a plain `manip-design bringup` or `ros2 launch` serves at once.
"""

import threading
from typing import Any, Optional

from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter

from .codes import fail, RequestError, ResultCode
from .parameters import declare, ParameterSpec
from ..errors import ManipDesignError

ACTIVE, FINALIZED = 'active', 'finalized'
AUTOSTART = ParameterSpec(
    'autostart', True, 'configure and activate the node at start-up; false: wait '
    'unconfigured for `ros2 lifecycle set NODE configure`, then `activate`', read_only=True)


class ManagedNode(LifecycleNode):
    """A LifecycleNode whose work is gated on the active state (see the module)."""

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self._active = threading.Event()
        # Why the last configure failed (None: it did not), and whether start() runs it.
        self.configure_error: Optional[ManipDesignError] = None
        self._starting = False
        self.autostart = declare(self, [AUTOSTART])[AUTOSTART.name]

    def _check_undeclared_parameters(self, parameter_list: Any) -> None:
        """Refuse a set of undeclared parameters naming them (rclpy's check, corrected).

        rclpy 7.1.6 tests its generator of undeclared names with any() and then lists what is
        left of it: the reason read 'undeclared parameter(s): []'.
        """
        undeclared = [parameter.name for parameter in parameter_list
                      if isinstance(parameter, Parameter) and parameter.name not in
                      self._parameters]
        if undeclared and not self._allow_undeclared_parameters:
            raise ParameterNotDeclaredException(undeclared)
        super()._check_undeclared_parameters(parameter_list)

    def start(self) -> None:
        """Configure and activate the node if `autostart` is true (the process's start-up).

        Raises
        ------
        ManipDesignError
            If configure fails (a mechanism that cannot be loaded): the process's start-up
            refuses with that one line.
        """
        if self.autostart:
            self._starting = True
            try:
                self.trigger_configure()
            finally:
                self._starting = False
            if self.configure_error is not None:
                raise self.configure_error
            self.trigger_activate()

    @property
    def is_active(self) -> bool:
        """Return True in the active state."""
        return self._active.is_set()

    @property
    def lifecycle_state(self) -> str:
        """Return the label of the node's lifecycle state ('unconfigured', 'active', ...)."""
        return self._state_machine.current_state[1]

    def not_active(self, response: Any) -> Any:
        """Fill `response` (a response with code and message) with NOT_ACTIVE."""
        return fail(response, RequestError(
            ResultCode.NOT_ACTIVE, f'{self.get_fully_qualified_name()} is '
            f'{self.lifecycle_state}, not active: ros2 lifecycle set '
            f'{self.get_fully_qualified_name()} activate'))

    # --- the work of each transition: the nodes override what they need -------------------

    def configure_work(self) -> None:
        """Prepare the node's work (unconfigured -> inactive)."""

    def activate_work(self) -> None:
        """Start the node's work (inactive -> active)."""

    def deactivate_work(self) -> None:
        """Stop the node's work (active -> inactive)."""

    def cleanup_work(self) -> None:
        """Release what configure prepared (inactive -> unconfigured)."""

    # --- rclpy.lifecycle's callbacks --------------------------------------------------------

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Prepare the work; fail, in one logged line, if the core refuses it."""
        self.configure_error = None
        try:
            self.configure_work()
        except ManipDesignError as error:
            self.configure_error = error
            if not self._starting:
                # At start-up the process's refusal says it, once.
                self.get_logger().error(f'configure failed: {" ".join(str(error).split())}')
            return TransitionCallbackReturn.FAILURE
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Serve."""
        self._active.set()
        self.activate_work()
        self.get_logger().info('active')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop serving."""
        self._active.clear()
        self.deactivate_work()
        self.get_logger().info('inactive')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Release what configure prepared."""
        self.cleanup_work()
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop and release everything, from any primary state."""
        if self._active.is_set():
            self._active.clear()
            self.deactivate_work()
        if state.label != 'unconfigured':
            self.cleanup_work()
        self.get_logger().info('finalized')
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Recover to unconfigured after a transition that raised."""
        self._active.clear()
        return TransitionCallbackReturn.SUCCESS
