# Example tolerances of an as-built platform, read by stewart_model.asbuilt.load_tolerance_spec.
# Every key is optional (0 = exact). With distribution: normal each value is one standard
# deviation, with uniform the half-width (errors uniform in +-value).
distribution: normal
base_joint_mm: 3.0             # spherical-joint centre B_i, per world axis: one value or [x, y, z]
top_joint_mm: [3.0, 3.0, 3.0]  # universal-joint centre T_i, per platform axis
payload_com_mm: [10.0, 10.0]   # payload centroid along platform x, y: one value or [x, y]
joint_friction_percent: 20.0   # c^Sl and c^Ul, each leg and joint, relative
screw_friction_percent: 20.0   # mu^b per leg, relative
leg_mass_percent: 5.0          # m^l and m^u per leg (their inertias scale with the mass)
encoder_offset_mm: 2.0         # encoder zero offset per leg (measured = true + offset)
