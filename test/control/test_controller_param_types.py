"""``ros2 param set /controller kp_a_per_m 1000`` (an INTEGER) through the SetParameters service.

The controller declares its gains DOUBLE; the integer a user types is converted, not refused
(issue #23, measured item 8).
"""
from __future__ import annotations

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from stewart_control.controller_node import ControllerNode


def _set(executor, node, client, name: str, value: ParameterValue):
    future = client.call_async(SetParameters.Request(
        parameters=[ParameterMsg(name=name, value=value)]))
    executor.spin_until_future_complete(future, timeout_sec=30.0)
    assert future.done()
    return future.result().results[0]


def test_an_integer_gain_through_the_set_parameters_service() -> None:
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        ctrl = ControllerNode(context=ctx)
        user = Node('param_user', context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(ctrl)
        executor.add_node(user)
        client = user.create_client(SetParameters, '/controller/set_parameters')
        assert client.wait_for_service(timeout_sec=30.0)
        result = _set(executor, ctrl, client, 'kp_a_per_m', ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=1000))
        assert result.successful, result.reason
        assert ctrl.core.config.kp_a_per_m == 1000.0
        assert ctrl.get_parameter('kp_a_per_m').value == 1000.0
        # Still refused with its reason when out of range.
        negative = _set(executor, ctrl, client, 'kp_a_per_m', ParameterValue(
            type=ParameterType.PARAMETER_INTEGER, integer_value=-5))
        assert not negative.successful and 'kp_a_per_m' in negative.reason
        assert ctrl.core.config.kp_a_per_m == 1000.0
        executor.shutdown()
        user.destroy_node()
        ctrl.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
