"""Plant node in `realtime` mode with the controller and trajectory nodes on DDS.

Starts the three processes (as `ros2 run` would, loopback DDS, a free domain), lets the plant
step on the wall clock for ``--duration`` seconds at ``--rate`` Hz, and reports the achieved
rate and the period jitter (p99 of |period - 1/rate|) from /plant/status, plus the watchdog
trips (a controller that cannot keep up makes the plant fall back to its safe state).
Run: ``source tools/env.sh && python bench/bench_realtime.py [--rate 1000] [--duration 10]
[--plant-only] [--monitor-rate 100]``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

import rclpy
from rclpy.node import Node

from stewart_ros.topics import QOS_STATUS, TOPIC_PLANT_STATUS
from stewart_interfaces.msg import PlantStatus
from stewart_sim.engines.procs import allocate_domain_id, ros_environment, start_node


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, default=1000.0, help='plant rate (Hz)')
    parser.add_argument('--duration', type=float, default=10.0, help='measured time (s, wall)')
    parser.add_argument('--plant-only', action='store_true', help='no controller/trajectory')
    parser.add_argument('--priority', type=int, default=0,
                        help="plant realtime_priority (SCHED_FIFO 1-99; 0 = normal)")
    parser.add_argument('--monitor-rate', type=float, default=0.0,
                        help='monitor_rate_hz of plant and controller (Hz; 0 = every step)')
    args = parser.parse_args()
    domain, _hold = allocate_domain_id()
    env = ros_environment(domain_id=domain)
    os.environ.update(ROS_DOMAIN_ID=env['ROS_DOMAIN_ID'],
                      ROS_AUTOMATIC_DISCOVERY_RANGE=env['ROS_AUTOMATIC_DISCOVERY_RANGE'])
    common = ['-p', 'timing_mode:=realtime', '-p', f'monitor_rate_hz:={args.monitor_rate}']
    procs = [start_node('stewart_sim', 'plant', ['--ros-args', *common, '-p',
                                                 f'rate_hz:={args.rate}', '-p',
                                                 'status_rate_hz:=1.0', '-p',
                                                 f'realtime_priority:={args.priority}'],
                        env=env)]
    if not args.plant_only:
        procs.append(start_node('stewart_control', 'controller', [
            '--ros-args', *common, '-p', 'use_sim_time:=true', '-p',
            f'control_rate_hz:={args.rate}'], env=env))
        procs.append(start_node('stewart_sim', 'trajectory', [
            '--ros-args', '-p', 'timing_mode:=realtime', '-p', 'use_sim_time:=true', '-p',
            'profile:=roll_13deg'],
            env=env))
    rclpy.init()
    node = Node('bench_realtime')
    statuses: list[PlantStatus] = []
    node.create_subscription(PlantStatus, TOPIC_PLANT_STATUS, statuses.append, QOS_STATUS)
    try:
        warmup = time.monotonic() + 3.0
        while time.monotonic() < warmup:
            rclpy.spin_once(node, timeout_sec=0.05)
        statuses.clear()
        end = time.monotonic() + args.duration
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        for p in reversed(procs):
            p.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    if not statuses:
        print('no PlantStatus received')
        return 1
    rates = [s.achieved_rate_hz for s in statuses]
    jitter = [s.jitter_p99_s * 1e6 for s in statuses]
    print(f'realtime plant at {args.rate:g} Hz over {args.duration:g} s '
          f'({"plant only" if args.plant_only else "with controller + trajectory"}, '
          'monitoring topics '
          f'{"every step" if args.monitor_rate <= 0 else f"at {args.monitor_rate:g} Hz"}'
          f', plant priority {args.priority or "normal"}):')
    print(f'  achieved rate: median {statistics.median(rates):.0f} Hz '
          f'(min {min(rates):.0f}, max {max(rates):.0f})')
    print(f'  period jitter p99: median {statistics.median(jitter):.0f} us, '
          f'max {max(jitter):.0f} us')
    print(f'  watchdog trips: {statuses[-1].watchdog_trips}, mode {statuses[-1].mode_name}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
