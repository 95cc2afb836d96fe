"""Names of the stewart suite's topics, services and frames, and its lockstep windows.

Importable without rclpy (the analysis of bags runs where ROS is not installed);
:mod:`stewart_ros.topics` re-exports every name here together with the QoS profiles and the
topic table.

Namespaces: the constants below are the *suite names*, written as they resolve in the root
namespace and as every bag stores them (``/legs/state``). A node creates its endpoints on
:func:`endpoint_name` of them, which is relative (``legs/state``), so
``--ros-args -r __ns:=/platform_a`` moves every topic and service of the node
(``/platform_a/legs/state``) and two platforms share a domain. ``/clock`` moves too: a lockstep
clock belongs to one platform (two plants step at their own pace). Only the names of
:data:`ABSOLUTE_NAMES` stay absolute: ``/diagnostics`` is read there by rqt_robot_monitor and
the diagnostic aggregator, whatever namespace the publisher is in.
"""
from __future__ import annotations

from typing import Callable, Optional

__all__ = [
    'TOPIC_DEMAND', 'TOPIC_TRUE_MOTION', 'TOPIC_LEG_STATE', 'TOPIC_JOINT_STATES',
    'TOPIC_DEMAND_JOINT_STATES', 'TOPIC_CURRENTS', 'TOPIC_POSE_ESTIMATE',
    'TOPIC_CONTROLLER_STATUS',
    'TOPIC_PLANT_STATUS', 'TOPIC_TRAJECTORY_STATUS', 'TOPIC_MARKERS', 'TOPIC_CLOCK',
    'TOPIC_LOCKSTEP_REPORT', 'TOPIC_RECORDER_PROGRESS', 'TOPIC_RECORDER_FEED',
    'TOPIC_DEMAND_BLOCKS',
    'TOPIC_TRACKER_POSE', 'LOCKSTEP_CLOCK_EVERY_STEPS', 'FEED_BLOCK_STEPS',
    'FEED_BLOCK_MESSAGES',
    'TOPIC_GOAL_POSE', 'TOPIC_TRAJECTORY_COMMAND', 'TOPIC_COMMAND_STATUS',
    'SERVICE_RESET_PLANT', 'SERVICE_SET_FEEDFORWARD_MODEL',
    'STREAM_DEPTH', 'STATUS_DEPTH', 'LOOKAHEAD_STEPS', 'RECORDER_WINDOW_STEPS',
    'RECORDER_ACK_EVERY_STEPS', 'MAX_TICK_JUMP_STEPS', 'MAX_STAMP_NS',
    'tick_refusal', 'TickGuard', 'LEG_JOINT_NAMES',
    'WORLD_FRAME', 'TOPIC_DIAGNOSTICS',
    'ABSOLUTE_NAMES', 'ROOT_NAMESPACE', 'endpoint_name', 'normalize_namespace', 'in_namespace',
    'companion_name', 'role_of',
]

WORLD_FRAME = 'world'
LEG_JOINT_NAMES = tuple(f'leg_{i}' for i in range(1, 7))  # prismatic "joints" l^a_1..l^a_6

TOPIC_DEMAND = '/platform/demand'                  # PlatformMotion, trajectory -> controller
TOPIC_TRUE_MOTION = '/platform/true_motion'        # PlatformMotion, plant (ground truth)
TOPIC_LEG_STATE = '/legs/state'                    # LegState, plant sensors
TOPIC_JOINT_STATES = '/joint_states'               # sensor_msgs/JointState of the legs, plant
TOPIC_DEMAND_JOINT_STATES = '/legs/demand_joint_states'  # JointState of demanded legs, controller
TOPIC_CURRENTS = '/legs/currents'                  # ActuatorCurrents, controller -> plant
TOPIC_POSE_ESTIMATE = '/controller/pose_estimate'  # PoseEstimate, FK of the measured legs
TOPIC_CONTROLLER_STATUS = '/controller/status'     # ControllerStatus
TOPIC_PLANT_STATUS = '/plant/status'               # PlantStatus
TOPIC_TRAJECTORY_STATUS = '/trajectory/status'     # TrajectoryStatus
TOPIC_MARKERS = '/plant/markers'                   # visualization_msgs/MarkerArray
TOPIC_CLOCK = '/clock'                             # rosgraph_msgs/Clock, plant
TOPIC_TRACKER_POSE = '/tracker/pose'               # PoseWithCovarianceStamped, plant's tracker
TOPIC_LOCKSTEP_REPORT = '/lockstep/report'         # LockstepReport, every lockstep node (wall)
TOPIC_RECORDER_PROGRESS = '/recorder/progress'     # rosgraph_msgs/Clock, recorder -> plant (acks)
TOPIC_RECORDER_FEED = '/recorder/feed'             # MessageBlock, lockstep producers -> recorder
TOPIC_DEMAND_BLOCKS = '/platform/demand_blocks'    # MessageBlock: demands, trajectory -> ctrl
# Standard command inputs of the command node (stewart_sim.command), in the trajectory's place
TOPIC_GOAL_POSE = '/platform/goal_pose'            # geometry_msgs/PoseStamped set-point
TOPIC_TRAJECTORY_COMMAND = '/platform/trajectory'  # trajectory_msgs/MultiDOFJointTrajectory
TOPIC_COMMAND_STATUS = '/command/status'           # TrajectoryStatus of the command node

