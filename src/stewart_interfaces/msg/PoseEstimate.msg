# Platform pose estimated by forward kinematics from the six measured leg lengths.

std_msgs/Header header             # stamp: time of the leg measurement used; frame_id: "world"

geometry_msgs/Pose pose            # estimated pose of p in the world frame (m; unit quaternion platform -> world)
bool converged                     # true when Newton-Raphson met its tolerance; false: pose holds the last good estimate
uint32 iterations                  # Newton-Raphson iterations used
float64 residual_m                 # largest leg-length residual |l_i(pose) - l_i measured| (m)
float64 jacobian_condition         # 2-norm condition number of the 6x6 leg Jacobian at the estimate (1); large near a singularity
