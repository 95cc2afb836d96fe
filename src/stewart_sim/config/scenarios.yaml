# Scenarios of `stewart-sim run SCENARIO`: node parameters per process (ROS 2 parameter names)
# and the settle time. Any parameter can be overridden on the command line:
#   stewart-sim run roll_13deg --set trajectory.cycles=2
# The paper gives no profile details; these are the documented choices of docs/TRAJECTORY.md.
# A lockstep run ends at the profile's duration (start delay + motion + final hold) plus
# settle_s, so every run of a scenario has the same last step.
heave_300mm:
  description: "+300 mm peak heave: rise, hold, return (paper Fig. 3)"
  settle_s: 0.5          # simulated seconds after the profile's final hold
  trajectory:
    profile: heave_300mm
  controller: {}
  plant: {}
roll_13deg:
  description: "cyclic +-13 deg roll at 0.25 Hz (paper Fig. 4)"
  settle_s: 0.5
  trajectory:
    profile: roll_13deg
  controller: {}
  plant: {}