TOPIC_DIAGNOSTICS = '/diagnostics'                 # diagnostic_msgs/DiagnosticArray, every node

SERVICE_RESET_PLANT = '/plant/reset'                         # stewart_interfaces/srv/ResetPlant
SERVICE_SET_FEEDFORWARD_MODEL = '/controller/set_feedforward_model'  # .../SetFeedforwardModel

ROOT_NAMESPACE = '/'
#: Names that stay absolute in every namespace (module docstring).
ABSOLUTE_NAMES = frozenset({TOPIC_DIAGNOSTICS})


def endpoint_name(name: str) -> str:
    """Return the name a node creates its endpoint on for the suite name ``name``.

    Relative (``'/legs/state'`` -> ``'legs/state'``), so the node's namespace applies;
    :data:`ABSOLUTE_NAMES` and names that are not the suite's (a user's ``/tf``) are kept.
    In the root namespace both resolve to the same topic: nothing changes there.
    """
    if name in ABSOLUTE_NAMES or name not in _SUITE_NAMES:
        return name
    return name.lstrip('/')


def normalize_namespace(namespace: str) -> str:
    """Return ``namespace`` as ROS writes it (``'platform_a'`` -> ``'/platform_a'``).

    ``''`` and ``'/'`` are the root namespace. Raises ValueError for a name ROS refuses
    (tokens of letters, digits and ``_``, not starting with a digit, separated by ``/``).
    """
    text = '/' + namespace.strip().strip('/')
    if text == ROOT_NAMESPACE:
        return text
    for token in text[1:].split('/'):
        if not token or token[0].isdigit() or not all(c.isalnum() or c == '_' for c in token):
            raise ValueError(f'namespace {namespace!r}: expected tokens of letters, digits and '
                             "'_' (not starting with a digit) separated by '/', e.g. /platform_a")
    return text


def in_namespace(name: str, namespace: str) -> str:
    """Return the topic the suite name ``name`` resolves to in ``namespace`` (fully qualified).

    ``in_namespace('/legs/state', '/platform_a') == '/platform_a/legs/state'``; an absolute
    name (:data:`ABSOLUTE_NAMES`, a foreign topic) is returned as it is.
    """
    ns = normalize_namespace(namespace)
    if endpoint_name(name) == name or ns == ROOT_NAMESPACE:
        return name
    return ns + name


#: Lockstep: the trajectory publishes demands up to this many steps ahead of /clock, so the
#: demand is never on the plant <-> controller critical path.
LOOKAHEAD_STEPS = 50
#: Lockstep runs of the orchestrator: the plant publishes /clock every this many steps (100 Hz
#: at 1 kHz, Gazebo's default clock rate); the trajectory's look-ahead covers the steps
#: between ticks, and each tick not sent is a wake-up less of the trajectory's process on the
#: loop's cores (docs/PERFORMANCE.md, *Lockstep over DDS: fewer deliveries per step*).
LOCKSTEP_CLOCK_EVERY_STEPS = 10
#: Lockstep with a recorder: the plant publishes step k only once the recorder has taken every
#: message of step k - RECORDER_WINDOW_STEPS, so no writer history can overflow under load.
RECORDER_WINDOW_STEPS = 100
#: The recorder acknowledges its progress every this many steps (fewer messages on the path).
RECORDER_ACK_EVERY_STEPS = 10
#: Lockstep runs of the orchestrator: each producer hands the recorder its recorded messages in
#: blocks (stewart_ros.blocks) of at most this many steps of simulated time, or this many
#: messages; a block must fit in the plant's recorder window, with the acknowledgement period.
FEED_BLOCK_STEPS = 25
FEED_BLOCK_MESSAGES = 64
#: Writer history of the streams: look-ahead + recorder window + a margin (messages).
STREAM_DEPTH = 256
#: History of the status topics (messages): every status of a run's start reaches a late reader.
STATUS_DEPTH = 64

