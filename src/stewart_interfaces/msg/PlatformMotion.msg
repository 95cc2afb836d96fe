# Motion of the platform reference point p (the top-plate centroid) in the world frame.
# Used both for the demanded motion (trajectory node -> controller, topic /platform/demand)
# and for the plant's true motion (plant -> everyone, topic /platform/true_motion).
#
# Frames (REP 103): world frame "world" at the base centre, x forward, y left, z up;
# the platform frame is parallel to the world frame at the neutral pose.
# All quantities are of point p and of the platform body, expressed in the world frame.

std_msgs/Header header             # stamp: time of the sample (simulated time when /clock runs); frame_id: "world"

geometry_msgs/Pose pose            # position of p in the world frame (m), absolute: z = neutral height z_p0 + heave;
                                   # orientation: unit quaternion platform -> world (R = Rz(yaw) Ry(pitch) Rx(roll))
geometry_msgs/Twist twist          # linear: velocity of p (m/s); angular: platform angular velocity (rad/s); both in world frame
geometry_msgs/Accel accel          # linear: acceleration of p (m/s^2, gravity NOT included); angular: angular acceleration (rad/s^2); world frame
