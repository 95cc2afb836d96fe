# Motor current command of the six leg actuators, with the parts and demands that produced it
# (paper eq 32: total = feedforward + feedback, after saturation at the motor's limit).
# Arrays are always of length 6, in leg order (index 0..5; paper legs 1..6).

std_msgs/Header header             # stamp: the control step this command is for (simulated time in lockstep); frame_id: "world"
uint64 step                        # control step counter, starts at 0; in lockstep the plant applies command `step` to its step `step`

float64[6] total_a                 # commanded motor current (A), positive produces torque that extends the leg; saturated at +-current limit
float64[6] feedforward_a           # feedforward part c^(f) from the inverse model (A), before saturation
float64[6] feedback_a              # feedback part c^(b) from the leg-length PID, paper eq 33 (A), before saturation
bool[6] saturated                  # true where total_a was clipped at the current limit

float64[6] demanded_length_m       # demanded actuated length l^a(d) (m), inverse kinematics of the demanded pose
float64[6] demanded_velocity_m_s   # demanded actuated length rate (m/s)
float64[6] demanded_force_n        # demanded axial force from the inverse-dynamics model (N), positive extends the leg

string feedforward_model           # inverse-dynamics model behind feedforward_a: "none", "rigid", "enhanced" or "exact"
