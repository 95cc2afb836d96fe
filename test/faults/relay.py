"""A lossy, slow link between the controller and the plant, as a node process.

``python relay.py [--drop P] [--delay-ms D] [--gap-after-s A --gap-s G] [--drop-step K]
[--seed S] [--subscribers N]`` forwards ``/legs/currents_raw`` (the controller's output, remapped) to
``/legs/currents`` as raw CDR bytes: dropping a fraction ``P`` of the messages (seeded),
delaying each by ``D`` ms, forwarding nothing for ``G`` seconds once ``A`` seconds have passed
since the first message, or dropping the command of step ``K``. It counts what it forwarded and
dropped and prints the counts when stopped (SIGINT/SIGTERM).

Like the suite's own publishers it has a start gate: it holds what it would forward until its
``/legs/currents`` writer has matched ``N`` readers (the plant and the recorder). Without it a
recorder that matched the relay late missed the first commands, never acknowledged, and held a
lockstep plant at its recorder window for good (a CI run's stall at step 100).
"""
from __future__ import annotations

import argparse
import collections
import random
import sys
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from stewart_interfaces.msg import ActuatorCurrents
from stewart_ros import wire
from stewart_ros.topics import QOS_STREAM, TOPIC_CURRENTS

RAW = TOPIC_CURRENTS + '_raw'


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--drop', type=float, default=0.0)
    parser.add_argument('--delay-ms', type=float, default=0.0)
    parser.add_argument('--gap-after-s', type=float, default=-1.0)
    parser.add_argument('--gap-s', type=float, default=0.0)
    parser.add_argument('--drop-step', type=int, default=-1)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--subscribers', type=int, default=2)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    rclpy.init()
    node = rclpy.create_node('relay')
    pub = node.create_publisher(ActuatorCurrents, TOPIC_CURRENTS, QOS_STREAM)
    queue: collections.deque[tuple[float, bytes]] = collections.deque()
    lock = threading.Condition()
    counts = {'received': 0, 'forwarded': 0, 'dropped': 0}
    first = [None]
    opened = [False]

    def gate_open() -> bool:
        if not opened[0] and pub.get_subscription_count() >= args.subscribers:
            opened[0] = True
        return opened[0]

    def on_raw(data: bytes) -> None:
        now = time.monotonic()
        counts['received'] += 1
        if first[0] is None:
            first[0] = now
        elapsed = now - first[0]
        if args.gap_after_s >= 0 and args.gap_after_s <= elapsed < args.gap_after_s + args.gap_s:
            counts['dropped'] += 1
            return
        if args.drop_step >= 0 and wire.decode_currents(data).step == args.drop_step:
            counts['dropped'] += 1
            return
        if args.drop > 0 and rng.random() < args.drop:
            counts['dropped'] += 1
            return
        with lock:
            if args.delay_ms <= 0 and not queue and gate_open():
                pub.publish(data)        # no delay, nothing held: at once, as a wire would
                counts['forwarded'] += 1
                return
            queue.append((now + args.delay_ms * 1e-3, data))
            lock.notify()

    node.create_subscription(ActuatorCurrents, RAW, on_raw, QOS_STREAM, raw=True)
    running = [True]

    def forward() -> None:
        while running[0]:
            with lock:
                while running[0] and not (queue and gate_open()):
                    lock.wait(0.01 if queue else 0.1)
                if not queue:
                    continue
                due, data = queue[0]
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            with lock:        # published before it leaves the queue: none overtakes it
                try:
                    pub.publish(data)
                except Exception:  # noqa: BLE001 - shutting down
                    return
                queue.popleft()
            counts['forwarded'] += 1

    thread = threading.Thread(target=forward, daemon=True)
    thread.start()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        running[0] = False
        with lock:
            lock.notify()
        thread.join(timeout=2.0)
        print(f'relay counts: {counts}', flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
