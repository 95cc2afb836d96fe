"""Topic and service names and QoS profiles of the stewart suite: the one place they are defined.

Every node, the orchestrator, the recorder and the tests import from here, so a name or a QoS
choice changes in one line. Commands and states are RELIABLE so that lockstep never loses a step;
status topics are TRANSIENT_LOCAL so a late subscriber (the orchestrator, rqt) sees the last one.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = [
    'TOPIC_DEMAND', 'TOPIC_TRUE_MOTION', 'TOPIC_LEG_STATE', 'TOPIC_JOINT_STATES',
    'TOPIC_DEMAND_JOINT_STATES', 'TOPIC_CURRENTS', 'TOPIC_POSE_ESTIMATE', 'TOPIC_CONTROLLER_STATUS',
    'TOPIC_PLANT_STATUS', 'TOPIC_TRAJECTORY_STATUS', 'TOPIC_MARKERS', 'TOPIC_CLOCK',
    'SERVICE_RESET_PLANT', 'SERVICE_SET_FEEDFORWARD_MODEL',
    'QOS_STREAM', 'QOS_STATUS', 'QOS_CLOCK', 'QOS_DISPLAY', 'LEG_JOINT_NAMES', 'WORLD_FRAME',
]

WORLD_FRAME = 'world'
LEG_JOINT_NAMES = tuple(f'leg_{i}' for i in range(1, 7))  # prismatic "joints" l^a_1..l^a_6

TOPIC_DEMAND = '/platform/demand'                  # PlatformMotion, trajectory -> controller
TOPIC_TRUE_MOTION = '/platform/true_motion'        # PlatformMotion, plant (ground truth)
TOPIC_LEG_STATE = '/legs/state'                    # LegState, plant sensors
TOPIC_JOINT_STATES = '/joint_states'               # sensor_msgs/JointState of the legs, plant
TOPIC_DEMAND_JOINT_STATES = '/legs/demand_joint_states'  # JointState of demanded legs, controller
TOPIC_CURRENTS = '/legs/currents'                  # ActuatorCurrents, controller -> plant
TOPIC_POSE_ESTIMATE = '/controller/pose_estimate'  # PoseEstimate, forward kinematics of measured legs
TOPIC_CONTROLLER_STATUS = '/controller/status'     # ControllerStatus
TOPIC_PLANT_STATUS = '/plant/status'               # PlantStatus
TOPIC_TRAJECTORY_STATUS = '/trajectory/status'     # TrajectoryStatus
TOPIC_MARKERS = '/plant/markers'                   # visualization_msgs/MarkerArray
TOPIC_CLOCK = '/clock'                             # rosgraph_msgs/Clock, plant

SERVICE_RESET_PLANT = '/plant/reset'                             # stewart_interfaces/srv/ResetPlant
SERVICE_SET_FEEDFORWARD_MODEL = '/controller/set_feedforward_model'  # .../SetFeedforwardModel

# Command and state streams at the control rate: reliable, a short queue (depth 10 = 10 ms at 1 kHz).
QOS_STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Status: reliable and latched, the last one is what matters.
QOS_STATUS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# /clock: reliable publisher, compatible with rclpy's best-effort clock subscription too.
QOS_CLOCK = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
# Display (markers at ~30 Hz): only the newest matters.
QOS_DISPLAY = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
