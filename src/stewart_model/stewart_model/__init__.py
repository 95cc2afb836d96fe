"""stewart_model: pure numpy/scipy model of a 6-SBU Stewart platform.

Kinematics (paper eqs 1-24), top-assembly mass properties (eqs 12-14),
forward kinematics, and (from the dynamics modules) the inverse dynamics and
plant of Halder, Saha and Sanyal; as-built platforms (:mod:`.asbuilt`) and their
kinematic calibration (:mod:`.calibration`). No ROS imports: nodes wrap this package.

Conventions are stated once in ``docs/MODEL.md``: world frame at the base
centre, z up; ``pose = (x, y, z, roll, pitch, yaw)`` with ``z`` the heave from
the neutral height; twists and accelerations in the world frame.
"""

from .asbuilt import (ToleranceSpec, draw_as_built, load_tolerance_spec, static_pose_error,
                      worst_case_as_built, write_as_built)
from .calibration import (CalibrationData, CalibrationResult, calibrate, excitation_poses,
                          simulate_measurements)
from .actuator import ActuatorDemand, axial_force_from_current_n, motor_current, motor_torque_nm
from .dynamics import MODELS, ForceBreakdown, inverse_dynamics, platform_wrench
from .feedforward import FEEDFORWARD_MODELS, Feedforward, feedforward
from .errors import (ConvergenceError, InvalidInputError, ParameterError,
                     SingularConfigurationError, StewartError, StrokeLimitError,
                     UnreachablePoseError)
from .forward_kinematics import (FK_INVALID_INPUT, FK_NOT_CONVERGED, FK_OK, FK_OUTSIDE_STROKE,
                                 FK_SINGULAR, SINGULAR_CONDITION_THRESHOLD, FKResult,
                                 forward_kinematics)
from .geometry import LegProperties, Platform, build_platform, joint_angles_rad, joint_positions
from .inertia import (MassProperties, frame_layout, frame_mass_properties, paper_frame_inertia,
                      top_assembly_components, top_assembly_mass_properties)
from .kinematics import (CHUNK_SAMPLES, DOF_NAMES, LegKinematics, WorkspaceReport,
                         accel_to_pose_accels, check_workspace, inverse_kinematics,
                         jacobian_condition_number,
                         pose_accels_to_accel, pose_derivatives_to_twist_accel,
                         pose_rates_to_twist, require_in_workspace, twist_to_pose_rates)
from .dispatch import leg_jacobian, leg_lengths
from .plant_dynamics import (PlantBatch, PlantConfig, PlantModel, PlantOutputs, PlantState,
                             plant_acceleration)
from .params import (PlatformParams, as_per_leg, default_params, default_params_path, load_params,
                     params_from_dict, params_to_dict, save_params)
from .rotations import (angular_velocity_to_euler_rates, euler_rate_matrix,
                        euler_rates_to_angular_velocity, matrix_from_quaternion,
                        quaternion_from_matrix, quaternion_from_rpy, rotation_matrix,
                        rpy_from_matrix, rpy_from_quaternion)

__all__ = [
    'FEEDFORWARD_MODELS', 'Feedforward', 'feedforward',
    # errors
    'StewartError', 'ParameterError', 'InvalidInputError', 'UnreachablePoseError',
    'StrokeLimitError', 'SingularConfigurationError', 'ConvergenceError',
    # params
    'PlatformParams', 'load_params', 'params_from_dict', 'params_to_dict',
    'default_params_path', 'default_params', 'default_platform', 'save_params', 'as_per_leg',
    # geometry and mass properties
    'Platform', 'LegProperties', 'build_platform', 'joint_angles_rad', 'joint_positions',
    'MassProperties', 'frame_layout', 'frame_mass_properties', 'paper_frame_inertia',
    'top_assembly_components', 'top_assembly_mass_properties',
    # rotations
    'rotation_matrix', 'rpy_from_matrix', 'euler_rate_matrix',
    'euler_rates_to_angular_velocity', 'angular_velocity_to_euler_rates',
    'quaternion_from_rpy', 'rpy_from_quaternion', 'matrix_from_quaternion',
    'quaternion_from_matrix',
    # kinematics
    'LegKinematics', 'WorkspaceReport', 'inverse_kinematics', 'leg_lengths', 'leg_jacobian',
    'jacobian_condition_number', 'check_workspace', 'require_in_workspace',
    'pose_rates_to_twist', 'twist_to_pose_rates', 'pose_accels_to_accel',
    'pose_derivatives_to_twist_accel', 'accel_to_pose_accels',
    'CHUNK_SAMPLES', 'DOF_NAMES',
    # forward kinematics
    'FKResult', 'forward_kinematics', 'SINGULAR_CONDITION_THRESHOLD', 'FK_OK',
    'FK_NOT_CONVERGED', 'FK_SINGULAR', 'FK_INVALID_INPUT', 'FK_OUTSIDE_STROKE',
    # inverse dynamics and actuator
    'MODELS', 'ForceBreakdown', 'inverse_dynamics', 'platform_wrench',
    'ActuatorDemand', 'motor_current', 'motor_torque_nm', 'axial_force_from_current_n',
    # plant
    'PlantConfig', 'PlantModel', 'PlantBatch', 'PlantOutputs', 'PlantState', 'plant_acceleration',
    # as-built platforms and kinematic calibration
    'ToleranceSpec', 'load_tolerance_spec', 'draw_as_built', 'worst_case_as_built',
    'write_as_built', 'static_pose_error',
    'CalibrationData', 'CalibrationResult', 'calibrate', 'simulate_measurements',
    'excitation_poses',
]


def default_platform() -> Platform:
    """Build the :class:`Platform` from the default parameter file."""
    return build_platform(default_params())
