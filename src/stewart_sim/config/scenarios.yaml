# Scenarios of `stewart-sim run SCENARIO`: node parameters per process (ROS 2 parameter names).
# Any of them can be overridden on the command line: --set trajectory.cycles=2
# The paper gives no profile details; these are the documented choices of docs/TRAJECTORY.md.
heave_300mm:
  description: "+300 mm peak heave: rise, hold, return (paper Fig. 3)"
  trajectory:
    profile: heave_300mm
  controller: {}
  plant: {}
roll_13deg:
  description: "cyclic +-13 deg roll at 0.25 Hz (paper Fig. 4)"
  trajectory:
    profile: roll_13deg
  controller: {}
  plant: {}
