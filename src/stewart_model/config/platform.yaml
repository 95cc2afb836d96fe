# Default parameters of the stewart platform (SI units; the unit is in each key).
# Starting point: the shared PARAMETERS.md; changes are justified in docs/MODEL.md.
# Loaded and validated by stewart_model.params.load_params. Nominal, as-built and calibrated
# platforms share this format; per-leg fields (leg masses and inertias, joint friction, screw
# friction, encoder offsets) take one number (all legs alike) or a list of 6 (legs 1..6).

geometry:
  base_radius_m: 1.00          # r_b: base joint circle; sized with r_t, z_p0 so both paper demands fit one stroke
  top_radius_m: 0.70           # r_t: top joint circle, also the top disc radius (paper section 2)
  half_pair_angle_deg: 10.0    # theta_s (eq 1): pairs 20 deg wide; Jacobian condition ~2.3 at neutral
  neutral_height_m: 1.00       # z_p0: height of p at the neutral pose; leg elevation ~57 deg
  base_stub_m: 0.10            # l^b: base stub b_i -> B_i (assumed)
  top_stub_m: 0.08             # l^t: top stub T_i -> t_i (assumed)
  # Measured alternative (both or neither; they override the parametric joints):
  # base_joints_in_world_m: [[x, y, z], ...]      # 6x3, B_i in world [m]
  # top_joints_in_platform_m: [[x, y, z], ...]    # 6x3, T_i in platform [m]
  # ujoint_platform_axes_in_platform: [[...], ...] # 6x3 unit vectors; default unit(n0 x z)

stroke:
  # Limits of l_a = |T_i - B_i|. Neutral l_a = 1.0106 m; the +300 mm heave needs up to
  # 1.2730 m and the +-13 deg roll 0.8972..1.1434 m (computed by the model). A 0.50 m
  # stroke centred on that range, 0.835..1.335 m, leaves 62 mm at both ends
  # (test/model/test_params.py checks >= 50 mm).
  min_actuated_length_m: 0.835 # shortest l_a [m]; > l^u = 0.75 m as eq 26 needs
  max_actuated_length_m: 1.335 # longest l_a [m]; < l^l + l^u = 1.50 m so the tubes overlap

top_assembly:
  disc:
    density_kg_m3: 2700.0      # aluminium (assumed)
    thickness_m: 0.02          # t_p (assumed); radius is r_t -> ~83 kg
  frame:
    density_kg_m3: 7850.0      # steel (assumed)
    thickness_m: 0.05          # a (assumed)
    width_m: 0.12              # c (assumed); L_l, L_s and the end-prism length b = c tan 30 deg
                               # are derived from r_t, theta_s so the frame closes on the joints
  payload:
    mass_kg: 500.0             # assumed payload of the paper's class
    size_x_m: 1.0              # box side along platform x
    size_y_m: 1.0              # box side along platform y
    size_z_m: 0.8              # box height
    centroid_height_m: 0.46    # above p: disc half-thickness 0.01 + frame 0.05 + half box 0.40
    # centroid_x_m: 0.0        # lateral offsets of the box centroid from the axis [m];
    # centroid_y_m: 0.0        #   default 0 (the paper's payload on the axis)
  # inertia_override:          # measured top assembly (replaces the computed one)
  #   mass_kg: 650.0
  #   com_in_platform_m: [0.0, 0.0, 0.3]
  #   inertia_about_com_kg_m2: [[...], [...], [...]]

legs:
  lower:
    mass_kg: 16.0              # m^l: motor, screw housing, cylinder (assumed)
    length_m: 0.75             # l^l: from B_i along the leg
    # com_from_base_joint_m, inertia_transverse_kg_m2, inertia_axial_kg_m2 omitted:
    # uniform slender rod (l^l/2, m l^2/12, 0) as in paper eq 26
  upper:
    mass_kg: 6.0               # m^u: nut, tube, rod end (assumed)
    length_m: 0.75             # l^u: ends at T_i
    # omitted inertia fields: uniform slender rod, as in paper eq 29
  # An as-built platform lists masses (and inertias) per leg, e.g.
  #   mass_kg: [16.0, 15.6, 16.3, 16.1, 15.8, 16.2]   # legs 1..6 [kg]

joint_friction:
  spherical_m: 0.0025          # c^Sl: ~1/10 of a 25 mm joint contact radius (paper eq 26)
  universal_m: 0.0020          # c^Ul: ~1/10 of a 20 mm joint contact radius (paper eq 30)
  regularisation_velocity_rad_s: 0.001  # smooth sign tanh(w/w0) for the ODE solver

actuator:
  screw_lead_m: 0.010          # p^b per revolution (common for this size)
  screw_radius_m: 0.016        # r^b: Ø32 screw
  screw_friction_coefficient: 0.005  # mu^b, plausible 0.003-0.03 for ball screws
  torque_constant_nm_per_a: 1.0      # K_t, 1.5-2 kW AC servo class
  rotor_inertia_kg_m2: 4.0e-4        # I^m, same class
  screw_inertia_kg_m2: 5.5e-4        # steel Ø32 x 0.7 m solid cylinder
  current_limit_a: 30.0              # peak, symmetric
  regularisation_velocity_m_s: 0.001 # smooth sign of the leg speed in eq 35

control:
  kp_a_per_m: 870.0            # ~5 Hz bandwidth, damping 0.8 for ~525 kg reflected mass
  ki_a_per_m_s: 2700.0         # A/(m s)
  kd_a_s_per_m: 44.0           # A s/m
  rate_hz: 1000.0              # servo-loop norm for hexapods

gravity_m_s2: 9.81             # g along -z

# sensors:                     # optional; default: encoders zeroed exactly
#   encoder_offset_m: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # measured = true l_a + offset [m]
