"""Managed (lifecycle) nodes: plant, controller and trajectory as ``rclpy.lifecycle`` nodes.

The ROS 2 node life cycle (design.ros2.org/articles/node_lifecycle.html), as nav2's lifecycle
manager and ros2_control drive it, mapped onto the suite's nodes:

* *constructed* (unconfigured): the parameters are declared (``--ros-args -p`` overrides are
  coerced and checked already, so ``ros2 param set`` works before configure);
* **configure**: the parameters are read and checked again (a value set since), the platform
  and controller files read, the numba kernels loaded, publishers, services and the lockstep
  reporter created. A bad value fails the transition (the node stays unconfigured and logs
  why);
* **activate**: the start gate, the subscriptions and the stepping (lockstep: the run starts
  once the gate opens; realtime: the wall-clock loop);
* **deactivate**: the stepping stops (the activation's timers and subscriptions are destroyed,
  the realtime plant's thread is stopped). A realtime node may be activated again and
  continues from its state; a lockstep run cannot resume (messages its peers sent meanwhile are
  gone: it would stall), so a lockstep node refuses a second activation until **cleanup**
  (everything of configure destroyed) and a new configure start a new run from t = 0;
* **shutdown**: stepping stopped, as deactivate.

``<node>/get_state``, ``<node>/change_state`` (and the other ``ros2 lifecycle`` services) come
with rclpy's :class:`~rclpy.lifecycle.LifecycleNode`; they live in the node's namespace.

By hand a node must run as before: the parameter ``autostart`` (default true) makes the
constructor go through configure and activate itself, raising the configuration error it met
(``run_node`` reports it in one line, exit 2). The DDS engine and a launch file start the nodes
with ``autostart:=false`` and drive the transitions (configure all, then activate all).
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

from lifecycle_msgs.msg import State as StateMsg
from lifecycle_msgs.msg import Transition
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn

from rclpy.exceptions import ParameterUninitializedException
# rclpy's own handle on its C layer (as rclpy.lifecycle imports it): its RCLError
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from .params import Param, declare_parameters, validate_value, warn_undeclared_overrides

__all__ = ['ManagedNode', 'declare_or_read', 'AUTOSTART', 'CHANGE_STATE', 'GET_STATE',
           'PRIMARY_STATES', 'TRANSITION_CONFIGURE', 'TRANSITION_ACTIVATE']

#: The parameter every managed node declares (its tables list it for ``--help``).
AUTOSTART = Param('autostart', True, '', 'configure and activate at start (by hand); false: '
                  'wait for lifecycle transitions (ros2 lifecycle set, the DDS engine, launch)')
#: Relative service names of a lifecycle node (under its fully qualified name).
CHANGE_STATE = 'change_state'
GET_STATE = 'get_state'
TRANSITION_CONFIGURE = Transition.TRANSITION_CONFIGURE
TRANSITION_ACTIVATE = Transition.TRANSITION_ACTIVATE
PRIMARY_STATES = {StateMsg.PRIMARY_STATE_UNCONFIGURED: 'unconfigured',
                  StateMsg.PRIMARY_STATE_INACTIVE: 'inactive',
                  StateMsg.PRIMARY_STATE_ACTIVE: 'active',
                  StateMsg.PRIMARY_STATE_FINALIZED: 'finalized'}

_SUCCESS = TransitionCallbackReturn.SUCCESS
_FAILURE = TransitionCallbackReturn.FAILURE


def declare_or_read(node: Any, table: Sequence[Param]) -> dict[str, Any]:
    """Declare the parameters of ``table`` not declared yet; return every value, checked.

    What configure does: the first time it declares them (overrides coerced and checked,
    :func:`~stewart_ros.params.declare_parameters`); after a cleanup it reads the values they
    have now (a ``ros2 param set`` since) and checks them again.
    """
    new = [p for p in table if not node.has_parameter(p.name)]
    values = declare_parameters(node, new) if new else {}
    for p in table:
        if p.name in values:
            continue
        try:
            value = node.get_parameter(p.name).value
        except ParameterUninitializedException:
            value = []                             # an empty array stays uninitialised
        values[p.name] = validate_value(p, [] if value is None else value)
    return values


class ManagedNode(LifecycleNode):
    """A suite node with the life cycle of the module docstring.

    Subclasses implement :meth:`configure_node` (parameters read and checked, models and
    kernels, publishers), :meth:`activate_node` (gate, subscriptions, stepping) and, when
    stopping needs more than destroying the activation's timers and subscriptions (a thread),
    :meth:`stop_node`, and :meth:`cleanup_node` for what configure made beyond its entities.
    They call :meth:`start` at the end of their constructor.
    """

    #: Whether a run can continue after deactivate + activate (realtime nodes).
    resumable = False
    #: True while configure_node runs (the parameter callbacks it adds, cleanup removes).
    _configuring = False

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.autostart = bool(self.declare_parameter(AUTOSTART.name, AUTOSTART.default).value)
        #: What the last configure raised (None when it succeeded or did not run).
        self.configure_error: BaseException | None = None
        self._configured: list[Any] = []     # entities configure created (cleanup's)
        self._activated: list[Any] = []      # entities activate created (deactivate's)
        self._activations = 0
        self._parameter_callbacks: list[Callable[[], None]] = []   # cleanup removes them
        self._warned_overrides = False
        self._guard_change_state()

    def _guard_change_state(self) -> None:
        """Refuse a transition not valid from the current state instead of ending the node.

        rclpy 7.1.6 answers ``change_state`` by id with an RCLError out of the executor when
        the transition does not exist from the current state (``ros2 lifecycle set /plant
        configure`` on an active plant, or another run's orchestrator on the same domain):
        the node would die. The request is answered ``success = False`` and logged instead.
        """
        service = self._service_change_state
        handle = service.callback

        def guarded(request: Any, response: Any) -> Any:
            try:
                return handle(request, response)
            except _rclpy.RCLError as err:
                self.get_logger().warning(f'lifecycle transition {request.transition.id} '
                                          f'{request.transition.label!r} refused: not valid '
                                          f'from the current state ({err})')
                response.success = False
                return response
        service.callback = guarded

    def destroy_node(self) -> None:
        """Destroy the node, its lifecycle state machine included.

        rclpy 7.1.6's LifecycleNode keeps its state machine, which holds the rcl node, until
        the garbage collector frees the Python object: the node stayed in the ROS graph after
        ``destroy_node`` (its lifecycle services seen by another run's orchestrator, which then
        refused to drive its own nodes). Destroyed here at once.
        """
        super().destroy_node()
        machine = getattr(self, '_state_machine', None)
        if machine is not None:
            machine.destroy_when_not_in_use()

    # -- what a node implements ----------------------------------------------------------------
    def configure_node(self) -> None:
        """Read and check the parameters, build the models, create the publishers."""

    def activate_node(self) -> None:
        """Create the start gate and the subscriptions; start stepping."""

    def stop_node(self) -> None:
        """Stop what destroying timers and subscriptions does not (a stepping thread)."""

    def cleanup_node(self) -> None:
        """Release what configure made beyond the node's own entities (another node)."""

    # -- start-up by hand ----------------------------------------------------------------------
    def start(self) -> None:
        """With ``autostart``: configure and activate now; raise what configure raised."""
        if not self.autostart:
            self.get_logger().info('unconfigured: waiting for the lifecycle transitions '
                                   '(autostart:=false)')
            return
        self.trigger_configure()
        if self.configure_error is not None:
            raise self.configure_error
        self.trigger_activate()

    # -- transitions ---------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Configure (see the module docstring); FAILURE, logged, for a bad configuration."""
        self.configure_error = None
        before = self._entities()
        self._configuring = True
        try:
            self.configure_node()
        except Exception as err:  # noqa: BLE001 - rclpy would swallow it without a word
            self.configure_error = err
            self._destroy([e for e in self._entities() if e not in before])
            if not self.autostart:
                self.get_logger().error(f'configure failed: {err}')
            return _FAILURE
        finally:
            self._configuring = False
        self._configured = [e for e in self._entities() if e not in before]
        self._activations = 0
        if not self._warned_overrides:
            # Once every parameter is declared (run_node cannot: configure may come later).
            self._warned_overrides = True
            warn_undeclared_overrides(self)
        return _SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Activate: gate, subscriptions, stepping; a lockstep node only once per configure."""
        if self._activations and not self.resumable:
            self.get_logger().error('a lockstep run cannot resume after deactivate: cleanup '
                                    'and configure start a new run')
            return _FAILURE
        before = self._entities()
        self.activate_node()
        self._activated = [e for e in self._entities() if e not in before]
        self._activations += 1
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Deactivate: stop stepping."""
        self._stop()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Cleanup: destroy what configure created (and its parameter callbacks)."""
        self.cleanup_node()
        self._destroy(self._configured)
        self._configured = []
        for remove in self._parameter_callbacks:
            remove()
        self._parameter_callbacks = []
        return _SUCCESS

    def add_on_set_parameters_callback(self, callback: Any) -> None:
        """Add a parameter check as rclpy does; cleanup removes it (configure adds it again)."""
        super().add_on_set_parameters_callback(callback)
        if self._configuring:          # not rclpy's own (the TimeSource adds one at init)
            self._parameter_callbacks.append(
                lambda: self.remove_on_set_parameters_callback(callback))

    def add_post_set_parameters_callback(self, callback: Any) -> None:
        """Add a parameter hook as rclpy does; cleanup removes it."""
        super().add_post_set_parameters_callback(callback)
        if self._configuring:
            self._parameter_callbacks.append(
                lambda: self.remove_post_set_parameters_callback(callback))

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Shutdown: stop stepping (the process ends the rest)."""
        self._stop()
        return _SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop after a transition raised, and go back to unconfigured."""
        self.get_logger().error(f'lifecycle transition from {state.label} failed')
        self._stop()
        return _SUCCESS

    # -- helpers -------------------------------------------------------------------------------
    def _stop(self) -> None:
        self.stop_node()
        self._destroy(self._activated)
        self._activated = []

    def _entities(self) -> list[Any]:
        return [*self.timers, *self.subscriptions, *self.publishers, *self.services,
                *self.clients]

    def _destroy(self, entities: list[Any]) -> None:
        for e in entities:
            if e in self.timers:
                self.destroy_timer(e)
            elif e in self.subscriptions:
                self.destroy_subscription(e)
            elif e in self.publishers:
                self.destroy_publisher(e)
            elif e in self.services:
                self.destroy_service(e)
            elif e in self.clients:
                self.destroy_client(e)
