# State of the six legs as the plant's sensors measure them.
# Leg i (index 0..5 here, 1..6 in the paper) runs from the spherical joint B_i on the base
# to the universal joint T_i on the platform. Arrays are always of length 6, in leg order.

std_msgs/Header header             # stamp: sample time (simulated time when /clock runs); frame_id: "world"

float64[6] length_m                # actuated length l^a_i = |T_i - B_i| (m), as the motor encoder measures it (quantised, noisy if configured)
float64[6] velocity_m_s            # actuated length rate dl^a_i/dt (m/s), positive when the leg extends
float64[6] force_n                 # axial force of the screw on the upper leg (N), positive extends the leg (pushes the platform away from the base)
