# The robustness study of docs/ROBUSTNESS.md (issue #12): `stewart-sim study` over as-built
# platforms. Tolerances are standard deviations (normal); each group draws `samples`
# platforms with seeds seed .. seed + samples - 1 (stewart_model.asbuilt.draw_as_built).
#   stewart-sim study src/stewart_sim/config/study_robustness.yaml --out runs/study-robustness \
#       --update-docs docs/robustness --update-readme README.md
name: robustness
platforms:
  # kinematic errors only: joint centres and encoder zeros
  - name: kinematic
    tolerances: {base_joint_mm: 2.0, top_joint_mm: 2.0, encoder_offset_mm: 1.0}
    samples: 8
    seed: 1000
  # dynamic errors only: payload centre of mass off the axis, friction, leg masses
  - name: dynamic
    tolerances: {payload_com_mm: [50.0, 50.0], joint_friction_percent: 50.0,
                 screw_friction_percent: 30.0, leg_mass_percent: 10.0}
    samples: 8
    seed: 2000
  # everything at once: the example spec of stewart_model's config/tolerances.yaml
  - name: combined
    tolerances: {base_joint_mm: 3.0, top_joint_mm: 3.0, payload_com_mm: [10.0, 10.0],
                 joint_friction_percent: 20.0, screw_friction_percent: 20.0,
                 leg_mass_percent: 5.0, encoder_offset_mm: 2.0}
    samples: 8
    seed: 3000
  # the deterministic pattern that gives the paper's 2.5 % (docs/MODEL.md)
  - name: worst_case
    worst_case_mm: 5.3
  - name: nominal
    nominal: true
scenarios: [heave_300mm, roll_13deg]
feedforward_models: [rigid, enhanced, exact]
compensation: ['off', 'on']
controllers: [nominal, calibrated]
# every run starts settled where the controller's servo holds the plant
set: [plant.initial_state=equilibrium]
record_rate_hz: 100
# calibrated controller: the calibration scenario (60 s excitation, tracker 0.05 mm / 0.01 deg
# at 100 Hz) on each platform, then stewart-sim calibrate on its bag
calibration: {scenario: calibration, record_rate_hz: 100, identified_std_mm: 1.0}
