"""Exchange every stewart_interfaces message and service between two processes over DDS.

``interfaces_demo talker`` publishes one deterministic sample of each message type (every field
filled from a seed) and serves both services; ``interfaces_demo listener`` subscribes, rebuilds the
expected samples from the same seed, compares them field by field, calls both services, and exits
0 once every type has arrived intact (1 on timeout or mismatch). The orchestrator's ``demo``
scenario and the DDS test run the pair as two separate processes.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from stewart_ros.topics import QOS_STREAM
from stewart_interfaces import msg as smsg
from stewart_interfaces import srv as ssrv

__all__ = ['MESSAGE_TYPES', 'SERVICE_TYPES', 'fill_sample', 'main']

MESSAGE_TYPES = (smsg.PlatformMotion, smsg.LegState, smsg.ActuatorCurrents, smsg.PoseEstimate,
                 smsg.PlantStatus, smsg.ControllerStatus, smsg.TrajectoryStatus,
                 smsg.LockstepReport, smsg.MessageBlock)
SERVICE_TYPES = (ssrv.ResetPlant, ssrv.SetFeedforwardModel)
_PRIMITIVE = {'double': float, 'float': float, 'boolean': bool, 'string': str}


def _value(kind: str, seed: int) -> Any:
    if kind in ('double', 'float'):
        return 0.25 * seed + 0.125  # never 0.0, the default
    if kind == 'boolean':
        return True  # never False, the default
    if kind == 'string':
        return f'sample-{seed}'
    if kind.startswith(('uint', 'int', 'octet', 'byte', 'char')):
        return seed % 200 + 1  # never 0, the default
    raise TypeError(f'no filler for field type {kind!r}')


def fill_sample(message: Any, seed: int = 1) -> Any:
    """Fill every field of a ROS message (recursively) with values derived from ``seed``."""
    for i, (name, kind) in enumerate(message.get_fields_and_field_types().items()):
        s = seed * 31 + i
        if '[' in kind or kind.startswith('sequence<'):
            base = kind.split('[')[0] if '[' in kind else kind[9:].split(',')[0].rstrip('>')
            size = int(kind.split('[')[1].rstrip(']')) if '[' in kind and kind[-2] != '[' else 3
            if base not in _PRIMITIVE and not base.startswith(('uint', 'int')):
                raise TypeError(f'no filler for array of {base!r}')
            setattr(message, name, [_value(base, s + k) for k in range(size)])
        elif '/' in kind:
            fill_sample(getattr(message, name), s)
        else:
            setattr(message, name, _value(kind, s))
    return message


def _topic(msg_type: type) -> str:
    # Relative, as every name of the suite: talker and listener in one namespace find each other.
    return f'stewart_demo/{msg_type.__name__.lower()}'


class Talker(Node):
    """Publish one sample of each message type at 10 Hz and serve both services."""

    def __init__(self) -> None:
        super().__init__('interfaces_demo_talker')
        self._demo_pubs = [(self.create_publisher(t, _topic(t), QOS_STREAM), t)
                           for t in MESSAGE_TYPES]
        self._demo_services = [self.create_service(t, _topic(t),
                                              self._serve) for t in SERVICE_TYPES]
        self.create_timer(0.1, self._publish)

    def _publish(self) -> None:
        for pub, msg_type in self._demo_pubs:
            pub.publish(fill_sample(msg_type(), seed=MESSAGE_TYPES.index(msg_type) + 1))

    def _serve(self, request: Any, response: Any) -> Any:
        response.success = True
        response.message = f'echo {fill_sample(type(request)(), 7) == request}'
        return response


class Listener(Node):
    """Receive each message type, compare with the expected sample, call both services."""

    def __init__(self) -> None:
        super().__init__('interfaces_demo_listener')
        self.received: dict[str, bool] = {}
        self.services_ok: dict[str, bool] = {}
        for t in MESSAGE_TYPES:
            expected = fill_sample(t(), seed=MESSAGE_TYPES.index(t) + 1)
            self.create_subscription(t, _topic(t), self._make_callback(t.__name__, expected),
                                     QOS_STREAM)
        self._demo_clients = [(self.create_client(t, _topic(t)), t)
                         for t in SERVICE_TYPES]
        self._demo_pending: list[Any] = []

    def _make_callback(self, name: str, expected: Any):  # noqa: ANN202
        def callback(message: Any) -> None:
            if name not in self.received:
                self.received[name] = message == expected
                self.get_logger().info(
                    f'{name}: {"intact" if self.received[name] else "MISMATCH"}')
        return callback

    def call_services(self) -> None:
        for client, t in self._demo_clients:
            if t.__name__ in self.services_ok or any(p[1] is t for p in self._demo_pending):
                continue
            if client.service_is_ready():
                self._demo_pending.append((client.call_async(fill_sample(t.Request(), 7)), t))
        for future, t in list(self._demo_pending):
            if future.done():
                result = future.result()
                self.services_ok[t.__name__] = bool(result.success
                                                    and result.message == 'echo True')
                self.get_logger().info(
                    f'{t.__name__}: {"ok" if self.services_ok[t.__name__] else "MISMATCH"}')
                self._demo_pending.remove((future, t))

    def complete(self) -> bool:
        return (len(self.received) == len(MESSAGE_TYPES)
                and len(self.services_ok) == len(SERVICE_TYPES))


def main(argv: list[str] | None = None) -> int:
    """Run the talker or the listener (see module docstring)."""
    parser = argparse.ArgumentParser(prog='interfaces_demo', description=__doc__.splitlines()[0])
    parser.add_argument('role', choices=('talker', 'listener'))
    parser.add_argument('--timeout', type=float, default=20.0, help='listener timeout (s)')
    args = parser.parse_args(
        rclpy.utilities.remove_ros_args(sys.argv if argv is None else argv)[1:])
    rclpy.init()
    node: Talker | Listener = Talker() if args.role == 'talker' else Listener()
    code = 0
    try:
        if isinstance(node, Talker):
            rclpy.spin(node)
        else:
            deadline = time.monotonic() + args.timeout
            while rclpy.ok() and not node.complete() and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
                node.call_services()
            ok = node.complete() and all(node.received.values()) and all(node.services_ok.values())
            missing = [t.__name__ for t in MESSAGE_TYPES if t.__name__ not in node.received]
            print(f'interfaces_demo: {sum(node.received.values())}/{len(MESSAGE_TYPES)} messages '
                  f'and {sum(node.services_ok.values())}/{len(SERVICE_TYPES)} services intact'
                  + (f'; missing {missing}' if missing else ''), flush=True)
            code = 0 if ok else 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
