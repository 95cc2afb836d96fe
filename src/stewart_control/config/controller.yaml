# Parameters of the controller node (ros2 run stewart_control controller --ros-args --params-file ...).
# Units are in the names. The PID gains and control_rate_hz default to the platform file's
# `control` group (src/stewart_model/config/platform.yaml); uncomment them here to override.
controller:
  ros__parameters:
    params_file: ""                  # platform YAML; empty = installed default
    timing_mode: lockstep            # lockstep | realtime (read-only)
    # control_rate_hz: 1000.0        # must equal the plant rate_hz (read-only)
    status_rate_hz: 10.0             # ControllerStatus rate (read-only)
    feedforward_model: enhanced      # none | rigid | enhanced | exact
    # kp_a_per_m: 870.0              # A/m
    # ki_a_per_m_s: 2700.0           # A/(m s)
    # kd_a_s_per_m: 44.0             # A s/m
    integral_limit_a: 10.0           # |PID integral current| bound (A)
    coupling_compensation: false     # task-space compensation of the undemanded DOFs
    compensation_dofs: undemanded    # undemanded | all
    demanded_threshold_m: 0.001      # m (or m/s): a translation counts as demanded beyond this
    demanded_threshold_rad: 0.001    # rad (or rad/s)
    k_task_p: 4.0                    # task-space P gain (1), on the pose and twist errors
    k_task_i_per_s: 20.0             # task-space I gain (1/s)
    task_correction_limit_m: 0.02    # m per component
    task_correction_limit_rad: 0.02  # rad per component
    legstate_timeout_s: 0.1          # feedback stops when LegState is older (s)
    stale_action: feedforward        # feedforward | zero
    demand_stroke_margin_m: 0.0      # reject demands closer than this to a stroke end (m)
    demand_condition_limit: 100.0    # reject demands with leg-Jacobian condition above this
