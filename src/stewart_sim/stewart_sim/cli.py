"""`stewart-sim`: the suite's orchestrator command line.

``stewart-sim demo`` starts an interfaces talker and listener as two processes (resolved as
``ros2 run`` does) and reports whether every message and service crossed DDS intact.
"""
from __future__ import annotations

import argparse
import sys
import time

from stewart_sim.procs import allocate_domain_id, ros_environment, start_node

__all__ = ['main']


def _demo(args: argparse.Namespace) -> int:
    domain, _hold = allocate_domain_id()
    env = ros_environment(domain_id=domain)
    print(f'stewart-sim demo: ROS_DOMAIN_ID={domain}, '
          f'ROS_AUTOMATIC_DISCOVERY_RANGE={env["ROS_AUTOMATIC_DISCOVERY_RANGE"]}', flush=True)
    talker = start_node('stewart_sim', 'interfaces_demo', ['talker'], env=env)
    listener = start_node('stewart_sim', 'interfaces_demo', ['listener', '--timeout',
                                                              str(args.timeout)], env=env)
    try:
        while listener.poll() is None:
            if talker.poll() is not None:
                print(f'stewart-sim demo: talker exited with {talker.poll()}', file=sys.stderr)
                return 1
            time.sleep(0.1)
        return listener.poll() or 0
    finally:
        listener.stop()
        talker.stop()


def main(argv: list[str] | None = None) -> int:
    """Parse the command line and run the chosen sub-command."""
    parser = argparse.ArgumentParser(prog='stewart-sim', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    demo = sub.add_parser('demo', help='exchange every project message between two processes')
    demo.add_argument('--timeout', type=float, default=20.0, help='seconds to wait (s)')
    demo.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == '__main__':
    sys.exit(main())