#: The farthest a lockstep ``/clock`` tick can be ahead of a demand producer's next unpublished
#: step (steps). A genuine tick is never ahead of it (the plant waits for commands, which wait
#: for demands): one this far ahead is no plant of this run (a stray publisher, a corrupt
#: message), and answering it would publish that many demands.
MAX_TICK_JUMP_STEPS = 100_000
#: The latest stamp the suite takes on an input (a /clock tick, a LegState) [ns]: 1e9 s (31.7
#: years) of simulated time, so that what it stamps a look-ahead or a stale age later still
#: fits a message stamp's int32 seconds (2.1e9 s). Later ones are refused, named.
MAX_STAMP_NS = 10**18


def tick_refusal(stamp_ns: int, dt_ns: int, next_step: Optional[int]) -> str:
    """Why a demand producer ignores a ``/clock`` tick, or ``''`` to take it.

    ``next_step``: the producer's first step not yet published (None: no tick taken yet, so
    any time at or after 0 starts the stream).
    """
    if stamp_ns < 0:
        return f'/clock tick at {stamp_ns} ns, before 0: ignored'
    if stamp_ns > MAX_STAMP_NS:
        return (f'/clock tick at {stamp_ns * 1e-9:.4g} s, beyond {MAX_STAMP_NS * 1e-9:.4g} s: '
                'ignored')
    step = int(round(stamp_ns / dt_ns))
    if next_step is not None and step > next_step + MAX_TICK_JUMP_STEPS:
        return (f'/clock tick of step {step}, {step - next_step} steps ahead of the next demand '
                f'(step {next_step}; a lockstep plant is never more than '
                f'{MAX_TICK_JUMP_STEPS} ahead): ignored')
    return ''


class TickGuard:
    """A demand producer's check of its ``/clock`` ticks (:func:`tick_refusal`), counted.

    ``log(level, text)`` gets the first refusal, then every 1000th (a stray publisher repeats).
    """

    def __init__(self, dt_ns: int, log: Callable[[str, str], None]) -> None:
        self.dt_ns, self._log = int(dt_ns), log
        #: Ticks ignored so far.
        self.refused = 0

    def refuses(self, stamp_ns: int, next_step: Optional[int]) -> bool:
        """Whether to ignore this tick (logged as said above)."""
        reason = tick_refusal(stamp_ns, self.dt_ns, next_step)
        if not reason:
            return False
        self.refused += 1
        if self.refused % 1000 == 1:
            self._log('error', f'{reason} ({self.refused} so far)')
        return True


_SUITE_NAMES = frozenset(v for k, v in dict(globals()).items()
                         if k.startswith(('TOPIC_', 'SERVICE_')))

assert LOOKAHEAD_STEPS >= LOCKSTEP_CLOCK_EVERY_STEPS - 1
assert RECORDER_WINDOW_STEPS > FEED_BLOCK_STEPS + 2 * RECORDER_ACK_EVERY_STEPS
assert STREAM_DEPTH >= LOOKAHEAD_STEPS + RECORDER_WINDOW_STEPS + 2 * RECORDER_ACK_EVERY_STEPS


# ---------------------------------------------------------------------------------------------
# Companion nodes: a lockstep node's step subscription (stewart_ros.hops)
# ---------------------------------------------------------------------------------------------
_COMPANION_PREFIX, _COMPANION_SUFFIX = '_', '_lockstep'


def companion_name(node_name: str) -> str:
    """Name of the hidden node holding ``node_name``'s step input (``_plant_lockstep``).

    A lockstep node takes its step input in compiled code, on a node no executor spins
    (:mod:`stewart_ros.hops`); the leading underscore hides it from ``ros2 node list``.
    """
    return f'{_COMPANION_PREFIX}{node_name}{_COMPANION_SUFFIX}'


def role_of(node_name: str) -> str:
    """Return the node a graph entry stands for: a companion counts as its node."""
    core = node_name[len(_COMPANION_PREFIX):-len(_COMPANION_SUFFIX)]
    return core if core and companion_name(core) == node_name else node_name
