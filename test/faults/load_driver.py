"""A load generator for the signal tests: publishes every per-step topic of the suite at a rate.

Run as a process (``python load_driver.py RATE_HZ``): /clock, /legs/state, /platform/demand and
/legs/currents as the suite's CDR bytes, on the suite's QoS, so a node under test is busy in
its callbacks (and publishing) when a signal arrives. Stops on SIGINT/SIGTERM.
"""
from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException
from rosgraph_msgs.msg import Clock

from stewart_interfaces.msg import ActuatorCurrents, LegState, PlatformMotion
from stewart_ros import wire
from stewart_ros.topics import (SUITE_TOPICS, TOPIC_CLOCK, TOPIC_CURRENTS, TOPIC_DEMAND,
                                TOPIC_LEG_STATE)


def main() -> int:
    rate_hz = float(sys.argv[1]) if len(sys.argv) > 1 else 1000.0
    rclpy.init()
    node = rclpy.create_node('load_driver')
    pubs = {t: node.create_publisher(cls, t, SUITE_TOPICS[t].qos) for t, cls in (
        (TOPIC_CLOCK, Clock), (TOPIC_LEG_STATE, LegState), (TOPIC_DEMAND, PlatformMotion),
        (TOPIC_CURRENTS, ActuatorCurrents))}
    lengths = np.full(6, 1.0106)
    zeros = np.zeros(6)
    period = 1.0 / rate_hz
    k = 0
    next_t = time.monotonic()
    try:
        while rclpy.ok():
            stamp = k * 1_000_000
            pubs[TOPIC_CLOCK].publish(wire.encode_clock(stamp))
            pubs[TOPIC_LEG_STATE].publish(wire.encode_leg_state(stamp, lengths, zeros, zeros))
            pubs[TOPIC_DEMAND].publish(wire.encode_motion(stamp, zeros, zeros, zeros, 1.0))
            pubs[TOPIC_CURRENTS].publish(wire.encode_currents(
                stamp, k, zeros, zeros, zeros, [False] * 6, lengths, zeros, zeros, 'none'))
            k += 1
            next_t += period
            delay = next_t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:
                next_t = time.monotonic()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
