"""A lossy, slow link between the controller and the plant, as a node process.

``python relay.py [--drop P] [--delay-ms D] [--gap-after-s A --gap-s G] [--drop-step K]
[--seed S] [--subscribers N]`` forwards ``/legs/currents_raw`` (the controller's output,
remapped) to ``/legs/currents`` as raw CDR bytes: dropping a fraction ``P`` of the messages
(seeded), delaying each by ``D`` ms, forwarding nothing for ``G`` seconds once ``A`` seconds
have passed since the first message, or dropping the command of step ``K``. It counts what it
forwarded and dropped and prints the counts when stopped (SIGINT/SIGTERM).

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


def parse_args() -> argparse.Namespace:
    """Return the command line (module docstring)."""
    parser = argparse.ArgumentParser()
    parser.add_argument('--drop', type=float, default=0.0)
    parser.add_argument('--delay-ms', type=float, default=0.0)
    parser.add_argument('--gap-after-s', type=float, default=-1.0)
    parser.add_argument('--gap-s', type=float, default=0.0)
    parser.add_argument('--drop-step', type=int, default=-1)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--subscribers', type=int, default=2)
    return parser.parse_args()


class Relay:
    """Forward, drop or delay each command; a thread publishes what is held."""

    def __init__(self, node, args: argparse.Namespace) -> None:  # noqa: ANN001
        self.args = args
        self.rng = random.Random(args.seed)
        self.pub = node.create_publisher(ActuatorCurrents, TOPIC_CURRENTS, QOS_STREAM)
        self.queue: collections.deque[tuple[float, bytes]] = collections.deque()
        self.lock = threading.Condition()
        self.counts = {'received': 0, 'forwarded': 0, 'dropped': 0}
        self.first_s: float | None = None
        self.opened = False
        self.running = True
        node.create_subscription(ActuatorCurrents, RAW, self.on_raw, QOS_STREAM, raw=True)
        self.thread = threading.Thread(target=self.forward, daemon=True)
        self.thread.start()

    def gate_open(self) -> bool:
        """Return True once the writer has matched its readers (then it stays open)."""
        if not self.opened and self.pub.get_subscription_count() >= self.args.subscribers:
            self.opened = True
        return self.opened

    def dropped(self, now: float, data: bytes) -> bool:
        """Return True if this command is to be lost (gap, named step, random loss)."""
        a = self.args
        if self.first_s is None:
            self.first_s = now
        elapsed = now - self.first_s
        return ((0 <= a.gap_after_s <= elapsed < a.gap_after_s + a.gap_s)
                or (a.drop_step >= 0 and wire.decode_currents(data).step == a.drop_step)
                or (a.drop > 0 and self.rng.random() < a.drop))

    def on_raw(self, data: bytes) -> None:
        now = time.monotonic()
        self.counts['received'] += 1
        if self.dropped(now, data):
            self.counts['dropped'] += 1
            return
        with self.lock:
            if self.args.delay_ms <= 0 and not self.queue and self.gate_open():
                self.pub.publish(data)     # no delay, nothing held: at once, as a wire would
                self.counts['forwarded'] += 1
                return
            self.queue.append((now + self.args.delay_ms * 1e-3, data))
            self.lock.notify()

    def forward(self) -> None:
        while self.running:
            with self.lock:
                while self.running and not (self.queue and self.gate_open()):
                    self.lock.wait(0.01 if self.queue else 0.1)
                if not self.queue:
                    continue
                due, data = self.queue[0]
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            with self.lock:        # published before it leaves the queue: none overtakes it
                try:
                    self.pub.publish(data)
                except Exception:  # noqa: BLE001 - shutting down
                    return
                self.queue.popleft()
            self.counts['forwarded'] += 1

    def stop(self) -> None:
        self.running = False
        with self.lock:
            self.lock.notify()
        self.thread.join(timeout=2.0)


def main() -> int:
    args = parse_args()
    rclpy.init()
    node = rclpy.create_node('relay')
    relay = Relay(node, args)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        relay.stop()
        print(f'relay counts: {relay.counts}', flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
