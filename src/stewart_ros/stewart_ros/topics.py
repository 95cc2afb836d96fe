"""Topic and service names, message types and QoS profiles of the stewart suite: their one home.

Every node, both engines, the recorder, the analysis and the tests import from here, so a name,
a type or a QoS choice changes in one line. The names themselves live in
:mod:`stewart_ros.names` (importable without rclpy) and are re-exported here.

QoS, chosen on purpose:

* Control-loop and monitoring streams are RELIABLE with a deep writer history
  (:data:`STREAM_DEPTH`): in lockstep no step may be lost, and a reader that falls behind (the
  recorder under load, the controller holding look-ahead demands) must find every sample still
  in the writer's history. The lockstep windows below are sized to fit in it.
* Status topics are RELIABLE and TRANSIENT_LOCAL with a history of :data:`STATUS_DEPTH`, so a
  late subscriber (the orchestrator, rqt) gets the latest status and a recorder that matched
  late still gets every status published before it joined.
* Realtime readers of the loop topics use :data:`QOS_STREAM_REALTIME_READER` (shallow): a
  realtime node wants the newest sample, not a backlog.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, Iterable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .names import *  # noqa: F401,F403 - the names are part of this module's API
from .names import (STATUS_DEPTH, STREAM_DEPTH, TOPIC_CLOCK, TOPIC_CONTROLLER_STATUS,
                    TOPIC_CURRENTS, TOPIC_DEMAND, TOPIC_DEMAND_JOINT_STATES, TOPIC_JOINT_STATES,
                    TOPIC_LEG_STATE, TOPIC_MARKERS, TOPIC_PLANT_STATUS, TOPIC_POSE_ESTIMATE,
                    TOPIC_TRACKER_POSE, TOPIC_TRAJECTORY_STATUS, TOPIC_TRUE_MOTION)
from .names import __all__ as _names

__all__ = [*_names, 'QOS_STREAM', 'QOS_STREAM_REALTIME_READER', 'QOS_STATUS', 'QOS_CLOCK',
           'QOS_DISPLAY', 'QOS_REPORT', 'QOS_PROGRESS', 'QOS_BLOCKS', 'TopicSpec', 'SUITE_TOPICS',
           'DEFAULT_RECORDED_TOPICS', 'MONITOR_TOPICS', 'LOOP_TOPICS', 'STATUS_TOPICS',
           'acknowledged_streams', 'message_class']

# Command, state and monitoring streams at the control rate: reliable, deep (module docstring).
QOS_STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Realtime readers of the loop topics: the newest sample matters (compatible with QOS_STREAM).
QOS_STREAM_REALTIME_READER = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Status: reliable and latched; a late reader gets the history (its own depth 1 keeps the last).
QOS_STATUS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=STATUS_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock: reliable publisher, compatible with rclpy's best-effort clock subscription too.
QOS_CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=STREAM_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Display (markers at ~30 Hz): only the newest matters.
QOS_DISPLAY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Lockstep reports (one writer per node): the last report of each node, also for a late reader.
QOS_REPORT = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# Recorder acknowledgements: only the newest matters, and it must reach a plant whose reader
# matched the recorder's writer late (no gate checks that direction): an ack lost to a late
# match would hold a lockstep plant at its window for good, so the newest one is latched.
QOS_PROGRESS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Blocks of messages (stewart_ros.blocks: the recorder's feed, the demand blocks): every block
# must arrive; the plant's recorder window and the trajectory's look-ahead keep a few in flight.
QOS_BLOCKS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=64,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class TopicSpec:
    """One suite topic: its type, publisher, QoS and role.

    Attributes
    ----------
    msgtype : str
        ROS type name, ``pkg/msg/Name``.
    publisher : str
        Node that publishes it.
    qos : QoSProfile
        What the publisher offers (the recorder stores it in the bag's metadata).
    role : str
        ``loop`` (every step, the control loop), ``monitor`` (at ``monitor_rate_hz``),
        ``status`` (on events and at a status period), ``display`` (markers), ``clock``,
        ``sensor`` (an optional external sensor: recorded when it is switched on).
    """

    msgtype: str
    publisher: str
    qos: QoSProfile
    role: str


SUITE_TOPICS: dict[str, TopicSpec] = {
    TOPIC_CLOCK: TopicSpec('rosgraph_msgs/msg/Clock', 'plant', QOS_CLOCK, 'clock'),
    TOPIC_DEMAND: TopicSpec('stewart_interfaces/msg/PlatformMotion', 'trajectory', QOS_STREAM,
                            'loop'),
    TOPIC_LEG_STATE: TopicSpec('stewart_interfaces/msg/LegState', 'plant', QOS_STREAM, 'loop'),
    TOPIC_CURRENTS: TopicSpec('stewart_interfaces/msg/ActuatorCurrents', 'controller',
                              QOS_STREAM, 'loop'),
    TOPIC_TRUE_MOTION: TopicSpec('stewart_interfaces/msg/PlatformMotion', 'plant', QOS_STREAM,
                                 'monitor'),
    TOPIC_JOINT_STATES: TopicSpec('sensor_msgs/msg/JointState', 'plant', QOS_STREAM, 'monitor'),
    TOPIC_DEMAND_JOINT_STATES: TopicSpec('sensor_msgs/msg/JointState', 'controller', QOS_STREAM,
                                         'monitor'),
    TOPIC_POSE_ESTIMATE: TopicSpec('stewart_interfaces/msg/PoseEstimate', 'controller',
                                   QOS_STREAM, 'monitor'),
    TOPIC_CONTROLLER_STATUS: TopicSpec('stewart_interfaces/msg/ControllerStatus', 'controller',
                                       QOS_STATUS, 'status'),
    TOPIC_PLANT_STATUS: TopicSpec('stewart_interfaces/msg/PlantStatus', 'plant', QOS_STATUS,
                                  'status'),
    TOPIC_TRAJECTORY_STATUS: TopicSpec('stewart_interfaces/msg/TrajectoryStatus', 'trajectory',
                                       QOS_STATUS, 'status'),
    TOPIC_MARKERS: TopicSpec('visualization_msgs/msg/MarkerArray', 'plant', QOS_DISPLAY,
                             'display'),
    # The simulated pose tracker (plant parameter tracker_rate_hz > 0; stewart_sim.plant.tracker).
    TOPIC_TRACKER_POSE: TopicSpec('geometry_msgs/msg/PoseWithCovarianceStamped', 'plant',
                                  QOS_STREAM, 'sensor'),
}

LOOP_TOPICS = tuple(t for t, s in SUITE_TOPICS.items() if s.role == 'loop')
MONITOR_TOPICS = tuple(t for t, s in SUITE_TOPICS.items() if s.role == 'monitor')
STATUS_TOPICS = tuple(t for t, s in SUITE_TOPICS.items() if s.role == 'status')
#: What a scenario records unless told otherwise: the loop, the monitors and the statuses.
#: /clock repeats the LegState stamps (our replay regenerates it) and the markers are display
#: only, so neither costs the recorder a callback per step by default.
DEFAULT_RECORDED_TOPICS = LOOP_TOPICS + MONITOR_TOPICS + STATUS_TOPICS


def acknowledged_streams(recorded: Iterable[str]) -> tuple[str, ...]:
    """Return the recorded topics a lockstep recorder's ``/recorder/progress`` follows, in order.

    The stamped per-step and monitor streams (and /clock): the recorder acknowledges the
    newest stamp all of them have reached. Statuses and foreign topics do not count: they are
    not published on the step grid. With none recorded the recorder never acknowledges, so a
    plant holding a recorder window would wait for good (the run spec sets no window then).
    """
    return tuple(t for t in recorded if t in SUITE_TOPICS
                 and SUITE_TOPICS[t].role in ('loop', 'monitor', 'clock'))


def message_class(msgtype: str) -> Any:
    """Return the rclpy message class of ``pkg/msg/Name``."""
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
