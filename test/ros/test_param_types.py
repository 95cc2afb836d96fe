"""Parameters from the Param tables: integers for doubles at run time, undeclared names.

``ros2 param set /controller kp_a_per_m 1000`` sends an INTEGER; rclpy refuses it for a
parameter declared DOUBLE unless the node converts it first (issue #23, measured item 8). A
parameter the node does not declare is ignored by rclpy without a word; the node names it.
"""
from __future__ import annotations

import subprocess
import sys

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from stewart_ros.params import (Param, declare_parameters, undeclared_overrides,
                                validate_changes)

TABLE = (
    Param('gain_a_per_m', 1.5, 'A/m', 'a gain', 0.0, 1.0e4, read_only=False),
    Param('count', 2, '1', 'a count', 0, 100, read_only=False),
    Param('limits_m', [0.1, 0.2], 'm', 'two limits', 0.0, 1.0, read_only=False, length=2),
)
SECOND = (Param('rate_hz', 10.0, 'Hz', 'a rate', 0.1, 1.0e3, read_only=False),)


@pytest.fixture
def node():
    ctx = Context()
    rclpy.init(context=ctx)
    n = Node('param_types', context=ctx,
             parameter_overrides=[Parameter('gain_a_per_m', value=3),
                                  Parameter('no_such_parameter', value=1),
                                  Parameter('use_sim_time', value=True)])
    declare_parameters(n, TABLE)
    declare_parameters(n, SECOND)         # a second table on one node (as the controller)
    n.add_on_set_parameters_callback(lambda ps: validate_changes(TABLE + SECOND, ps))
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def test_an_integer_for_a_double_is_accepted_at_start_and_at_run_time(node) -> None:
    assert node.get_parameter('gain_a_per_m').type_ == Parameter.Type.DOUBLE
    assert node.get_parameter('gain_a_per_m').value == 3.0
    result = node.set_parameters([Parameter('gain_a_per_m', Parameter.Type.INTEGER, 1000)])
    assert [r.successful for r in result] == [True], result
    value = node.get_parameter('gain_a_per_m')
    assert value.type_ == Parameter.Type.DOUBLE and value.value == 1000.0
    # The second table's parameter too, in one atomic set with the first: each once.
    both = node.set_parameters_atomically([Parameter('rate_hz', Parameter.Type.INTEGER, 20),
                                           Parameter('gain_a_per_m', Parameter.Type.INTEGER, 7)])
    assert both.successful, both.reason
    assert node.get_parameter('rate_hz').value == 20.0
    assert node.get_parameter('gain_a_per_m').value == 7.0


def test_an_integer_array_for_a_double_array_is_accepted(node) -> None:
    result = node.set_parameters([Parameter('limits_m', Parameter.Type.INTEGER_ARRAY, [0, 1])])
    assert result[0].successful, result[0].reason
    value = node.get_parameter('limits_m')
    assert value.type_ == Parameter.Type.DOUBLE_ARRAY and list(value.value) == [0.0, 1.0]


def test_what_is_not_a_number_or_out_of_range_is_still_refused(node) -> None:
    text = node.set_parameters([Parameter('gain_a_per_m', Parameter.Type.STRING, 'fast')])[0]
    assert not text.successful
    out_of_range = node.set_parameters([Parameter('gain_a_per_m', Parameter.Type.INTEGER,
                                                  100000)])[0]
    assert not out_of_range.successful and 'gain_a_per_m' in out_of_range.reason
    # An integer parameter stays an integer; a fractional double is not an integer.
    assert node.set_parameters([Parameter('count', Parameter.Type.INTEGER, 5)])[0].successful
    assert node.get_parameter('count').type_ == Parameter.Type.INTEGER
    assert not node.set_parameters([Parameter('count', Parameter.Type.DOUBLE, 2.5)])[0].successful
    assert node.get_parameter('gain_a_per_m').value == 3.0


def test_a_parameter_the_node_does_not_declare_is_named(node) -> None:
    assert undeclared_overrides(node) == ['no_such_parameter']     # use_sim_time is rclpy's


WARN_PROBE = '''
import sys
import rclpy
from rclpy.node import Node
from stewart_ros.node import run_node
from stewart_ros.params import Param, declare_parameters
def factory():
    node = Node('undeclared_probe')
    declare_parameters(node, (Param('rate_hz', 10.0, 'Hz', 'a rate'),))
    node.create_timer(0.01, lambda: rclpy.try_shutdown())
    return node
print(run_node(factory, 'undeclared_probe',
               ['probe', '--ros-args', '--params-file', sys.argv[1]]))
'''


def test_run_node_warns_about_an_undeclared_parameter_by_name(graph_env, tmp_path) -> None:
    params = tmp_path / 'probe.yaml'
    params.write_text('undeclared_probe:\n  ros__parameters:\n    rate_hz: 5\n'
                      '    demand_wait_timeout_s: 0.2\n')
    out = subprocess.run([sys.executable, '-c', WARN_PROBE, str(params)], env=graph_env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and out.stdout.split()[-1] == '0', out.stderr
    warnings = [ln for ln in out.stderr.splitlines() if 'does not declare' in ln]
    assert len(warnings) == 1, out.stderr
    assert 'demand_wait_timeout_s' in warnings[0] and 'valid: rate_hz' in warnings[0]
    assert 'WARN' in warnings[0]
